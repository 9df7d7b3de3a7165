"""``prefvec evaluate``: a trained PrefVeC library acting under any preference, without retraining.

A PrefVeC checkpoint holds one successor-feature head per trained task. Under a new preference w,
each head's action values are ψ_k(s, a)·w (generalised policy evaluation, paper Eq. 4), and GPI
acts greedily on their maximum over the heads (Eq. 6, ``rllib_prefvec.gpi.gpi_actions``). The
policies compared here:

- ``gpi``: GPI over every trained head (heads 0..active), what the trial's evaluation runs under w_T;
- ``last``: the active (last) head alone;
- ``task:K``: head K alone.

Episodes come from the checkpoint's own env and env config. The env is seeded once, as RLlib
seeds a trial's evaluation env runner (``evaluation_env_seed``), and then drawn in sequence. RLlib
reseeds that runner at the start of every evaluation round, so every round sees the same scenes,
and ``seed`` equal to the trial's seed replays them.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

EVAL_SEED_OFFSET = 1_000_000
POLICY_HELP = "gpi (GPI over all trained heads), last (the last head), task:K (head K)"
VIDEO_SUFFIXES = (".gif", ".mp4")
MODULE_PATH = Path("learner_group", "learner", "rl_module", "default_policy")


@dataclass
class Library:
    """What ``evaluate`` reads from a PrefVeC checkpoint."""

    checkpoint: Path
    module: Any
    env_id: str
    env_config: dict
    target: np.ndarray
    seed: int
    evaluation_env_runners: int = 0

    @property
    def trained_tasks(self) -> int:
        """Heads 0..active have been trained (or are being trained)."""
        return int(self.module.active_task) + 1


def find_checkpoint(path: str | Path) -> Path:
    """The checkpoint folder at ``path``: the folder itself, or a trial folder's latest ``checkpoint_*``."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path} does not exist; pass a checkpoint folder or the trial folder holding one")
    if (path / "rllib_checkpoint.json").exists():
        return path
    checkpoints = sorted(path.glob("checkpoint_*"))
    if checkpoints and (checkpoints[-1] / "rllib_checkpoint.json").exists():
        return checkpoints[-1]
    raise ValueError(f"{path} is not a PrefVeC checkpoint: it has no rllib_checkpoint.json and no checkpoint_* folder")


def load_library(path: str | Path) -> Library:
    """Load a PrefVeC checkpoint's module and its env settings; ``ValueError`` if it is not one."""
    checkpoint = find_checkpoint(path)
    from rllib_prefvec.algorithm.prefvec import PrefVeC  # imports Ray: only once the path looks right

    with open(checkpoint / "class_and_ctor_args.pkl", "rb") as handle:
        saved = pickle.load(handle)
    algorithm_class = saved["class"]
    if not (isinstance(algorithm_class, type) and issubclass(algorithm_class, PrefVeC)):
        # RLlib's name for it (the DQN baseline is a subclass of RLlib's DQN).
        name = next((cls.__name__ for cls in getattr(algorithm_class, "__mro__", ())
                     if cls.__module__.startswith("ray.rllib.")), getattr(algorithm_class, "__name__", algorithm_class))
        raise ValueError(f"{checkpoint} is a {name} checkpoint, not a PrefVeC one: it has no successor features")
    (config,), _ = saved["ctor_args_and_kwargs"]

    from ray.rllib.core.rl_module.rl_module import RLModule

    module = RLModule.from_checkpoint(checkpoint / MODULE_PATH)
    module.eval()
    return Library(checkpoint=checkpoint, module=module, env_id=str(config["env"]),
                   env_config=dict(config.get("env_config") or {}),
                   target=module.target_preference.numpy().astype(np.float64), seed=int(config.get("seed") or 0),
                   evaluation_env_runners=int(config.get("evaluation_num_env_runners") or 0))


def evaluation_env_seed(trial_seed: int, evaluation_env_runners: int) -> int:
    """The seed a trial's evaluation env is reset with at the start of every evaluation round.

    RLlib seeds an evaluation env runner with the trial's seed + 1,000,000 + its worker index (0
    for the trial's own, local runner; 1 for the first remote one, which Merge trials evaluate on)
    and, sampling a number of episodes, resets its env with that seed each time it is asked.
    """
    return trial_seed + EVAL_SEED_OFFSET + (1 if evaluation_env_runners > 0 else 0)


def check_preference(w: Sequence[float] | None, target: np.ndarray) -> np.ndarray:
    """``w`` as an array of the env's d weights (default w_T); ``ValueError`` if wrong-length or not finite."""
    if w is None:
        return target.copy()
    w = np.asarray(w, dtype=np.float64)
    if w.shape != target.shape:
        raise ValueError(f"w must have {target.shape[0]} weights, one per reward feature; got {w.tolist()}")
    if not np.all(np.isfinite(w)):
        raise ValueError(f"w must be finite; got {w.tolist()}")
    return w


def policy_heads(policy: str, trained_tasks: int) -> list[int]:
    """The heads a policy acts with; ``ValueError`` for an unknown policy or an untrained head."""
    if policy == "gpi":
        return list(range(trained_tasks))
    if policy == "last":
        return [trained_tasks - 1]
    if policy.startswith("task:"):
        try:
            head = int(policy.removeprefix("task:"))
        except ValueError:
            head = -1
        if not 0 <= head < trained_tasks:
            raise ValueError(f"policy {policy!r}: this checkpoint has trained heads 0..{trained_tasks - 1}")
        return [head]
    raise ValueError(f"unknown policy {policy!r}; choose {POLICY_HELP}")


