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
from dataclasses import dataclass
from typing import Callable

import numpy as np

from rllib_prefvec.envs.merge import MergeEnv
from rllib_prefvec.harness.library_evaluation import evaluation_env_seed

POLICIES = ("faster", "keep", "random")


@dataclass
class Episode:
    """One played episode: how it ended and the actions taken."""

    outcome: str  # "success", "collision" or "time_limit"
    actions: list[int]


def play(env: MergeEnv, act: Callable[[np.ndarray], int], episodes: int,
         first_seed: int | None = None) -> list[Episode]:
    """Play ``episodes`` episodes with ``act(observation) -> action``.

    Episode k is seeded k; with ``first_seed`` only the first is seeded, with it, and the rest drawn in sequence.
    """
    played = []
    for episode in range(episodes):
        if first_seed is None:
            observation, _ = env.reset(seed=episode)
        else:
            observation, _ = env.reset(seed=first_seed) if episode == 0 else env.reset()
        actions = []
        while True:
            actions.append(act(observation))
            observation, _, terminated, truncated, info = env.step(actions[-1])
            if terminated or truncated:
                break
        outcome = "success" if info["is_success"] else "collision" if info["is_collision"] else "time_limit"
        played.append(Episode(outcome, actions))
    return played


def fixed_policy(policy: str) -> Callable[[np.ndarray], int]:
    """``faster`` (always 2), ``keep`` (always 1) or ``random`` (uniform, a generator seeded 0)."""
    if policy == "random":
        rng = np.random.default_rng(0)
        return lambda _: int(rng.integers(3))
    action = {"faster": 2, "keep": 1}[policy]
    return lambda _: action


def outcome_rates(played: list[Episode]) -> dict[str, float]:
    """Shares of episodes that merge without a crash, crash, or reach the time limit, and steps per episode."""
    rates = {outcome: round(sum(e.outcome == outcome for e in played) / len(played), 3)
             for outcome in ("success", "collision", "time_limit")}
    return rates | {"steps_per_episode": round(sum(len(e.actions) for e in played) / len(played), 1)}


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
        rates = {policy: outcome_rates(play(env, fixed_policy(policy), args.episodes, first_seed))
                 for policy in POLICIES}
    finally:
        env.close()
    print(json.dumps({"episodes": args.episodes, "initial_ego_speed_ms": args.initial_ego_speed_ms,
                      "scenes_of_trial_seed": args.scenes_of_trial_seed} | rates))


if __name__ == "__main__":
    main()
