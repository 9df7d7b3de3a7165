"""Outcome rates of fixed policies on stock highway-env Intersection, under the authors' configuration.

The published code ran highway-env 1.5 (gym); we run 1.12.1 (gymnasium). Their simulations are not
the same bit for bit, so this compares what matters for the paper's claim: how often simple
policies arrive, crash or run out of time. The script runs on either version:

    python benchmarks/intersection_fixed_policies.py --episodes 300          # this project's venv (1.12.1)
    /path/to/venv-1.5/bin/python benchmarks/intersection_fixed_policies.py --episodes 300

A venv for 1.5 on Python 3.11: ``pip install "setuptools<66" "wheel<0.40"``, ``pip install
gym==0.21.0 --no-build-isolation``, then ``numpy==1.26.4 "pandas<2" highway-env==1.5 pygame scipy
matplotlib``. highway-env 1.5 still uses ``np.float`` and ``np.int``, which numpy 1.24 removed: the
script puts them back (as Python's ``float`` and ``int``, what the aliases were) before importing
highway-env.

Policies: ``faster`` (always action 2), ``idle`` (always 1; the ego starts at the top target
speed, so it drives as ``faster`` does) and ``random`` (uniform, one generator seeded 0). Episode k
is seeded 1000 + k. Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

for alias, builtin in (("float", float), ("int", int)):  # highway-env 1.5's aliases; numpy 1.24 removed them
    if not hasattr(np, alias):
        setattr(np, alias, builtin)

import highway_env  # noqa: E402
from highway_env.envs import IntersectionEnv  # noqa: E402

# rllib_prefvec.envs.intersection.AUTHORS_CONFIG, spelled out so the script runs without our package
# (its 1.5 venv has no Ray); the reward terms are the raw φ, as the published code configures them.
CONFIG = {
    "observation": {"type": "Kinematics", "vehicles_count": 15,
                    "features": ["presence", "x", "y", "vx", "vy", "cos_h", "sin_h"],
                    "features_range": {"x": [-100, 100], "y": [-100, 100], "vx": [-20, 20], "vy": [-20, 20]},
                    "absolute": True, "see_behind": True, "flatten": False, "observe_intentions": False,
                    "order": "shuffled"},
    "action": {"type": "DiscreteMetaAction", "longitudinal": True, "lateral": False, "target_speeds": [0, 4.5, 9]},
    "duration": 13, "policy_frequency": 1, "simulation_frequency": 15, "initial_vehicle_count": 10,
    "spawn_probability": 0.6, "collision_reward": 1, "high_speed_reward": 1, "arrived_reward": 1,
    "reward_speed_range": [7.0, 9.0], "normalize_reward": False, "offscreen_rendering": True,
}
POLICIES = ("faster", "idle", "random")


def outcome_rates(policy: str, episodes: int) -> dict[str, float]:
    """Shares of episodes that arrive without a crash, crash, or reach the time limit, and steps per episode."""
    env = IntersectionEnv(config=CONFIG)
    gymnasium_api = not getattr(highway_env, "__version__", "1.5").startswith("1.5")
    rng = np.random.default_rng(0)
    counts, steps = {"success": 0, "crash": 0, "timeout": 0}, 0
    for episode in range(episodes):
        if gymnasium_api:
            env.reset(seed=1000 + episode)
        else:
            env.seed(1000 + episode)
            env.reset()
        done = False
        while not done:
            action = {"faster": 2, "idle": 1}.get(policy) if policy != "random" else int(rng.integers(3))
            result = env.step(action)
            done = (result[2] or result[3]) if len(result) == 5 else result[2]
            steps += 1
        outcome = "crash" if env.vehicle.crashed else "success" if env.has_arrived(env.vehicle) else "timeout"
        counts[outcome] += 1
    return {key: round(count / episodes, 3) for key, count in counts.items()} | {
        "steps_per_episode": round(steps / episodes, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    args = parser.parse_args()
    rates = {policy: outcome_rates(policy, args.episodes) for policy in POLICIES}
    print(json.dumps({"highway_env": getattr(highway_env, "__version__", "1.5"), "episodes": args.episodes} | rates))


if __name__ == "__main__":
    main()
