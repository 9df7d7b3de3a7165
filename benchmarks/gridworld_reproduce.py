"""Reproduce the paper's GridWorld comparison (Fig. 2a), and ablate PrefVeC's settings one at a time.

Trains each algorithm for each seed with the same harness as `prefvec train`, one trial after the
other. As soon as a trial finishes, its row (final and per-round evaluation, curriculum, wall time)
is appended to ``<storage>/rows.jsonl`` and the table of every row so far is rewritten to
``<storage>/table.md``, so an interrupted sitting loses only the trial that was running.
It never writes under ``docs/``: copy what you measured there by hand, with the command.

    # the paper's run: PrefVeC_D / PrefVeC_S and DQN, 20,000 episodes, 3 seeds
    .venv/bin/python benchmarks/gridworld_reproduce.py --algos prefvec_d,prefvec_s,dqn --seeds 3

    # one ablation row: the first 6,000 episodes of the 20,000-episode run, one setting reverted
    .venv/bin/python benchmarks/gridworld_reproduce.py --algos prefvec_d --seeds 1 --stop-at 6000 \
        --label "target sync 10" --set target_network_update_freq=10

``--set NAME=VALUE`` (JSON value) goes to PrefVeC's ``.training()`` and ``--curriculum NAME=VALUE``
to its ``.curriculum()``; neither reaches a baseline. ``--time-limit truncate`` changes the env for
every algorithm alike.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from rllib_prefvec.harness.training import run_training
from rllib_prefvec.harness.registry import get_algorithm
from rllib_prefvec.harness.arguments import parse_settings
from rllib_prefvec.harness.results import episodes_to_threshold, evaluation_rounds, load_progress, mean_std

PREFVEC_ALGOS = ("prefvec_d", "prefvec_s", "fastrl", "prefvec_d_per")


def curriculum_of(trial_path: str) -> list[dict]:
    """The task switches of a PrefVeC trial: episode and w_collision at each change of task."""
    progress = load_progress(trial_path)
    if "curriculum/task" not in progress:
        return []
    tasks, switches = progress["curriculum/task"].to_numpy(), []
    w_columns = [c for c in progress.columns if c.startswith("curriculum/w/")]
    for row in range(len(progress)):
        if row == 0 or tasks[row] != tasks[row - 1]:
            switches.append({"task": int(tasks[row]), "episode": int(progress["episodes_total"].iloc[row]),
                             "w": [float(progress[c].iloc[row]) for c in w_columns]})
    return switches


def final_evaluation(checkpoint: str, episodes: int, seed: int, time_limit: str = "terminal") -> dict:
    """Success and collision rates of the checkpoint's greedy policy (GPI for PrefVeC) over ``episodes``.

    The published code ends its runs with a 1,000-episode evaluation; this draws them from one
    GridWorld seeded with seed + 10**6, the seed of RLlib's evaluation env runner: the episodes are
    not training episodes, and their start states are those the evaluation rounds saw (GridWorld
    has a few dozen distinct starts).
    """
    from ray.rllib.core import DEFAULT_MODULE_ID
    from ray.rllib.core.rl_module.rl_module import RLModule

    import rllib_prefvec  # noqa: F401  (registers the env)

    module = RLModule.from_checkpoint(os.path.join(checkpoint, "learner_group", "learner", "rl_module", DEFAULT_MODULE_ID))
    env = gym.make("prefvec/GridWorld-v0", time_limit=time_limit)
    successes = collisions = 0
    obs, _ = env.reset(seed=seed + 10**6)
    for _ in range(episodes):
        done = False
        while not done:
            with torch.no_grad():
                action = module.forward_inference({"obs": torch.as_tensor(obs[None])})["actions"]
            obs, _, terminated, truncated, info = env.step(int(np.asarray(action).reshape(-1)[0]))
            done = terminated or truncated
        successes += bool(info["is_success"])
        collisions += bool(info["is_collision"])
        obs, _ = env.reset()
    return {"episodes": episodes, "success": successes / episodes, "collision": collisions / episodes}


def run_one(algo: str, seed: int, args: argparse.Namespace, training: dict, curriculum: dict) -> dict:
    started = time.monotonic()
    overrides = dict(training) if algo in PREFVEC_ALGOS else {}
    outcome = run_training(env="gridworld", algo=algo, episodes=args.episodes, seed=seed, storage=args.storage,
                           num_env_runners=args.num_env_runners, eval_interval_episodes=args.eval_interval,
                           eval_episodes=args.eval_episodes, training_overrides=overrides or None,
                           curriculum_overrides=(curriculum or None) if algo in PREFVEC_ALGOS else None,
                           time_limit=args.time_limit, stop_episodes=args.stop_at)
    wall = time.monotonic() - started
    row = {"label": args.label, "algo": algo, "seed": seed, "budget": args.episodes, "stop_at": args.stop_at,
           "time_limit": args.time_limit, "training": overrides, "curriculum_settings": curriculum,
           "wall_s": round(wall, 1), "trial": outcome.trial_path, "error": repr(outcome.error) if outcome.error else None}
    if outcome.error is None:
        rounds = evaluation_rounds(load_progress(outcome.trial_path))
        row.update({
            "episodes": int(outcome.last_result["episodes_total"]),
            "success": float(rounds["success_rate"].iloc[-1]),
            "collision": float(rounds["collision_rate"].iloc[-1]),
            "to_threshold": episodes_to_threshold(rounds),
            "rounds": [[int(e), float(s), float(c)] for e, s, c in
                       zip(rounds["at_episodes"], rounds["success_rate"], rounds["collision_rate"])],
            "curriculum": curriculum_of(outcome.trial_path),
            "checkpoint": outcome.checkpoint_path,
        })
        if args.final_eval_episodes and outcome.checkpoint_path:
            row["final_eval"] = final_evaluation(outcome.checkpoint_path, args.final_eval_episodes, seed,
                                                 args.time_limit)
    return row


def markdown(rows: list[dict]) -> str:
    lines = [
        f"Machine: {platform.machine()}, {platform.processor() or 'cpu'}; table written {time.strftime('%Y-%m-%d %H:%M')}.",
        "",
        "| label | algorithm | seeds | budget (stopped at) | last eval success | last eval collisions "
        "| 1,000-episode final eval success / collisions | episodes to success ≥ 90% & collisions ≤ 2% "
        "| wall time per run |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault((row["label"], row["algo"], row["budget"], row["stop_at"]), []).append(row)
    for (label, algo, budget, stop_at), runs in groups.items():
        done = [r for r in runs if r["error"] is None]
        if not done:
            lines.append(f"| {label} | {algo} | 0 of {len(runs)} (failed) | {budget} | | | | | |")
            continue
        reached = [r["to_threshold"] for r in done]
        never = sum(1 for r in reached if r != r)
        to_threshold = mean_std(reached, decimals=0) if never < len(done) else "never"
        finals = [r["final_eval"] for r in done if r.get("final_eval")]
        final = (f"{mean_std([f['success'] for f in finals])} / {mean_std([f['collision'] for f in finals])}"
                 if finals else "n/a")
        if 0 < never < len(done):
            to_threshold += f" ({never} of {len(done)} never)"
        lines.append(
            f"| {label} | {algo} | {len(done)} | {budget}" + (f" ({stop_at})" if stop_at else "") +
            f" | {mean_std([r['success'] for r in done])} | {mean_std([r['collision'] for r in done])} "
            f"| {final} | {to_threshold} | {np.mean([r['wall_s'] for r in done]) / 60:.1f} min |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20_000, help="budget per run (paper: 20,000)")
    parser.add_argument("--stop-at", type=int, default=None, help="stop each run at this many episodes")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--algos", default="prefvec_d,prefvec_s,dqn")
    parser.add_argument("--label", default="defaults", help="name of this setting in the table")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="a PrefVeC .training() setting (repeatable)")
    parser.add_argument("--curriculum", action="append", default=[], metavar="NAME=VALUE",
                        help="a PrefVeC .curriculum() setting (repeatable)")
    parser.add_argument("--time-limit", choices=("terminal", "truncate"), default="terminal")
    parser.add_argument("--num-env-runners", type=int, default=0)
    parser.add_argument("--eval-interval", type=int, default=500)
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--final-eval-episodes", type=int, default=1000,
                        help="episodes of the last checkpoint's greedy policy after each run (0: none)")
    parser.add_argument("--storage", default="prefvec_results/gridworld_reproduce")
    args = parser.parse_args()
    algos = args.algos.split(",")
    for algo in algos:
        get_algorithm(algo)
    training, curriculum = parse_settings(args.set, "--set"), parse_settings(args.curriculum, "--curriculum")
    if Path(args.storage).resolve().is_relative_to(Path(__file__).resolve().parents[1] / "docs"):
        raise SystemExit("--storage must not be under docs/: this script never writes there")
    storage = Path(args.storage)
    storage.mkdir(parents=True, exist_ok=True)
    rows_path, table_path = storage / "rows.jsonl", storage / "table.md"
    for algo in algos:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            row = run_one(algo, seed, args, training, curriculum)
            with rows_path.open("a") as file:
                file.write(json.dumps(row) + "\n")
            rows = [json.loads(line) for line in rows_path.read_text().splitlines() if line.strip()]
            table_path.write_text(markdown(rows))
            print(f"{algo} seed {seed}: " + json.dumps({k: row.get(k) for k in
                  ("label", "success", "collision", "to_threshold", "wall_s", "error")}), flush=True)
    print(table_path.read_text())


if __name__ == "__main__":
    main()
