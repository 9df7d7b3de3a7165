"""Env speed: raw env steps/s of the three envs, and RLlib sampling steps/s with 1 vs 2 env runners.

    .venv/bin/python benchmarks/env_speed.py [--raw-seconds 30] [--sample-steps 400] [--parts raw,fast,sampling,learner]

Raw: random actions in one process for ``--raw-seconds``, resets included. Fast: Intersection on
stock highway-env against ``fast_simulation=True`` (the default), alternating blocks of
``--raw-seconds / 4`` so a machine that changes speed affects both alike. Sampling: RLlib env runners (the PrefVeC
config with its exploration, one env per runner, each runner 1/num_runners of the 2 CPUs) each
collect ``--sample-steps`` steps in parallel; steps/s = all steps / wall time. Finally the wall
time the paper's Intersection budget (90,000 episodes) would take at the measured rate, here and
on N cluster nodes of this kind. Learner (``--parts learner``): PrefVeC_D's own learner call on
each driving env's networks after 400 random steps, in updates/s; the projection adds the paper's
10 updates per episode at that rate, which no number of sampling nodes shortens. Evaluation is
not included.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import rllib_prefvec  # noqa: F401  (registers the envs)
from rllib_prefvec.harness.registry import ENVS

RAW_ENVS = ("gridworld", "intersection", "merge")
SAMPLED_ENVS = ("intersection", "merge")
PAPER_EPISODES = {"intersection": 90_000, "merge": 300_000}
# No evaluation runners: Merge's own-process evaluation runner would ask for a CPU share that the
# sampled runners already hold, and the build would wait for it for good.
NO_EVALUATION = {"evaluation_interval": None, "evaluation_num_env_runners": 0}


def raw_steps_per_s(gym_id: str, seconds: float, seed: int = 0, **env_kwargs) -> tuple[float, float]:
    """(env steps/s, mean length of the finished episodes) under uniformly random actions."""
    env = gym.make(gym_id, **env_kwargs)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    steps, finished_steps, episodes, started = 0, 0, 0, time.perf_counter()
    while time.perf_counter() - started < seconds or episodes == 0:
        _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        steps += 1
        if terminated or truncated:
            env.reset()
            episodes, finished_steps = episodes + 1, steps
    elapsed = time.perf_counter() - started
    env.close()
    return steps / elapsed, finished_steps / episodes


def stock_vs_fast_intersection(seconds: float, blocks: int = 4) -> tuple[float, float]:
    """(stock, fast) Intersection raw steps/s over alternating blocks of ``seconds / blocks`` each."""
    steps_per_s: dict[bool, list[float]] = {False: [], True: []}
    for block in range(blocks):
        for fast in (False, True):
            rate, _ = raw_steps_per_s(ENVS["intersection"].gym_id, seconds / blocks, seed=block, fast_simulation=fast)
            steps_per_s[fast].append(rate)
    return float(np.mean(steps_per_s[False])), float(np.mean(steps_per_s[True]))


def sampling_steps_per_s(env_name: str, num_env_runners: int, steps_per_runner: int) -> float:
    """RLlib env-runner sampling throughput with ``num_env_runners`` remote runners."""
    from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config

    settings = TrialSettings(env=ENVS[env_name], episodes=10**9, num_env_runners=num_env_runners,
                             num_cpus_per_env_runner=min(1.0, 2.0 / num_env_runners))
    config = build_algorithm_config("prefvec_d", settings).evaluation(**NO_EVALUATION)
    algo = config.build_algo()
    try:
        sample = lambda runner: runner.sample(num_timesteps=steps_per_runner, random_actions=False)  # noqa: E731
        algo.env_runner_group.foreach_env_runner(lambda runner: runner.sample(num_timesteps=20),
                                                 local_env_runner=False)  # warm-up: envs built, SUMO started
        started = time.perf_counter()
        algo.env_runner_group.foreach_env_runner(sample, local_env_runner=False)
        return num_env_runners * steps_per_runner / (time.perf_counter() - started)
    finally:
        algo.stop()


def learner_updates_per_s(env_name: str, seconds: float, fill_steps: int = 400, **training) -> float:
    """PrefVeC_D's learner on ``env_name``'s networks: minibatch updates/s (batch 128, 6 heads), 1 core.

    ``training``: PrefVeCConfig.training() settings on top of the env's (e.g. ``psi_architecture``).
    """
    from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config

    settings = TrialSettings(env=ENVS[env_name], episodes=10**9, num_env_runners=0)
    config = build_algorithm_config("prefvec_d", settings).evaluation(**NO_EVALUATION)
    algo = config.training(**training).build_algo()
    try:
        algo.local_replay_buffer.add(algo.env_runner.sample(num_timesteps=fill_steps, random_actions=True))
        per_call = algo.config.updates_per_learner_call
        algo._learn(per_call, fill_steps)  # warm-up
        updates, started = 0, time.perf_counter()
        while time.perf_counter() - started < seconds:
            algo._learn(per_call, fill_steps)
            updates += per_call
        return updates / (time.perf_counter() - started)
    finally:
        algo.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--raw-seconds", type=float, default=30.0, help="seconds of raw stepping per env")
    parser.add_argument("--sample-steps", type=int, default=400, help="steps per env runner")
    parser.add_argument("--nodes", type=int, nargs="+", default=[1, 4, 16])
    parser.add_argument("--learner-seconds", type=float, default=30.0, help="seconds of learner updates per env")
    parser.add_argument("--parts", default="raw,fast,sampling", help="comma-separated: raw, fast, sampling, learner")
    args = parser.parse_args()
    parts = set(args.parts.split(","))

    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, {time.strftime('%Y-%m-%d %H:%M')}")
    if "fast" in parts:
        stock, fast = stock_vs_fast_intersection(args.raw_seconds)
        print("\n| Intersection raw steps/s (1 core) | stock highway-env | fast_simulation | ratio |")
        print(f"| --- | --- | --- | --- |\n| random actions | {stock:,.1f} | {fast:,.1f} | {fast / stock:.2f}x |", flush=True)
    if not parts & {"raw", "sampling", "learner"}:
        return
    episode_length = {}
    print("\n| env | raw env steps/s (1 core) | mean episode length (random actions) |\n| --- | --- | --- |")
    for name in RAW_ENVS:
        rate, length = raw_steps_per_s(ENVS[name].gym_id, args.raw_seconds)
        episode_length[name] = length
        print(f"| {name} | {rate:,.0f} | {length:.1f} |", flush=True)
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    rates, updates_per_s = {}, {}
    try:
        if "sampling" in parts:
            print("\n| env | RLlib sampling steps/s, 1 runner | 2 runners | speed-up |\n| --- | --- | --- | --- |")
            for name in SAMPLED_ENVS:
                one = sampling_steps_per_s(name, 1, args.sample_steps)
                two = sampling_steps_per_s(name, 2, args.sample_steps)
                rates[name] = two
                print(f"| {name} | {one:,.1f} | {two:,.1f} | {two / one:.2f}x |", flush=True)
        if "learner" in parts:
            print("\n| env | PrefVeC_D learner updates/s (batch 128, 6 heads, 1 core) |\n| --- | --- |")
            for name in SAMPLED_ENVS:
                updates_per_s[name] = learner_updates_per_s(name, args.learner_seconds)
                print(f"| {name} | {updates_per_s[name]:,.1f} |", flush=True)
    finally:
        ray.shutdown()
    if not rates:
        return

    print("\nPaper budget at the 2-runner rate per 2-CPU node; episodes as long as random actions make them,")
    print("and at most the time limit (an idle agent's). The learner (10 updates per episode) runs on one")
    print("core of one node whatever the cluster size:")
    for name in SAMPLED_ENVS:
        for label, length in (("random", episode_length[name]), ("time limit", ENVS[name].max_episode_steps)):
            total_steps = PAPER_EPISODES[name] * length
            hours = {n: total_steps / (rates[name] * n) / 3600 for n in args.nodes}
            line = (f"- {name} ({label}): {PAPER_EPISODES[name]:,} episodes x {length:.1f} steps = {total_steps:,.0f} "
                    "steps, sampling " + ", ".join(f"{h:.1f} h on {n} node(s)" for n, h in hours.items()))
            if name in updates_per_s:
                line += f"; learner {PAPER_EPISODES[name] * 10 / updates_per_s[name] / 3600:.1f} h"
            print(line)


if __name__ == "__main__":
    main()
