"""``prefvec compare``: algorithms × seeds on one env as one Ray Tune run.

RLlib algorithms and OmniSafe are different kinds of trainables, so every trial runs the same
function trainable, which builds the algorithm its config names (docs/design.md, "Result keys": one dispatching
trainable is the known-good way to keep all results in one experiment). Each trial reports the
common result keys per iteration, checkpoints now and then, and stops itself at the episode budget.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import ray
from ray import tune

from rllib_prefvec.constants import REPLAY
from rllib_prefvec.envs.time_limit import check_time_limit_mode
from rllib_prefvec.harness.checkpoints import (CHECKPOINTS_KEPT, EPISODES_FILE, restore_newest_complete,
                                               save_trial)
from rllib_prefvec.harness.cluster import (check_cluster_address, check_num_cpus, cpus_per_env_runner, init_ray,
                                           sigterm_stops_like_ctrl_c)
from rllib_prefvec.algorithm.variants import check_static_curriculum
from rllib_prefvec.envs.user_envs import check_env_options
from rllib_prefvec.harness.training import ProgressPrinter, TrialSettings, apply_rllib_settings, build_algorithm_config
from rllib_prefvec.harness.registry import check_baseline_preset, folder_name, get_algorithm, get_env, is_prefvec
from rllib_prefvec.harness.experiments import (EXPERIMENT_PREFIX, check_continuable, experiment_settings,
                                               finished_short_of, latest_experiment)
from rllib_prefvec.harness.provenance import record_run
from rllib_prefvec.harness.results import STOP_AT_FILE

# What every trial reports to Tune (docs/design.md, "Result keys"); PrefVeC adds its curriculum and replay share.
COMMON_KEYS = ("episodes_total", "env_steps_total", "collision_rate", "success_rate", "episode_return_mean")
EVAL_KEYS = ("collision_rate", "success_rate", "episode_return_mean", "num_episodes", "at_episodes")
CHECKPOINT_INTERVAL_S = 120.0


def trial_metrics(result: dict[str, Any]) -> dict[str, Any]:
    """The common keys of an RLlib result, plus PrefVeC's curriculum and replay composition (Tune
    flattens ``eval/...``)."""
    metrics: dict[str, Any] = {key: result.get(key, float("nan")) for key in COMMON_KEYS}
    evaluation = result.get("eval", {})
    metrics["eval"] = {key: evaluation.get(key, float("nan")) for key in EVAL_KEYS}
    # Sorted by name: a restored metrics logger returns these keys sorted, and Tune's progress.csv
    # appends a resumed trial's rows in its first new result's key order (results.load_progress).
    if result.get("curriculum"):
        metrics["curriculum"] = {"task": result["curriculum"]["task"], "w": dict(sorted(result["curriculum"]["w"].items()))}
    if result.get(REPLAY):
        metrics[REPLAY] = dict(sorted(result[REPLAY].items()))
    return metrics


def _settings(config: dict[str, Any], env_error_dir: str | None) -> TrialSettings:
    return TrialSettings(
        env=get_env(config["env"]),
        episodes=config["episodes"],
        seed=config["seed"],
        num_env_runners=config["num_env_runners"],
        num_cpus_per_env_runner=config["num_cpus_per_env_runner"],
        eval_interval_episodes=config["eval_interval_episodes"],
        eval_episodes=config["eval_episodes"],
        env_error_dir=env_error_dir,
        time_limit=config.get("time_limit", "terminal"),
        num_learners=config.get("num_learners", 0),
        baselines=config.get("baselines", "matched"),
        env_options=dict(config.get("env_options") or {}),
    )


def _algorithm_config(config: dict[str, Any], settings: TrialSettings):
    """The trial's AlgorithmConfig, with the comparison's PrefVeC settings on the PrefVeC variants
    and its RLlib settings on the RLlib baselines."""
    algorithm_config = build_algorithm_config(config["algo"], settings)
    if is_prefvec(config["algo"]):
        if config.get("prefvec_training"):
            algorithm_config.training(**config["prefvec_training"])
        if config.get("prefvec_curriculum"):
            algorithm_config.curriculum(**config["prefvec_curriculum"])
    elif config.get("rllib_settings"):
        apply_rllib_settings(algorithm_config, config["rllib_settings"])
    return algorithm_config


def rllib_baselines(algos: Sequence[str]) -> list[str]:
    """The algorithms of ``algos`` that ``rllib_settings`` apply to: RLlib's DQN, PPO and SAC."""
    return [algo for algo in algos if get_algorithm(algo).kind == "rllib" and not is_prefvec(algo)]


