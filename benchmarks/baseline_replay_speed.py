"""RLlib DQN and SAC on GridWorld: columnar train batches against RLlib's episode replay path, in turns.

Builds each baseline twice from the harness's config, once as this project's columnar algorithm
(``baselines.columnar_replay``) and once as RLlib's own class with RLlib's buffer, warms both up past
the start of learning, then alternates ``train()`` calls between them and prints env steps/s,
updates/s and the ratio. Same config, same seed; only the replay path differs.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/baseline_replay_speed.py [--algos dqn,sac] \
        [--baselines paper] [--warm-up 2000] [--rounds 6]
"""

from __future__ import annotations

import argparse
import time

import ray
import torch
from ray.rllib.algorithms.dqn import DQN
from ray.rllib.algorithms.sac import SAC

from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config

STOCK_CLASSES = {"dqn": DQN, "sac": SAC}


def counts(result) -> tuple[float, float]:
    learned = result.get("learners", {}).get("default_policy", {}).get("num_module_steps_trained_lifetime", 0)
    return result["env_runners"]["num_env_steps_sampled_lifetime"], learned


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", default="dqn,sac")
    parser.add_argument("--baselines", default="paper", choices=["matched", "paper"])
    parser.add_argument("--warm-up", type=int, default=2000, help="env steps sampled before timing")
    parser.add_argument("--rounds", type=int, default=6, help="timed train() calls per side")
    args = parser.parse_args()
    torch.set_num_threads(1)
    ray.init(num_cpus=1, include_dashboard=False)
    settings = TrialSettings(env=get_env("gridworld"), episodes=20_000, seed=0, baselines=args.baselines)
    for algo_name in args.algos.split(","):
        columnar_config = build_algorithm_config(algo_name, settings)
        stock_config = build_algorithm_config(algo_name, settings)
        stock_config.algo_class = STOCK_CLASSES[algo_name]
        sides = {"columnar": columnar_config.build_algo(), "rllib": stock_config.build_algo()}
        totals = {name: [0.0, 0.0, 0.0] for name in sides}  # seconds, env steps, updates
        try:
            last = {}
            for name, algo in sides.items():
                last[name] = counts(algo.train())
                while last[name][0] < args.warm_up:
                    last[name] = counts(algo.train())
            for _ in range(args.rounds):
                for name, algo in sides.items():
                    before = last[name]
                    started = time.perf_counter()
                    after = last[name] = counts(algo.train())
                    totals[name][0] += time.perf_counter() - started
                    totals[name][1] += after[0] - before[0]
                    totals[name][2] += (after[1] - before[1]) / algo.config.total_train_batch_size
        finally:
            for algo in sides.values():
                algo.stop()
        rates = {name: (steps / seconds, updates / seconds) for name, (seconds, steps, updates) in totals.items()}
        for name, (steps, updates) in rates.items():
            print(f"{algo_name} ({args.baselines}), {name}: {steps:.1f} env steps/s, {updates:.1f} updates/s")
        print(f"{algo_name} ({args.baselines}): columnar / rllib = {rates['columnar'][0] / rates['rllib'][0]:.2f}x "
              "env steps/s")
    ray.shutdown()


if __name__ == "__main__":
    main()
