"""A trial's episodes/s with 0 env runners (sampling in the trial's process) and with 2 (one per core).

    .venv/bin/python benchmarks/trial_runners.py [--env intersection] [--algo prefvec_d] [--warm-up 150]
        [--block-seconds 45] [--blocks 3]

Both are the harness's trial config, built side by side in one process from the same seed and
trained past the start of learning; then they take turns, ``--block-seconds`` of ``train()`` calls
each, ``--blocks`` times, so a machine that changes speed moves both alike. Evaluation keeps the
default schedule's share (100 episodes per 500, here 20 per 100). With 2 runners one trial holds
both cores, so the fair comparison for a machine is this ratio against 2 (two 0-runner trials at
once): above 2 one trial with 2 runners finishes a pair of runs sooner, below it two trials do.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import ray

from rllib_prefvec.harness.cluster import cpus_per_env_runner
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config

RUNNERS = (0, 2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="intersection")
    parser.add_argument("--algo", default="prefvec_d")
    parser.add_argument("--warm-up", type=int, default=150, help="training episodes before timing (learning starts)")
    parser.add_argument("--block-seconds", type=float, default=45.0)
    parser.add_argument("--blocks", type=int, default=3)
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, {time.strftime('%Y-%m-%d %H:%M')}, "
          f"{args.algo} on {args.env}")
    ray.init(num_cpus=2, include_dashboard=False)
    algos = {}
    try:
        for runners in RUNNERS:
            settings = TrialSettings(env=get_env(args.env), episodes=90_000, seed=0, num_env_runners=runners,
                                     num_cpus_per_env_runner=cpus_per_env_runner(2.0, runners),
                                     eval_interval_episodes=100, eval_episodes=20)
            algos[runners] = build_algorithm_config(args.algo, settings).build_algo()
        episodes = {runners: 0 for runners in RUNNERS}
        for runners, algo in algos.items():
            while episodes[runners] < args.warm_up:
                episodes[runners] = algo.train()["episodes_total"]
        rates: dict[int, list[float]] = {runners: [] for runners in RUNNERS}
        for _ in range(args.blocks):
            for runners, algo in algos.items():
                before, started = episodes[runners], time.perf_counter()
                while time.perf_counter() - started < args.block_seconds:
                    episodes[runners] = algo.train()["episodes_total"]
                rates[runners].append((episodes[runners] - before) / (time.perf_counter() - started))
        for runners in RUNNERS:
            print(f"{runners} env runners: {np.mean(rates[runners]):.3f} episodes/s "
                  f"(blocks {', '.join(f'{r:.3f}' for r in rates[runners])}), at {episodes[runners]} episodes")
        print(f"2 runners against 0: {np.mean(rates[2]) / np.mean(rates[0]):.2f}x")
    finally:
        for algo in algos.values():
            algo.stop()
        ray.shutdown()


if __name__ == "__main__":
    main()
