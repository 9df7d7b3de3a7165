"""Outcome rates of fixed policies on Merge: how often simple policies merge, crash or run out of time.

What an env change does to the task, before any learning: run it at two commits and compare.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/merge_fixed_policies.py --episodes 50

Policies: ``faster`` (always action 2, +0.3 m/s per step), ``keep`` (always 1: the initial speed)
and ``random`` (uniform, one generator seeded 0). Episode k is seeded k. Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from rllib_prefvec.envs.merge import MergeEnv

POLICIES = ("faster", "keep", "random")


def outcome_rates(env: MergeEnv, policy: str, episodes: int) -> dict[str, float]:
    """Shares of episodes that merge without a crash, crash, or reach the time limit, and steps per episode."""
    rng = np.random.default_rng(0)
    counts, steps = {"success": 0, "collision": 0, "time_limit": 0}, 0
    for episode in range(episodes):
        env.reset(seed=episode)
        while True:
            action = {"faster": 2, "keep": 1}[policy] if policy != "random" else int(rng.integers(3))
            _, _, terminated, truncated, info = env.step(action)
            steps += 1
            if terminated or truncated:
                break
        outcome = "success" if info["is_success"] else "collision" if info["is_collision"] else "time_limit"
        counts[outcome] += 1
    return {key: round(count / episodes, 3) for key, count in counts.items()} | {
        "steps_per_episode": round(steps / episodes, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    args = parser.parse_args()
    env = MergeEnv()
    try:
        rates = {policy: outcome_rates(env, policy, args.episodes) for policy in POLICIES}
    finally:
        env.close()
    print(json.dumps({"episodes": args.episodes} | rates))


if __name__ == "__main__":
    main()