def check_video_path(video: str | Path | None) -> Path | None:
    """``video`` as a Path with a supported suffix; ``ValueError`` otherwise."""
    if video is None:
        return None
    video = Path(video)
    if video.suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"--video must end in {' or '.join(VIDEO_SUFFIXES)}; got {video.name!r}")
    return video


def run_episodes(library: Library, w: np.ndarray, heads: list[int], episodes: int, seed: int,
                 recorder=None) -> dict[str, float]:
    """Greedy episodes of GPI over ``heads`` under ``w``, the env seeded as for trial seed ``seed``:
    outcome rates and mean return under w."""
    import torch

    from rllib_prefvec.envs.time_limit import make_with_time_limit
    from rllib_prefvec.gpi import gpi_actions

    render_mode = recorder.render_mode if recorder is not None else None
    env = make_with_time_limit(library.env_id, **library.env_config, **({"render_mode": render_mode} if render_mode else {}))
    w_tensor = torch.as_tensor(w, dtype=torch.float32)
    collisions = successes = 0
    returns = []
    try:
        obs, _ = env.reset(seed=evaluation_env_seed(seed, library.evaluation_env_runners))
        for episode in range(episodes):
            episode_return, done = 0.0, False
            if recorder is not None:
                recorder.frame(env, episode)
            while not done:
                with torch.no_grad():
                    psi = library.module.psi(torch.as_tensor(np.asarray(obs)[None]))[heads]
                    action = int(gpi_actions(psi, w_tensor)[0])
                obs, _, terminated, truncated, info = env.step(action)
                episode_return += float(np.dot(info["phi"], w))
                done = terminated or truncated
                if recorder is not None:
                    recorder.frame(env, episode)
            returns.append(episode_return)
            collisions += bool(info.get("is_collision", False))
            successes += bool(info.get("is_success", False))
            obs, _ = env.reset()
    finally:
        env.close()
    return {"episodes": episodes, "success_rate": successes / episodes, "collision_rate": collisions / episodes,
            "return_mean": float(np.mean(returns))}


def evaluate(checkpoint: str | Path, w: Sequence[float] | Sequence[Sequence[float]] | None = None,
             episodes: int = 100, seed: int | None = None, policies: Sequence[str] = ("gpi",),
             video: str | Path | None = None, video_episodes: int = 3, render: str | None = None) -> dict[str, Any]:
    """Evaluate a PrefVeC checkpoint's library under one or more preferences and policies.

    Args:
        checkpoint: a checkpoint folder of ``prefvec train``/``compare``, or the trial folder holding it.
        w: one preference (d weights) or a list of them; default the env's w_T.
        episodes: greedy episodes per (w, policy).
        seed: the env is seeded as a trial of this seed seeds its evaluation env
            (``evaluation_env_seed``); default the trial's own seed, which replays the episodes
            of every one of its evaluation rounds.
        policies: ``"gpi"``, ``"last"`` or ``"task:K"`` (see the module docstring).
        video: a ``.gif`` or ``.mp4`` file to record the first ``video_episodes`` of the first (w, policy).
        video_episodes: episodes recorded into ``video`` (or printed with ``render="ansi"``).
        render: the env's render mode to record with (``"ansi"`` for GridWorld, ``"rgb_array"`` for
            Intersection); ``"ansi"`` without ``video`` prints the frames.

    Returns:
        ``{"checkpoint", "env", "trained_tasks", "rows"}``; each row holds ``w``, ``policy``,
        ``episodes``, ``success_rate``, ``collision_rate`` and ``return_mean`` (under that w).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1; got {episodes}")
    if not policies:
        raise ValueError(f"name at least one policy: {POLICY_HELP}")
    video = check_video_path(video)
    library = load_library(checkpoint)
    preferences = [None] if w is None else ([w] if np.ndim(w) == 1 else list(w))
    preferences = [check_preference(p, library.target) for p in preferences]
    heads = {policy: policy_heads(policy, library.trained_tasks) for policy in policies}
    recorder = None
    if video is not None or render is not None:
        from rllib_prefvec.harness.video import VideoRecorder

        recorder = VideoRecorder.for_env(library.env_id, video_episodes, render)
        if video is None and render != "ansi":
            raise ValueError(f"render={render!r} needs a video file to write the frames to")
    seed = library.seed if seed is None else seed
    rows = []
    for preference in preferences:
        for policy in policies:
            rates = run_episodes(library, preference, heads[policy], episodes, seed, recorder)
            if recorder is not None:
                if video is not None:
                    recorder.save(video)
                else:
                    print("\n\n".join(recorder.text_frames))
                recorder = None  # only the first (w, policy) is recorded
            rows.append({"w": preference.tolist(), "policy": policy, **rates})
    return {"checkpoint": str(library.checkpoint), "env": library.env_id, "trained_tasks": library.trained_tasks,
            "seed": seed, "rows": rows}


def format_table(result: dict[str, Any]) -> str:
    """The rows of ``evaluate`` as a markdown table."""
    lines = [f"{result['env']}, {result['trained_tasks']} trained task(s), seed {result['seed']}, "
             f"{result['checkpoint']}", "",
             "| w | policy | episodes | success | collisions | mean return under w |",
             "| --- | --- | --- | --- | --- | --- |"]
    for row in result["rows"]:
        w = "[" + ", ".join(f"{x:g}" for x in row["w"]) + "]"
        lines.append(f"| {w} | {row['policy']} | {row['episodes']} | {row['success_rate']:.3f} | "
                     f"{row['collision_rate']:.3f} | {row['return_mean']:.3f} |")
    return "\n".join(lines)