def check_rllib_settings(env: str, algos: Sequence[str], episodes: int, baselines: str,
                         settings: dict[str, Any] | None) -> None:
    """ValueError if ``settings`` name what an RLlib baseline's config does not take, or there is none."""
    if not settings:
        return
    targets = rllib_baselines(algos)
    if not targets:
        raise ValueError("--rllib-set applies to RLlib's baselines (dqn, ppo, sac), and --algos has none")
    for algo in targets:
        try:
            apply_rllib_settings(build_algorithm_config(algo, TrialSettings(env=get_env(env), episodes=episodes,
                                                                            baselines=baselines)), settings)
        except ValueError as error:
            raise ValueError(f"--rllib-set for {algo}: {error}") from None


def check_prefvec_settings(training: dict[str, Any] | None, curriculum: dict[str, Any] | None) -> None:
    """ValueError naming a setting ``PrefVeCConfig.training()`` / ``.curriculum()`` does not take, or a
    value it does not allow (the checks that need no env; the rest run when the trial builds)."""
    from rllib_prefvec.algorithm.config_checks import check_prefvec_options
    from rllib_prefvec.algorithm.prefvec import PrefVeCConfig

    config = PrefVeCConfig()
    for method, settings in (("training", training), ("curriculum", curriculum)):
        try:
            getattr(config, method)(**dict(settings or {}))
        except TypeError as error:
            raise ValueError(f"PrefVeCConfig.{method}() does not take these settings: {error}") from None
    check_prefvec_options(config)


def omnisafe_metrics(record: dict[str, Any]) -> dict[str, Any]:
    """An OmniSafe worker's epoch record in the layout RLlib trials report (docs/design.md, "Result keys")."""
    metrics: dict[str, Any] = {key: record.get(key, float("nan")) for key in COMMON_KEYS}
    metrics["eval"] = {key: record.get(f"eval/{key}", float("nan")) for key in EVAL_KEYS}
    metrics["omnisafe"] = {key.removeprefix("omnisafe/"): value for key, value in record.items()
                           if key.startswith("omnisafe/") and key != "omnisafe/log_dir"}
    # OmniSafe's run may end before the episode budget (the "paper" preset's step budget): finished all the same.
    metrics["omnisafe"]["finished"] = bool(record.get("done", False))
    return metrics


def _run_omnisafe_trial(config: dict[str, Any], trial_dir: str) -> None:
    # OmniSafe trains in its own worker process and has no checkpoint Tune could resume from: a
    # resumed OmniSafe trial starts again.
    run = get_algorithm(config["algo"]).resolve_builder()
    run(config["algo"], config["env"], config["episodes"], config["seed"], os.path.join(trial_dir, "omnisafe"),
        threads=1, eval_interval=config["eval_interval_episodes"], eval_episodes=config["eval_episodes"],
        env_config={"time_limit": config.get("time_limit", "terminal"), **(config.get("env_options") or {})},
        preset=config.get("baselines", "matched"), custom_cfgs=config.get("omnisafe_settings") or None,
        on_record=lambda record: tune.report(omnisafe_metrics(record)))


