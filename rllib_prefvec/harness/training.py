"""The Tune harness: one experiment, an RLlib algorithm on one env, stopped at an episode budget.

``prefvec train`` is a thin CLI over ``run_training``. Every algorithm gets the same common
settings here (env, env-runner resources, metrics callback, episode-scheduled evaluation, fail-fast
env runners, seed), so their results share the keys of docs/design.md, "Result keys".
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import ray
from ray import tune
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

from rllib_prefvec.algorithm.resumable_env_runner import ResumableEnvRunner
from rllib_prefvec.harness.cluster import (check_cluster_address, check_num_cpus, cpus_per_env_runner, init_ray,
                                           sigterm_stops_like_ctrl_c)
from rllib_prefvec.envs.time_limit import check_time_limit_mode
from rllib_prefvec.envs.tune_registration import read_env_errors, register_tune_env
from rllib_prefvec.envs.user_envs import check_env_options
from rllib_prefvec.algorithm.variants import check_static_curriculum
from rllib_prefvec.harness.metrics_callback import EVALUATE_ON_DEMAND, EpisodeOutcomeMetrics
from rllib_prefvec.harness.registry import EnvEntry, check_baseline_preset, folder_name, get_algorithm, get_env

# CPU share of an evaluation env runner in a process of its own (EnvEntry.evaluation_in_own_process).
EVALUATION_RUNNER_CPUS = 0.01

@dataclass(frozen=True)
class TrialSettings:
    """What every algorithm's config builder gets.

    Args:
        env: the env entry to train on.
        episodes: training budget in episodes; the trial stops once it is reached.
        seed: RLlib's seed for the trial (networks, exploration, env resets).
        num_env_runners: remote env runners (0: sample in the trial's own process).
        num_cpus_per_env_runner: logical CPUs Ray reserves per env runner.
        eval_interval_episodes: evaluate every this many training episodes.
        eval_episodes: episodes per evaluation round.
        env_error_dir: where env runners write the traceback of an env that raises (None: nowhere).
        time_limit: what the env's time limit does, the same for every algorithm: ``"terminal"``
            (the paper's runs) or ``"truncate"`` (bootstrap there).
        num_learners: RLlib's learner processes (0: learn in the trial's own process; on a
            cluster, one per GPU or node). PrefVeC takes 0 or 1.
        baselines: the baselines' preset: ``"matched"`` (PrefVeC's network, replay and update
            ratio) or ``"paper"`` (as the paper's authors ran PPO, SAC, CPO and P3O); see
            ``baselines.rllib_baselines``. PrefVeC and DQN are the same in both.
        env_options: more keyword arguments of the env, for training and evaluation alike, e.g.
            ``{"target_preference": [-100.0, 1.0]}`` (a run's own ``w_T``) or, on Merge,
            ``{"initial_ego_speed_ms": 0.0}``.
    """

    env: EnvEntry
    episodes: int
    seed: int = 0
    num_env_runners: int = 0
    num_cpus_per_env_runner: float = 1.0
    eval_interval_episodes: int = 500
    eval_episodes: int = 100
    env_error_dir: str | None = None
    time_limit: str = "terminal"
    num_learners: int = 0
    baselines: str = "matched"
    env_options: dict[str, Any] = field(default_factory=dict)

    @property
    def env_config(self) -> dict[str, Any]:
        """Keyword arguments of the training env."""
        return {"time_limit": self.time_limit, **self.env_options}


@dataclass
class TrainingOutcome:
    """Where a finished ``run_training`` left its results."""

    experiment_path: str
    trial_path: str | None
    checkpoint_path: str | None
    last_result: dict[str, Any]
    error: BaseException | None
    env_errors: list[str]


def build_algorithm_config(algo: str, settings: TrialSettings):
    """The RLlib AlgorithmConfig of ``algo`` with the harness's common settings applied."""
    config = get_algorithm(algo).resolve_builder()(settings)
    (
        config.environment(register_tune_env(settings.env.gym_id, settings.env_error_dir), env_config=settings.env_config)
        .env_runners(
            # Every RLlib algorithm samples with PrefVeC's runner: RLlib's episodes, resumed where
            # they stood, without per-step connector telemetry (algorithm/resumable_env_runner.py).
            env_runner_cls=ResumableEnvRunner,
            num_env_runners=settings.num_env_runners,
            num_cpus_per_env_runner=settings.num_cpus_per_env_runner,
            # libsumo corrupts under RLlib's in-process vectorisation (docs/design.md, "Other libraries' pitfalls"): one env each.
            num_envs_per_env_runner=1,
        )
        .callbacks(
            functools.partial(
                EpisodeOutcomeMetrics,
                eval_interval_episodes=settings.eval_interval_episodes,
                budget_episodes=settings.episodes,
            )
        )
        .evaluation(
            evaluation_interval=EVALUATE_ON_DEMAND,
            evaluation_duration=settings.eval_episodes,
            evaluation_duration_unit="episodes",
        )
        .learners(num_learners=settings.num_learners)
        # A crashing env must fail the trial, not be restarted silently (docs/design.md, "RLlib pitfalls met").
        .fault_tolerance(restart_failed_env_runners=False)
        .debugging(seed=settings.seed)
    )
    if settings.env.evaluation_in_own_process:
        # The evaluation runner idles while the trial trains and the trial waits while it
        # evaluates, so it takes a token CPU share off the trial's process: a trial still asks for
        # whole CPUs, and two trials keep sharing two.
        config.evaluation(evaluation_num_env_runners=1, evaluation_config={
            "explore": False, "env_config": settings.env_config, "num_cpus_per_env_runner": EVALUATION_RUNNER_CPUS})
        config.resources(num_cpus_for_main_process=1.0 - EVALUATION_RUNNER_CPUS)
        if settings.num_learners == 0:  # the learner lives in the trial's process and sizes its bundle
            config.learners(num_cpus_per_learner=1.0 - EVALUATION_RUNNER_CPUS)
    else:
        config.evaluation(evaluation_num_env_runners=0, evaluation_config={
            "explore": False, "env_config": {**settings.env_config, **dict(settings.env.evaluation_env_config)}})
    return config


MODEL_CONFIG_PREFIX = "model_config."


def apply_rllib_settings(config, settings: dict[str, Any]):
    """Override an RLlib baseline's config: ``{"lr": 1e-3, "model_config.fcnet_hiddens": [64, 32]}``.

    Plain names are ``config.training()`` arguments; ``model_config.NAME`` replaces one entry of
    the RLModule's model config. Raises ValueError naming a setting the config does not take.
    """
    training = {name: value for name, value in settings.items() if not name.startswith(MODEL_CONFIG_PREFIX)}
    model = {name.removeprefix(MODEL_CONFIG_PREFIX): value for name, value in settings.items()
             if name.startswith(MODEL_CONFIG_PREFIX)}
    try:
        config.training(**training)
    except TypeError as error:
        raise ValueError(f"{type(config).__name__}.training() does not take these settings: {error}") from None
    if model:
        # The preset's own model config (a DefaultModelConfig or a dict), not RLlib's auto-included
        # keys, which it merges in again when the module is built.
        current = config._model_config
        known = {f.name for f in dataclasses.fields(current)} if dataclasses.is_dataclass(current) else set(current)
        known |= {f.name for f in dataclasses.fields(DefaultModelConfig)}
        unknown = sorted(set(model) - known)
        if unknown:
            raise ValueError(f"the model config has no {', '.join(MODEL_CONFIG_PREFIX + name for name in unknown)} "
                             "(neither a DefaultModelConfig field nor a key the preset sets)")
        merged = (dataclasses.replace(current, **model) if dataclasses.is_dataclass(current)
                  else {**current, **model})
        config.rl_module(model_config=merged)
    return config


def run_training(
    *,
    env: str,
    algo: str,
    episodes: int,
    seed: int = 0,
    num_env_runners: int = 0,
    storage: str | Path,
    address: str | None = None,
    num_cpus: int | None = None,
    eval_interval_episodes: int | None = None,
    eval_episodes: int | None = None,
    training_overrides: dict[str, Any] | None = None,
    curriculum_overrides: dict[str, Any] | None = None,
    progress_interval_s: float = 10.0,
    time_limit: str = "terminal",
    stop_episodes: int | None = None,
    num_learners: int = 0,
    baselines: str = "matched",
    env_options: dict[str, Any] | None = None,
) -> TrainingOutcome:
    """Train ``algo`` on ``env`` for ``episodes`` episodes as one Tune experiment.

    Args:
        env: CLI name of the env (``rllib_prefvec.harness.registry.ENVS``).
        algo: CLI name of the algorithm (``rllib_prefvec.harness.registry.ALGORITHMS``).
        episodes: episode budget.
        seed: trial seed.
        num_env_runners: remote env runners.
        storage: Tune storage directory; the experiment is a new folder inside it.
        address: Ray cluster address; None starts a local Ray with this machine's CPUs.
        num_cpus: the local Ray's logical CPUs instead (Tune runs as many trials at once as they allow).
        eval_interval_episodes: evaluation interval; default the env's (capped at the budget).
        eval_episodes: episodes per evaluation; default the env's.
        training_overrides: keyword arguments for the algorithm config's ``.training()`` on top of
            the registry's settings (ablations, sweeps).
        curriculum_overrides: keyword arguments for a PrefVeC config's ``.curriculum()``.
        progress_interval_s: seconds between progress lines per trial.
        time_limit: ``"terminal"`` (default, the paper's runs) or ``"truncate"``: what the env's
            time limit does.
        stop_episodes: stop the trial here instead of at the budget (the curriculum still splits
            ``episodes``): e.g. the first 6,000 episodes of a 20,000-episode run, for ablations.
        num_learners: RLlib's learner processes (PrefVeC: 0 or 1).
        baselines: the baselines' preset, ``"matched"`` or ``"paper"`` (``TrialSettings.baselines``).
        env_options: more keyword arguments of the env (``TrialSettings.env_options``).
    """
    env_entry = get_env(env)
    get_algorithm(algo)
    check_time_limit_mode(time_limit)
    check_baseline_preset(baselines)
    check_env_options(env_entry.gym_id, env_options)
    check_static_curriculum(env_entry, [algo], env_options, curriculum_overrides)
    if episodes < 1:
        raise ValueError(f"episodes must be a positive integer; got {episodes}")
    if stop_episodes is not None and not 1 <= stop_episodes <= episodes:
        raise ValueError(f"stop_episodes must be in [1, episodes={episodes}]; got {stop_episodes}")
    stop_at = stop_episodes or episodes
    if num_env_runners < 0:
        raise ValueError(f"num_env_runners must be >= 0; got {num_env_runners}")
    check_num_cpus(num_cpus, address)
    if address is not None:
        check_cluster_address(address)

    started_ray = init_ray(address, num_cpus)
    try:
        storage_path = Path(storage).expanduser().resolve()
        name = f"train_{folder_name(env)}_{algo}_seed{seed}_{time.strftime('%Y%m%d-%H%M%S')}"
        experiment_path = storage_path / name
        settings = TrialSettings(
            env=env_entry,
            episodes=episodes,
            seed=seed,
            num_env_runners=num_env_runners,
            num_cpus_per_env_runner=cpus_per_env_runner(ray.cluster_resources().get("CPU", 1.0), num_env_runners),
            eval_interval_episodes=eval_interval_episodes or min(env_entry.eval_interval_episodes, episodes),
            eval_episodes=eval_episodes or env_entry.eval_episodes,
            env_error_dir=str(experiment_path / "env_errors"),
            time_limit=time_limit,
            num_learners=num_learners,
            baselines=baselines,
            env_options=dict(env_options or {}),
        )
        config = build_algorithm_config(algo, settings)
        if training_overrides:
            config.training(**training_overrides)
        if curriculum_overrides:
            config.curriculum(**curriculum_overrides)
        tuner = tune.Tuner(
            config.algo_class,
            param_space=config,
            run_config=tune.RunConfig(
                name=name,
                storage_path=str(storage_path),
                stop={"episodes_total": stop_at},
                checkpoint_config=tune.CheckpointConfig(checkpoint_at_end=True),
                failure_config=tune.FailureConfig(max_failures=0),
                callbacks=[ProgressPrinter(budget_episodes=stop_at, interval_s=progress_interval_s)],
                verbose=0,
            ),
        )
        with sigterm_stops_like_ctrl_c():
            result = tuner.fit()[0]
        return TrainingOutcome(
            experiment_path=str(experiment_path),
            trial_path=result.path,
            checkpoint_path=result.checkpoint.path if result.checkpoint else None,
            last_result=dict(result.metrics or {}),
            error=result.error,
            env_errors=read_env_errors(settings.env_error_dir) if result.error else [],
        )
    finally:
        if started_ray:
            ray.shutdown()


def _fmt(value: Any) -> str:
    return "  n/a" if value is None or value != value else f"{value:5.2f}"


def progress_line(trial_name: str, result: dict[str, Any], budget_episodes: int) -> str:
    """One human-readable line of a trial's progress."""
    evaluation = result.get("eval", {})
    return (
        f"[{trial_name}] episodes {result.get('episodes_total', 0)}/{budget_episodes}"
        f"  steps {result.get('env_steps_total', 0)}"
        f"  train collision {_fmt(result.get('collision_rate'))} success {_fmt(result.get('success_rate'))}"
        f"  eval collision {_fmt(evaluation.get('collision_rate'))} success {_fmt(evaluation.get('success_rate'))}"
        f"  {result.get('time_total_s', 0.0):.0f}s"
    )


class ProgressPrinter(tune.Callback):
    """Prints each trial's progress at most every ``interval_s`` seconds, and its last result."""

    def __init__(self, budget_episodes: int, interval_s: float = 10.0):
        self.budget_episodes = budget_episodes
        self.interval_s = interval_s
        self._last_print: dict[str, float] = {}

    def on_trial_result(self, iteration, trials, trial, result, **info):
        now = time.monotonic()
        # A comparison's trials report where they stop: later than this printer's budget when a
        # resume took them past the --stop-at they were started with (the restored printer keeps it).
        budget = result.get("stop_at_episodes", self.budget_episodes)
        done = result.get("episodes_total", 0) >= budget
        if done or now - self._last_print.get(trial.trial_id, float("-inf")) >= self.interval_s:
            self._last_print[trial.trial_id] = now
            print(progress_line(str(trial), result, budget), flush=True)

    def on_trial_error(self, iteration, trials, trial, **info):
        print(f"[{trial}] FAILED (details below; trial folder {trial.local_path})", flush=True)


def tuned_example_main(*, env: str, algo: str, default_episodes: int, description: str,
                       baselines: str | None = None) -> int:
    """Command line of the scripts in ``tuned_examples/``: one trial with their defaults.

    ``baselines`` (a baseline's examples): the default of a ``--baselines paper|matched`` flag. An
    OmniSafe algorithm runs as a one-trial comparison (it is not an RLlib trainable).
    """
    import argparse

    from rllib_prefvec.harness.registry import BASELINE_PRESETS

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--episodes", type=int, default=default_episodes, help=f"budget (default {default_episodes})")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--num-env-runners", type=int, default=0)
    parser.add_argument("--storage", default="prefvec_results")
    parser.add_argument("--address", default=None)
    if baselines is not None:
        parser.add_argument("--baselines", choices=BASELINE_PRESETS, default=baselines,
                            help=f"paper: as the paper's authors ran it; matched: PrefVeC's settings (default {baselines})")
    args = parser.parse_args()
    preset = {"baselines": args.baselines} if baselines is not None else {}
    if get_algorithm(algo).kind == "omnisafe":
        from rllib_prefvec.harness.compare import run_comparison

        outcome = run_comparison(env=env, algos=[algo], seeds=[args.seed], episodes=args.episodes,
                                 storage=args.storage, address=args.address, **preset)
        print(f"results: {outcome.experiment_path}")
        return 1 if outcome.errors else 0
    outcome = run_training(env=env, algo=algo, episodes=args.episodes, seed=args.seed,
                           num_env_runners=args.num_env_runners, storage=args.storage, address=args.address, **preset)
    print(f"results: {outcome.trial_path}")
    return 1 if outcome.error else 0
