"""Sampled env steps/s of one env runner of the harness (PrefVeC_D's by default), in rounds, after a warm-up.

    .venv/bin/python benchmarks/runner_sampling.py [--env merge] [--algo prefvec_d] [--steps 1500] [--rounds 4]

The harness's config of ``--algo`` (an RLlib algorithm) with 0 remote env runners: the local
runner samples ``--steps`` exploring steps per round (no learning, no evaluation), after 200
warm-up steps that build the env and start SUMO. To compare two versions of the code, run it from
both checkouts in alternating processes (``PYTHONPATH=<checkout>``), so a machine that changes
speed affects both alike.
"""

from __future__ import annotations

import argparse
import time

import torch

from rllib_prefvec.harness.registry import ENVS
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="merge", choices=sorted(ENVS), help="env to sample")
    parser.add_argument("--algo", default="prefvec_d", help="an RLlib algorithm of the harness: prefvec_d, dqn, ppo, sac, ...")
    parser.add_argument("--steps", type=int, default=1500, help="env steps per round")
    parser.add_argument("--rounds", type=int, default=4, help="timed rounds")
    args = parser.parse_args()
    torch.set_num_threads(1)
    settings = TrialSettings(env=ENVS[args.env], episodes=10**9, num_env_runners=0)
    algo = build_algorithm_config(args.algo, settings).evaluation(evaluation_interval=None).build_algo()
    try:
        runner = algo.env_runner
        runner.sample(num_timesteps=200, random_actions=False)
        rates = []
        for _ in range(args.rounds):
            started = time.perf_counter()
            runner.sample(num_timesteps=args.steps, random_actions=False)
            rates.append(args.steps / (time.perf_counter() - started))
    finally:
        algo.stop()
    print(f"{args.env}, {args.algo}: sampled steps/s per round: {', '.join(f'{rate:.0f}' for rate in rates)}")


if __name__ == "__main__":
    main()
