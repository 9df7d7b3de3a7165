"""Train OmniSafe 0.5.0's CPO or P3O on one of our envs and stream per-epoch records (docs/design.md, "Baselines" and "Result keys").

Training runs in a separate worker process (multiprocessing "spawn"): OmniSafe's ``seed_all`` sets
``torch.use_deterministic_algorithms(True)`` for the whole process (omnisafe/utils/tools.py:157),
and ``import omnisafe`` installs a ``safety_gymnasium`` stand-in; neither may leak into the caller
(a Ray Tune trial, say). The worker sends one record per OmniSafe epoch through a
``multiprocessing`` queue; ``run_omnisafe`` hands each to ``on_record`` in the calling process as it
arrives, and returns them all at the end.

Presets (``baselines.omnisafe_cmdp``): ``"matched"`` trains OmniSafe's Gaussian actor on a Box
action, reward without the collision term, 0/1 cost, cost limit 0.02, our MLP 64-32 and lr 1e-3;
``"paper"`` is the authors' setting: the categorical actor of ``baselines.omnisafe_categorical`` on
the env's Discrete action, full φ·w_T reward, cost 1000 per collision, cost limit 25,
``steps_per_epoch`` 500 and OmniSafe's YAML defaults otherwise (their driver, ``szkLaszlo/PrefVec``
branch ``safeRL_baseline``, ``safe_algo/safe_experiments.py``, ran 300,000 steps on GridWorld).

Budget: we count episodes, OmniSafe counts steps. An epoch is ``steps_per_epoch`` steps:
``episodes_per_epoch`` episodes' worth of the env's ``max_episode_steps`` under "matched", 500
under "paper". OmniSafe resets the env at each epoch start, dropping the running episode, so every
epoch finishes at least ``steps_per_epoch // max_episode_steps`` episodes; OmniSafe gets enough
epochs for the budget if all episodes ran to the time limit, and the worker stops it after the
first epoch that reaches the budget (so ``episodes_total`` may exceed ``episodes`` by up to one
epoch's episodes).

Records (all numeric, except ``omnisafe/log_dir``): ``epoch``, ``episodes_total``,
``env_steps_total``, ``episodes_this_epoch``; over the last 100 training episodes
``collision_rate``, ``success_rate``, ``episode_return_mean`` (full φ·w_T return) and
``episode_len_mean``; OmniSafe's own 50-episode moving averages ``omnisafe/EpRet``, ``omnisafe/EpCost``,
``omnisafe/EpLen`` (in the preset's reward and cost); the deterministic policy's latest evaluation
``eval/collision_rate``, ``eval/success_rate``, ``eval/episode_return_mean``, ``eval/num_episodes``, ``eval/at_episodes``
(repeated between rounds, NaN / -1 before the first, as ``rllib_prefvec.harness.metrics_callback`` does);
``time_total_s``, ``worker_pid`` and ``done`` (True on the last record).
"""

from __future__ import annotations

import copy
import importlib.util
import math
import multiprocessing as mp
import queue as queue_module
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from baselines.omnisafe_cmdp import (
    DEFAULT_COST_LIMITS,
    MATCHED,
    PAPER,
    check_preset,
    resolve_env_entry,
)

ALGORITHMS: dict[str, str] = {"cpo": "CPO", "p3o": "P3O"}
HIDDEN_SIZES = [64, 32]
DEFAULT_EPISODES_PER_EPOCH = 20  # "matched"
PAPER_STEPS_PER_EPOCH = 500
# "paper": the authors' step budgets (safe_algo/safe_experiments.py: total_steps 300,000 on the grid,
# 1,150,000 otherwise, i.e. Intersection; they ran no OmniSafe baseline on Merge). A run ends at its
# episode budget or there, whichever comes first.
PAPER_TOTAL_STEPS: dict[str, int] = {"gridworld": 300_000, "intersection": 1_150_000}
LEARNING_RATE = 1e-3
WORKER_LOG = "omnisafe_worker.log"

Record = dict[str, Any]


