"""An RLlib baseline trial's env steps/s with the direct weight sync against RLlib's ``sync_weights``, in turns.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/weight_sync_speed.py [--env merge] [--algo dqn] \
        [--warm-up 3000] [--calls 10] [--blocks 6]

One trial of the harness's config (0 env runners, no evaluation) is trained past the start of
learning; then blocks of ``--calls`` ``train()`` calls alternate between the two ways of giving
the local env runner the learner's weights (``rllib_prefvec.algorithm.weight_sync``). Both hand
the runner the same state, so the run goes on as one run, and a machine that changes speed
moves both sides alike.
"""

from __future__ import annotations

import argparse

import ray
import torch

import baselines.columnar_replay as columnar_replay
from alternating_blocks import alternate_blocks, attribute_switches, train_until
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config


def rllib_sync(algo) -> None:
    """What ``ColumnarReplayDQN`` did before: RLlib's ``sync_weights``, which ``ray.put``s the state first."""
    algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group, inference_only=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="merge")
    parser.add_argument("--algo", default="dqn", choices=["dqn", "sac"])
    parser.add_argument("--warm-up", type=int, default=3000, help="env steps sampled before timing")
    parser.add_argument("--calls", type=int, default=10, help="train() calls per block")
    parser.add_argument("--blocks", type=int, default=6, help="timed blocks per side")
    args = parser.parse_args()
    torch.set_num_threads(1)
    ray.init(num_cpus=1, include_dashboard=False)
    settings = TrialSettings(env=get_env(args.env), episodes=10**6, seed=0, num_env_runners=0)
    algo = build_algorithm_config(args.algo, settings).evaluation(evaluation_interval=None).build_algo()
    sides = {"direct": columnar_replay.sync_env_runner_weights, "rllib sync_weights": rllib_sync}
    try:
        steps = train_until(algo, args.warm_up)
        print(f"{args.algo} on {args.env}:")
        rates = alternate_blocks(algo, attribute_switches(columnar_replay, "sync_env_runner_weights", sides),
                                 args.calls, args.blocks, steps)
    finally:
        algo.stop()
        ray.shutdown()
    print(f"direct / rllib = {rates['direct'] / rates['rllib sync_weights']:.3f}x")

if __name__ == "__main__":
    main()
