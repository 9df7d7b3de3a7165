"""Outcome rates of fixed policies on Merge: how often simple policies merge, crash or run out of time.

What an env change does to the task, before any learning: run it at two commits and compare.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/merge_fixed_policies.py --episodes 50

Policies: ``faster`` (always action 2, +0.3 m/s per step), ``keep`` (always 1: the initial speed)
and ``random`` (uniform, one generator seeded 0). Episode k is seeded k, or, with
``--scenes-of-trial-seed N``, the episodes are the scenes every evaluation round of a Merge trial
of seed N plays (what a learnt policy there can be set beside). ``--initial-ego-speed-ms 0``
starts the ego at rest. Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from rllib_prefvec.envs.merge import MergeEnv
from rllib_prefvec.harness.library_evaluation import evaluation_env_seed

POLICIES = ("faster", "keep", "random")


def outcome_rates(env: MergeEnv, policy: str, episodes: int, first_seed: int | None = None) -> dict[str, float]:
    """Shares of episodes that merge without a crash, crash, or reach the time limit, and steps per episode.

    Episode k is seeded k; with ``first_seed`` only the first is seeded, with it, and the rest drawn in sequence.
    """
    rng = np.random.default_rng(0)
    counts, steps = {"success": 0, "collision": 0, "time_limit": 0}, 0
    for episode in range(episodes):
        if first_seed is None:
            env.reset(seed=episode)
        else:
            env.reset(seed=first_seed) if episode == 0 else env.reset()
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
    parser.add_argument("--initial-ego-speed-ms", type=float, default=None,
                        help="the ego's initial speed (default: drawn as the env draws it)")
    parser.add_argument("--scenes-of-trial-seed", type=int, default=None,
                        help="play the scenes of a Merge trial's evaluation rounds, for this trial seed")
    args = parser.parse_args()
    # A Merge trial evaluates on one remote env runner, so its runner count is 1.
    first_seed = None if args.scenes_of_trial_seed is None else evaluation_env_seed(args.scenes_of_trial_seed, 1)
    env = MergeEnv(initial_ego_speed_ms=args.initial_ego_speed_ms)
    try:
        rates = {policy: outcome_rates(env, policy, args.episodes, first_seed) for policy in POLICIES}
    finally:
        env.close()
    print(json.dumps({"episodes": args.episodes, "initial_ego_speed_ms": args.initial_ego_speed_ms,
                      "scenes_of_trial_seed": args.scenes_of_trial_seed} | rates))


if __name__ == "__main__":
    main()
