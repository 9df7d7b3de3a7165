"""A Merge trial's speed with evaluation in the trial's process through TraCI, and in an env runner
process of its own on libsumo (the harness's default since 2026-12-20).

    .venv/bin/python benchmarks/merge_speed.py [--episodes 150] [--eval-interval 50] [--eval-episodes 50] [--rounds 2]

Both are the harness's PrefVeC_D Merge trial (0 env runners), trained from the same seed; only where
and through which SUMO binding it evaluates differs. They take turns, ``--rounds`` times each, in
one run, so a machine that changes speed moves both alike: the ratio is the number to quote. It
prints episodes per second with evaluation included, and the seconds of each training call that ended with an evaluation round.
Raw env steps per second of the two bindings (random actions, one process) come first.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time

import numpy as np
import ray

import rllib_prefvec  # noqa: F401  (registers the envs)
from rllib_prefvec.envs.merge import MergeEnv
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config


def raw_steps_per_s(backend: str, episodes: int = 8) -> float:
    env = MergeEnv(backend=backend)
    rng = np.random.default_rng(0)
    env.reset(seed=0)  # SUMO's start is not counted
    steps, started = 0, time.perf_counter()
    for episode in range(episodes):
        env.reset(seed=episode)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(3)))
            steps, done = steps + 1, terminated or truncated
    elapsed = time.perf_counter() - started
    env.close()
    return steps / elapsed


def trial_speed(own_process: bool, args) -> tuple[float, list[float]]:
    """Training episodes per second, evaluation included, and each evaluation round's seconds."""
    entry = dataclasses.replace(get_env("merge"), evaluation_in_own_process=own_process)
    settings = TrialSettings(env=entry, episodes=30 * args.episodes, seed=0,
                             eval_interval_episodes=args.eval_interval, eval_episodes=args.eval_episodes)
    algo = build_algorithm_config("prefvec_d", settings).build_algo()
    try:
        started, rounds, episodes, evaluated_at = time.perf_counter(), [], 0, None
        while episodes < args.episodes:
            before = time.perf_counter()
            result = algo.train()
            episodes = result["episodes_total"]
            at = result["eval"]["at_episodes"]  # NaN until the first round
            if at == at and at != evaluated_at:  # this call ended with an evaluation round
                evaluated_at = at
                rounds.append(time.perf_counter() - before)
        return episodes / (time.perf_counter() - started), rounds
    finally:
        algo.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=150, help="training episodes per trial")
    parser.add_argument("--eval-interval", type=int, default=50)
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=2, help="turns each side takes")
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, {time.strftime('%Y-%m-%d %H:%M')}")
    for backend in ("libsumo", "traci"):
        print(f"raw env steps/s, {backend}: {raw_steps_per_s(backend):.0f}")
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        speeds: dict[bool, list[float]] = {False: [], True: []}
        for _ in range(args.rounds):
            for own_process in (False, True):
                rate, rounds = trial_speed(own_process, args)
                speeds[own_process].append(rate)
                label = "own process, libsumo" if own_process else "trial's process, traci"
                print(f"evaluation in the {label}: {rate:.3f} episodes/s; evaluation rounds "
                      f"{', '.join(f'{s:.1f}' for s in rounds)} s")
    finally:
        ray.shutdown()
    before, after = np.mean(speeds[False]), np.mean(speeds[True])
    print(f"episodes/s, mean of {args.rounds}: traci {before:.3f}, own process {after:.3f}: {after / before:.2f}x")


if __name__ == "__main__":
    main()