@dataclass(frozen=True)
class OmniSafeRunSpec:
    """A validated run, as sent to the worker process (picklable); fields as in ``run_omnisafe``, plus:

    :param gym_id: gymnasium id of the env.
    :param steps_per_epoch: OmniSafe's ``algo_cfgs.steps_per_epoch`` (at least the env's time limit).
    :param epochs: the most epochs OmniSafe runs (enough for the budget at the time limit).
    """

    algo: str
    gym_id: str
    episodes: int
    seed: int
    output_dir: str
    threads: int
    steps_per_epoch: int
    epochs: int
    eval_interval: int
    eval_episodes: int
    cost_limit: float
    env_config: dict[str, Any] = field(default_factory=dict)
    custom_cfgs: dict[str, Any] = field(default_factory=dict)
    quiet: bool = True
    preset: str = MATCHED


def _deep_merge(base: Mapping[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = _deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def omnisafe_custom_cfgs(spec: OmniSafeRunSpec) -> dict[str, Any]:
    """The ``custom_cfgs`` given to ``omnisafe.Agent`` for ``spec``.

    "matched": the paper's MLP 64-32 for actor and critics, lr 1e-3 where the algorithm has one
    (CPO's actor step is set by its trust region, so its actor lr stays None), a constant lr (the
    epoch count is only an upper bound, so a linear decay would end at an arbitrary point).
    "paper": the categorical actor and OmniSafe's YAML model settings, as the authors ran it.
    Both: our seed, budget, cost limit, one CPU env, logs in ``output_dir``, no TensorBoard.
    """
    if spec.preset == PAPER:
        model: dict[str, Any] = {"actor_type": "discrete"}
    else:
        actor: dict[str, Any] = {"hidden_sizes": list(HIDDEN_SIZES)}
        if spec.algo != "cpo":
            actor["lr"] = LEARNING_RATE
        model = {"linear_lr_decay": False, "actor": actor,
                 "critic": {"hidden_sizes": list(HIDDEN_SIZES), "lr": LEARNING_RATE}}
    ours = {
        "seed": spec.seed,
        "train_cfgs": {"device": "cpu", "torch_threads": spec.threads, "vector_env_nums": 1, "parallel": 1,
                       "total_steps": spec.steps_per_epoch * spec.epochs},
        "algo_cfgs": {"steps_per_epoch": spec.steps_per_epoch, "cost_limit": float(spec.cost_limit)},
        "logger_cfgs": {"log_dir": spec.output_dir, "use_tensorboard": False, "use_wandb": False},
        "model_cfgs": model,
    }
    return _deep_merge(ours, spec.custom_cfgs)


def _default_cfgs(algo: str) -> dict[str, Any]:
    """OmniSafe's YAML defaults of ``algo``, read without importing OmniSafe (~10 s)."""
    import yaml

    found = importlib.util.find_spec("omnisafe")
    if found is None or not found.submodule_search_locations:
        raise ModuleNotFoundError("OmniSafe is not installed; run `make install` (see baselines/omnisafe_compat.py)")
    path = Path(list(found.submodule_search_locations)[0]) / "configs" / "on-policy" / f"{ALGORITHMS[algo]}.yaml"
    return yaml.safe_load(path.read_text(encoding="utf-8"))["defaults"]


def _check_cfg_keys(cfgs: Mapping[str, Any], defaults: Mapping[str, Any], prefix: str = "") -> None:
    # OmniSafe's own check (tools.py:256-279) stops at the first None value; check every key.
    for key, value in cfgs.items():
        if key not in defaults:
            hint = (" (OmniSafe's CPO/P3O configs have no env_cfgs; pass env_config= instead)"
                    if key == "env_cfgs" else "")
            raise KeyError(f"custom_cfgs key '{prefix}{key}' is not an OmniSafe setting of this algorithm{hint}")
        if isinstance(value, Mapping) and isinstance(defaults[key], Mapping):
            _check_cfg_keys(value, defaults[key], f"{prefix}{key}.")


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer; got {value!r}")
    return value


def _steps_per_epoch(preset: str, entry: Any, episodes_per_epoch: int | None, custom: Mapping[str, Any]) -> int:
    """OmniSafe's steps per epoch: episodes' worth of the time limit ("matched") or the authors' 500 ("paper")."""
    if preset == MATCHED:
        return _positive_int("episodes_per_epoch", DEFAULT_EPISODES_PER_EPOCH if episodes_per_epoch is None
                             else episodes_per_epoch) * entry.max_episode_steps
    if episodes_per_epoch is not None:
        raise ValueError("the paper preset sets steps_per_epoch=500, not episodes_per_epoch; change it with "
                         "custom_cfgs={'algo_cfgs': {'steps_per_epoch': ...}}")
    steps = _positive_int("algo_cfgs.steps_per_epoch",
                          custom.get("algo_cfgs", {}).get("steps_per_epoch", PAPER_STEPS_PER_EPOCH))
    if steps < entry.max_episode_steps:  # an epoch would finish no episode: the budget would never be reached
        raise ValueError(f"steps_per_epoch must be at least the env's time limit, {entry.max_episode_steps}; "
                         f"got {steps}")
    return steps


def make_run_spec(algo: str, env_name: str, episodes: int, seed: int, output_dir: str, threads: int = 1, *,
                  eval_interval: int | None = None, eval_episodes: int | None = None,
                  episodes_per_epoch: int | None = None, cost_limit: float | None = None,
                  env_config: Mapping[str, Any] | None = None, custom_cfgs: Mapping[str, Any] | None = None,
                  quiet: bool = True, preset: str = MATCHED) -> OmniSafeRunSpec:
    """Validate ``run_omnisafe``'s arguments (same meaning) into a spec; raises ValueError/KeyError."""
    if not isinstance(algo, str) or algo.lower() not in ALGORITHMS:
        raise ValueError(f"unknown algo {algo!r}; choose one of: {', '.join(ALGORITHMS)}")
    algo = algo.lower()
    preset = check_preset(preset)
    entry = resolve_env_entry(env_name)
    _positive_int("episodes", episodes)
    _positive_int("threads", threads)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer; got {seed!r}")
    cost_limit = DEFAULT_COST_LIMITS[preset] if cost_limit is None else cost_limit
    if isinstance(cost_limit, bool) or not isinstance(cost_limit, (int, float)) or not math.isfinite(cost_limit) \
            or cost_limit < 0:
        raise ValueError(f"cost_limit must be a finite number >= 0; got {cost_limit!r}")
    eval_interval = _positive_int("eval_interval", eval_interval if eval_interval is not None
                                  else min(entry.eval_interval_episodes, episodes))
    eval_episodes = _positive_int("eval_episodes", eval_episodes if eval_episodes is not None else entry.eval_episodes)
    custom = copy.deepcopy(dict(custom_cfgs or {}))
    _check_cfg_keys(custom, _default_cfgs(algo))
    steps_per_epoch = _steps_per_epoch(preset, entry, episodes_per_epoch, custom)
    epochs = math.ceil(episodes / (steps_per_epoch // entry.max_episode_steps))
    if preset == PAPER and entry.name in PAPER_TOTAL_STEPS:
        epochs = min(epochs, math.ceil(PAPER_TOTAL_STEPS[entry.name] / steps_per_epoch))
    return OmniSafeRunSpec(
        algo=algo, gym_id=entry.gym_id, episodes=episodes, seed=seed,
        output_dir=str(Path(output_dir).expanduser().resolve()), threads=threads,
        steps_per_epoch=steps_per_epoch, epochs=epochs,
        eval_interval=eval_interval, eval_episodes=eval_episodes, cost_limit=float(cost_limit),
        env_config=dict(env_config or {}), custom_cfgs=custom, quiet=quiet, preset=preset,
    )


def run_omnisafe(algo: str, env_name: str, episodes: int, seed: int, output_dir: str, threads: int = 1, *,
                 eval_interval: int | None = None, eval_episodes: int | None = None,
                 episodes_per_epoch: int | None = None, cost_limit: float | None = None,
                 env_config: Mapping[str, Any] | None = None, custom_cfgs: Mapping[str, Any] | None = None,
                 on_record: Callable[[Record], None] | None = None, quiet: bool = True,
                 poll_interval_s: float = 1.0, preset: str = MATCHED) -> list[Record]:
    """Train OmniSafe ``algo`` on ``env_name`` for ``episodes`` episodes in a worker process.

    :param algo: ``"cpo"`` or ``"p3o"``.
    :param env_name: CLI name (``"gridworld"``), gymnasium id or OmniSafe id of the env.
    :param episodes: training budget in episodes (>= 1).
    :param seed: seed of OmniSafe (torch, numpy) and of the training env.
    :param output_dir: directory for OmniSafe's logs and model files.
    :param threads: torch threads of the worker.
    :param eval_interval: evaluate the deterministic policy every this many training episodes
        (and at the first and last epoch); default the env's, capped at ``episodes``.
    :param eval_episodes: episodes per evaluation round; default the env's.
    :param episodes_per_epoch: "matched" only: an epoch is this many episodes' worth of the env's
        time limit in steps (default 20). "paper" epochs are 500 steps (or custom_cfgs'
        ``algo_cfgs.steps_per_epoch``, at least the time limit).
    :param cost_limit: OmniSafe's cost limit, in expected cost per episode; default the preset's:
        0.02 collisions ("matched", <= 2% of episodes) or 25 ("paper", 1000 per collision: ~2.5%).
    :param env_config: keyword arguments of the training env (the evaluation env adds the
        registry's evaluation config, e.g. ``backend="traci"`` for Merge).
    :param custom_cfgs: more OmniSafe ``custom_cfgs``, merged over ours (keys checked up front).
    :param on_record: called in this process with each epoch's record as it arrives.
    :param quiet: write the worker's stdout/stderr (OmniSafe's tables, progress bars) to
        ``output_dir/omnisafe_worker.log`` instead of this process's.
    :param poll_interval_s: how often to check that the worker is still alive while waiting.
    :param preset: ``"matched"`` or ``"paper"`` (module docstring).
    :return: all records, oldest first.
    :raises RuntimeError: if the worker fails; its traceback and log tail are in the message.
    """
    spec = make_run_spec(algo, env_name, episodes, seed, output_dir, threads, eval_interval=eval_interval,
                         eval_episodes=eval_episodes, episodes_per_epoch=episodes_per_epoch,
                         cost_limit=cost_limit, env_config=env_config, custom_cfgs=custom_cfgs, quiet=quiet,
                         preset=preset)
    Path(spec.output_dir).mkdir(parents=True, exist_ok=True)
    from baselines.omnisafe_worker import worker_main  # it imports this module

    context = mp.get_context("spawn")
    messages = context.Queue()
    worker = context.Process(target=worker_main, args=(spec, messages), daemon=True,
                             name=f"omnisafe-{spec.algo}-{spec.gym_id}")
    worker.start()
    records: list[Record] = []
    try:
        while True:
            try:
                kind, payload = messages.get(timeout=poll_interval_s)
            except queue_module.Empty:
                if worker.is_alive():
                    continue
                try:  # the worker may have sent its last message just before exiting
                    kind, payload = messages.get(timeout=poll_interval_s)
                except queue_module.Empty:
                    raise RuntimeError(f"OmniSafe worker (pid {worker.pid}) exited with code {worker.exitcode} "
                                       f"before finishing{_log_tail(spec)}") from None
            if kind == "record":
                records.append(payload)
                if on_record is not None:
                    on_record(payload)
            elif kind == "error":
                raise RuntimeError(f"OmniSafe worker (pid {worker.pid}) failed:\n{payload}{_log_tail(spec)}")
            else:
                break
        worker.join(timeout=60)
    finally:
        if worker.is_alive():
            worker.terminate()
            worker.join(timeout=10)
        messages.close()
    return records


def _log_tail(spec: OmniSafeRunSpec, lines: int = 30) -> str:
    path = Path(spec.output_dir) / WORKER_LOG
    if not spec.quiet or not path.exists():
        return ""
    tail = path.read_text(encoding="utf-8", errors="replace").splitlines()[-lines:]
    return f"\n--- last lines of {path} ---\n" + "\n".join(tail)
