"""Intersection's costs: highway-env stock vs fast, and the ego-attention network against the MLP.

    .venv/bin/python benchmarks/intersection_speed.py [--raw-seconds 40] [--learner-seconds 20] [--acting-calls 300]

Every comparison takes turns block by block in one process, so a machine that changes speed
moves both sides alike; the ratios are the numbers to quote.

- Raw env steps/s under random actions, stock highway-env against ``fast_simulation=True``.
- Acting at batch 1, as an env runner does: one exploring step's greedy forward (the active
  head) and one GPI forward over 6 tasks, on real Intersection observations, per network, and as a
  share of one fast env step.
- PrefVeC_D's own learner call (batch 128, 6 heads of 3 networks each) on each network: updates/s.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np
import torch

import rllib_prefvec  # noqa: F401  (registers the envs)
from env_speed import learner_updates_per_s, stock_vs_fast_intersection
from rllib_prefvec.algorithm.successor_features_module import SuccessorFeaturesTorchModule
from rllib_prefvec.harness.registry import ENVS

ARCHITECTURES = ("mlp", "ego_attention")


def intersection_observations(count: int, seed: int = 0) -> torch.Tensor:
    """``count`` observations of random-action Intersection episodes."""
    env = gym.make(ENVS["intersection"].gym_id)
    rng = np.random.default_rng(seed)
    observations = [env.reset(seed=seed)[0]]
    while len(observations) < count:
        observation, _, terminated, truncated, _ = env.step(int(rng.integers(3)))
        observations.append(env.reset()[0] if terminated or truncated else observation)
    env.close()
    return torch.as_tensor(np.stack(observations))


def acting_module(architecture: str) -> SuccessorFeaturesTorchModule:
    """An inference-only module as an env runner holds it: 6 tasks, all trained (GPI over 6)."""
    module = SuccessorFeaturesTorchModule(
        observation_space=gym.spaces.Box(-1.0, 1.0, (105,), np.float32), action_space=gym.spaces.Discrete(3),
        inference_only=True,
        model_config={"num_tasks": 6, "target_preference": [-1000.0, 1.0, 1.0],
                      "initial_preferences": [[0.0, 1.0, 1.0]], "output_activation": "linear",
                      "architecture": architecture, "initial_epsilon": 0.0},
    )
    module.active_task.fill_(5)
    return module


def acting_microseconds(observations: torch.Tensor, calls: int, blocks: int = 4) -> dict[str, tuple[float, float]]:
    """(greedy exploring step, GPI over 6 tasks) µs per call at batch 1, per architecture, in turns."""
    modules = {name: acting_module(name) for name in ARCHITECTURES}
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in ARCHITECTURES}
    with torch.no_grad():
        for _ in range(blocks):
            for name, module in modules.items():
                started = time.perf_counter()
                for i in range(calls):
                    module._forward_exploration({"obs": observations[i % len(observations)][None]})
                greedy = (time.perf_counter() - started) / calls
                started = time.perf_counter()
                for i in range(calls):
                    module.gpi_actions(observations[i % len(observations)][None])
                times[name].append((greedy * 1e6, (time.perf_counter() - started) / calls * 1e6))
    return {name: tuple(float(np.median([t[k] for t in runs])) for k in range(2)) for name, runs in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--raw-seconds", type=float, default=40.0, help="seconds of raw stepping, both envs together")
    parser.add_argument("--learner-seconds", type=float, default=20.0, help="seconds of updates per block")
    parser.add_argument("--acting-calls", type=int, default=300, help="calls per acting block")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, {time.strftime('%Y-%m-%d %H:%M')}")

    stock, fast = stock_vs_fast_intersection(args.raw_seconds)
    print("\n| Intersection raw steps/s (1 core) | stock highway-env | fast_simulation | ratio |")
    print(f"| --- | --- | --- | --- |\n| random actions | {stock:,.1f} | {fast:,.1f} | {fast / stock:.2f}x |", flush=True)

    acting = acting_microseconds(intersection_observations(200), args.acting_calls)
    step_us = 1e6 / fast
    print(f"\n| network | greedy exploring step (µs) | GPI over 6 tasks (µs) | GPI / one fast env step ({step_us:,.0f} µs) |")
    print("| --- | --- | --- | --- |")
    for name, (greedy, gpi) in acting.items():
        print(f"| {name} | {greedy:,.0f} | {gpi:,.0f} | {gpi / step_us:.1%} |", flush=True)

    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        rates: dict[str, list[float]] = {name: [] for name in ARCHITECTURES}
        for _ in range(2):
            for name in ARCHITECTURES:
                rates[name].append(learner_updates_per_s("intersection", args.learner_seconds, fill_steps=600,
                                                         psi_architecture=name))
    finally:
        ray.shutdown()
    mean = {name: float(np.mean(values)) for name, values in rates.items()}
    print("\n| network | PrefVeC_D learner updates/s (batch 128, 6 tasks × 3 networks, 1 core) |\n| --- | --- |")
    for name in ARCHITECTURES:
        print(f"| {name} | {mean[name]:,.1f} |")
    print(f"\nego_attention / mlp: {mean['ego_attention'] / mean['mlp']:.2f}x the updates/s")


if __name__ == "__main__":
    main()
