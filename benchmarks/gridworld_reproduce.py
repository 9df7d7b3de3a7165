"""Reproduce the paper's GridWorld comparison (Fig. 2a) and write a markdown table.

Trains each algorithm for each seed with the same harness as `prefvec train`, one trial after the
other, then reports the final evaluation success and collision rates (mean ± std over seeds) and
the training episodes until evaluation success >= 90% with collisions <= 2%.

    .venv/bin/python benchmarks/gridworld_reproduce.py --episodes 20000 --seeds 3 \
        --algos prefvec_d,prefvec_s,fastrl,dqn --out docs/results-gridworld.md

The paper: PrefVeC ~100% success and ~0 collisions after ~6,000 episodes; DQN stays idle.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

from rllib_prefvec.harness import run_training
from rllib_prefvec.results import episodes_to_threshold, evaluation_rounds, load_progress, mean_std


def run(algos: list[str], seeds: int, episodes: int, storage: str, num_env_runners: int, eval_interval: int,
        eval_episodes: int, first_seed: int = 0, training_overrides: dict | None = None) -> dict[str, list[dict]]:
    rows: dict[str, list[dict]] = {algo: [] for algo in algos}
    for algo in algos:
        for seed in range(first_seed, first_seed + seeds):
            started = time.monotonic()
            outcome = run_training(env="gridworld", algo=algo, episodes=episodes, seed=seed, storage=storage,
                                   num_env_runners=num_env_runners, eval_interval_episodes=eval_interval,
                                   eval_episodes=eval_episodes, training_overrides=training_overrides)
            wall = time.monotonic() - started
            if outcome.error is not None:
                raise SystemExit(f"{algo} seed {seed} failed: {outcome.error}")
            rounds = evaluation_rounds(load_progress(outcome.trial_path))
            rows[algo].append({
                "seed": seed,
                "success": float(rounds["success_rate"].iloc[-1]),
                "collision": float(rounds["collision_rate"].iloc[-1]),
                "to_threshold": episodes_to_threshold(rounds),
                "episodes": int(outcome.last_result["episodes_total"]),
                "wall_s": wall,
                "trial": outcome.trial_path,
            })
            print(f"{algo} seed {seed}: {rows[algo][-1]}", flush=True)
    return rows


def markdown(rows: dict[str, list[dict]], args: argparse.Namespace) -> str:
    lines = [
        f"GridWorld, {args.episodes} episodes per run, {args.seeds} seed(s), {args.num_env_runners} env runner(s), "
        f"evaluation every {args.eval_interval} episodes for {args.eval_episodes} episodes (greedy / GPI under w_T)"
        + (", time limit treated as terminal." if args.truncation_is_terminal else "."),
        f"Machine: {platform.machine()}, {platform.processor() or 'cpu'}, measured {time.strftime('%Y-%m-%d')}.",
        "",
        "| algorithm | seeds | final eval success | final eval collisions | episodes to success ≥ 90% & collisions ≤ 2% | wall time per run |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for algo, runs in rows.items():
        reached = [r["to_threshold"] for r in runs]
        never = sum(1 for r in reached if r != r)
        to_threshold = mean_std(reached, decimals=0) if never < len(runs) else "never"
        if 0 < never < len(runs):
            to_threshold += f" ({never} of {len(runs)} never)"
        lines.append(
            f"| {algo} | {len(runs)} | {mean_std([r['success'] for r in runs])} | "
            f"{mean_std([r['collision'] for r in runs])} | {to_threshold} | "
            f"{np.mean([r['wall_s'] for r in runs]) / 60:.1f} min |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20_000, help="budget per run (paper: 20,000)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--truncation-is-terminal", action="store_true",
                        help="PrefVeC ablation: no bootstrapping at the 20-step time limit")
    parser.add_argument("--algos", default="prefvec_d,prefvec_s,fastrl,dqn")
    parser.add_argument("--num-env-runners", type=int, default=0)
    parser.add_argument("--eval-interval", type=int, default=500)
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--storage", default="prefvec_results/gridworld_reproduce")
    parser.add_argument("--out", default=None, help="also write the table to this markdown file")
    args = parser.parse_args()
    overrides = {"truncation_is_terminal": True} if args.truncation_is_terminal else None
    rows = run(args.algos.split(","), args.seeds, args.episodes, args.storage, args.num_env_runners,
               args.eval_interval, args.eval_episodes, args.first_seed, overrides)
    table = markdown(rows, args)
    print(table)
    if args.out:
        Path(args.out).write_text(table)


if __name__ == "__main__":
    main()