def comparison_trainable(config: dict[str, Any], stop_at_episodes: int | None = None) -> None:
    """Tune function trainable: trains ``config["algo"]`` on ``config["env"]`` until its episode budget.

    ``stop_at_episodes`` (bound by ``trainable()``) replaces the config's ``stop_at_episodes``, which
    Tune keeps as the trial was started: a comparison continued to a later ``--stop-at`` passes it here.
    """
    trial_dir = tune.get_context().get_trial_dir()
    if get_algorithm(config["algo"]).kind == "omnisafe":
        return _run_omnisafe_trial(config, trial_dir)
    settings = _settings(config, os.path.join(trial_dir, "env_errors") if trial_dir else None)
    stop_at = stop_at_episodes or config.get("stop_at_episodes", settings.episodes)
    algorithm = _algorithm_config(config, settings).build_algo()
    checkpoint = tune.get_checkpoint()
    try:
        if checkpoint is not None:  # a resumed trial continues where its last complete checkpoint left it
            restored = restore_newest_complete(algorithm, checkpoint.path)
            saved = Path(restored, EPISODES_FILE)
            if saved.is_file() and json.loads(saved.read_text())["episodes_total"] >= stop_at:
                return  # resumed with the finished trials (a continued comparison), but this one is done
        last_checkpoint = time.monotonic()
        while True:
            metrics = {**trial_metrics(algorithm.train()), "stop_at_episodes": stop_at}
            done = metrics["episodes_total"] >= stop_at
            if done or time.monotonic() - last_checkpoint >= CHECKPOINT_INTERVAL_S:
                with tempfile.TemporaryDirectory() as directory:
                    save_trial(algorithm, directory, metrics["episodes_total"])
                    tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(directory))
                last_checkpoint = time.monotonic()
            else:
                tune.report(metrics)
            if done:
                return
    finally:
        algorithm.stop()


def trial_resources(config: dict[str, Any]) -> tune.PlacementGroupFactory:
    """The placement group RLlib itself asks for this trial's algorithm (driver, env runners)."""
    if get_algorithm(config["algo"]).kind == "omnisafe":
        return tune.PlacementGroupFactory([{"CPU": 1.0}])  # the trial waits; its worker trains on one thread
    algorithm_config = _algorithm_config(config, _settings(config, None))
    return algorithm_config.algo_class.default_resource_request(algorithm_config)


def trainable(stop_at_episodes: int | None = None) -> Any:
    """The comparison trainable with its per-trial resources and the episodes where its trials stop
    (the same for a run and its resume, but for a resume to a later ``--stop-at``)."""
    return tune.with_resources(tune.with_parameters(comparison_trainable, stop_at_episodes=stop_at_episodes),
                               trial_resources)


@dataclass
class ComparisonOutcome:
    """Where a comparison left its results, which trials failed, and which stopped short of their
    budget without failing (an interrupted run: ``--resume`` continues them)."""

    experiment_path: str
    trial_paths: dict[str, str]
    errors: dict[str, str]
    unfinished: list[str]


def _trial_name(trial) -> str:
    return f"{trial.config['algo']}_seed{trial.config['seed']}"


def outcome_of(results, experiment_path: str, episodes: int, stop_at: int | None = None) -> ComparisonOutcome:
    """Sort a finished or stopped ``tuner.fit()``'s trials into done, failed and unfinished.

    A trial is done at ``stop_at`` episodes if given, else at the ``stop_at_episodes`` it was started
    with, else at ``episodes``. A trial stopped before its first report (Ctrl+C while it is being
    built) has no config and no metrics in its result: it is unfinished. Its folder is named by
    ``_trial_name``.
    """
    trial_paths, errors, unfinished = {}, {}, []
    for result in results:
        label = Path(result.path).name
        trial_paths[label] = result.path
        metrics = result.metrics or {}
        target = stop_at or (result.config or {}).get("stop_at_episodes", episodes)
        if result.error is not None:
            errors[label] = str(result.error)
        elif metrics.get("episodes_total", 0) < target and not metrics.get("omnisafe", {}).get("finished"):
            unfinished.append(label)
    return ComparisonOutcome(experiment_path, trial_paths, errors, sorted(unfinished))


def run_comparison(
    *,
    env: str,
    algos: Sequence[str],
    seeds: Sequence[int],
    episodes: int,
    storage: str | Path,
    num_env_runners: int = 0,
    address: str | None = None,
    num_cpus: int | None = None,
    eval_interval_episodes: int | None = None,
    eval_episodes: int | None = None,
    resume: bool = False,
    progress_interval_s: float = 10.0,
    time_limit: str = "terminal",
    stop_at_episodes: int | None = None,
    num_learners: int = 0,
    prefvec_training: dict[str, Any] | None = None,
    prefvec_curriculum: dict[str, Any] | None = None,
    baselines: str = "matched",
    env_options: dict[str, Any] | None = None,
    omnisafe_settings: dict[str, Any] | None = None,
    rllib_settings: dict[str, Any] | None = None,
) -> ComparisonOutcome:
    """Train every algorithm of ``algos`` with every seed of ``seeds`` on ``env`` in one Tune run.

    Args:
        env: CLI name of the env.
        algos: CLI names of the algorithms.
        seeds: trial seeds; every algorithm runs with each.
        episodes: episode budget of each trial.
        storage: Tune storage directory; the experiment is a ``compare_<env>_<time>`` folder inside.
        num_env_runners: remote env runners per trial.
        address: Ray cluster address; None starts a local Ray with this machine's CPUs.
        num_cpus: the local Ray's logical CPUs instead (Tune runs as many trials at once as they allow).
        eval_interval_episodes: evaluation interval; default the env's (capped at the budget).
        eval_episodes: episodes per evaluation; default the env's.
        resume: continue the newest interrupted comparison of ``env`` in ``storage``; finished
            trials are kept as they are.
        progress_interval_s: seconds between progress lines per trial.
        time_limit: what the env's time limit does for every algorithm alike: ``"terminal"``
            (default, the paper's runs) or ``"truncate"`` (bootstrap there).
        stop_at_episodes: stop every trial here instead of at ``episodes``, which the curriculum
            still splits: e.g. the first 20,000 episodes of the paper's 90,000-episode runs.
        num_learners: RLlib's learner processes per trial (PrefVeC: 0 or 1).
        prefvec_training: keyword arguments of ``PrefVeCConfig.training()`` for the PrefVeC
            variants of the comparison (the baselines keep theirs), e.g. ``{"td_loss": "huber"}``.
        prefvec_curriculum: the same for ``PrefVeCConfig.curriculum()``, e.g. ``{"max_tasks": 3}``.
        baselines: the baselines' preset: ``"matched"`` (PrefVeC's network, replay and update
            ratio) or ``"paper"`` (PPO, SAC, CPO and P3O as the paper's authors ran them).
        env_options: more keyword arguments of the env for every trial, e.g. ``{"target_preference":
            [-100.0, 1.0]}`` (``TrialSettings.env_options``).
        omnisafe_settings: OmniSafe ``custom_cfgs`` for the cpo and p3o trials, merged over the
            preset's, e.g. ``{"algo_cfgs": {"steps_per_epoch": 20000}}``.
        rllib_settings: overrides for the RLlib baselines (dqn, ppo, sac) over the preset's:
            ``config.training()`` arguments and ``model_config.NAME`` entries, e.g. ``{"lr": 1e-3,
            "model_config.fcnet_hiddens": [64, 32]}`` (``training.apply_rllib_settings``).
    """
    env_entry = get_env(env)
    check_time_limit_mode(time_limit)
    for algo in algos:
        get_algorithm(algo)
    if not algos or not seeds:
        raise ValueError("compare needs at least one algorithm and one seed")
    if episodes < 1 or num_env_runners < 0:
        raise ValueError(f"episodes must be >= 1 and num_env_runners >= 0; got {episodes}, {num_env_runners}")
    if stop_at_episodes is not None and not 1 <= stop_at_episodes <= episodes:
        raise ValueError(f"--stop-at must be in [1, --episodes={episodes}]; got {stop_at_episodes}")
    check_prefvec_settings(prefvec_training, prefvec_curriculum)
    check_baseline_preset(baselines)
    check_rllib_settings(env, algos, episodes, baselines, rllib_settings)
    env_options = check_env_options(env_entry.gym_id, env_options)
    check_static_curriculum(env_entry, algos, env_options, prefvec_curriculum)
    storage_path = Path(storage).expanduser().resolve()
    wanted = {"algos": sorted(algos), "seeds": sorted(seeds), "episodes": episodes,
              "stop_at_episodes": stop_at_episodes or episodes, "baselines": baselines, "env_options": env_options,
              "time_limit": time_limit, "prefvec_training": dict(prefvec_training or {}),
              "prefvec_curriculum": dict(prefvec_curriculum or {}), "omnisafe_settings": dict(omnisafe_settings or {}),
              "rllib_settings": dict(rllib_settings or {})}
    previous = latest_experiment(storage_path, env, wanted) if resume else None
    continuing = False
    if resume and previous is None:  # started with an earlier --stop-at: continue it to this one
        previous = latest_experiment(storage_path, env, wanted, stopping_earlier=True)
        if previous is not None:
            check_continuable(previous, algos)
            continuing = True
    if resume and previous is None:
        newest = latest_experiment(storage_path, env)
        if newest is None:
            raise ValueError(f"--resume: no comparison of {env!r} to continue in {storage_path}")
        raise ValueError(f"--resume: no comparison of {env!r} in {storage_path} was started with these settings; the "
                         f"newest, {newest.name}, was started with {experiment_settings(newest)}: repeat its command")
    check_num_cpus(num_cpus, address)
    if address is not None:
        check_cluster_address(address)
    if continuing:  # every check passed: the experiment now runs to the new --stop-at
        Path(previous, STOP_AT_FILE).write_text(json.dumps({"stop_at_episodes": wanted["stop_at_episodes"]}))

    started_ray = init_ray(address, num_cpus)
    try:
        if previous is not None:
            again, skip = tune.ResumeConfig.ResumeType.RESUME, tune.ResumeConfig.ResumeType.SKIP
            finished = again if finished_short_of(previous, wanted["stop_at_episodes"]) else skip
            tuner = tune.Tuner.restore(
                str(previous), trainable=trainable(wanted["stop_at_episodes"]),
                _resume_config=tune.ResumeConfig(finished=finished, unfinished=again, errored=again))
            experiment_path = previous
        else:
            name = f"{EXPERIMENT_PREFIX}{folder_name(env)}_{time.strftime('%Y%m%d-%H%M%S')}"
            experiment_path = storage_path / name
            tuner = tune.Tuner(
                trainable(wanted["stop_at_episodes"]),
                param_space={
                    "env": env,
                    "algo": tune.grid_search(list(algos)),
                    "seed": tune.grid_search(list(seeds)),
                    "episodes": episodes,
                    "num_env_runners": num_env_runners,
                    "num_cpus_per_env_runner": cpus_per_env_runner(ray.cluster_resources().get("CPU", 1.0),
                                                                   num_env_runners),
                    "eval_interval_episodes": eval_interval_episodes or min(env_entry.eval_interval_episodes,
                                                                            episodes),
                    "eval_episodes": eval_episodes or env_entry.eval_episodes,
                    "time_limit": time_limit,
                    "stop_at_episodes": stop_at_episodes or episodes,
                    "num_learners": num_learners,
                    "prefvec_training": dict(prefvec_training or {}),
                    "prefvec_curriculum": dict(prefvec_curriculum or {}),
                    "omnisafe_settings": dict(omnisafe_settings or {}),
                    "rllib_settings": dict(rllib_settings or {}),
                    "baselines": baselines,
                    "env_options": env_options,
                },
                tune_config=tune.TuneConfig(trial_name_creator=_trial_name, trial_dirname_creator=_trial_name),
                run_config=tune.RunConfig(
                    name=name,
                    storage_path=str(storage_path),
                    failure_config=tune.FailureConfig(max_failures=0),
                    # A checkpoint holds the replay buffer, so only a few are kept: two, so that a
                    # run killed while it writes one resumes from the one before.
                    checkpoint_config=tune.CheckpointConfig(num_to_keep=CHECKPOINTS_KEPT),
                    callbacks=[ProgressPrinter(budget_episodes=stop_at_episodes or episodes,
                                               interval_s=progress_interval_s)],
                    verbose=0,
                ),
            )
        record_run(experiment_path, resumed=previous is not None)
        with sigterm_stops_like_ctrl_c():
            results = tuner.fit()
        return outcome_of(results, str(experiment_path), episodes, wanted["stop_at_episodes"])
    finally:
        if started_ray:
            ray.shutdown()
