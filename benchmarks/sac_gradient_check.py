"""SAC (paper preset) on GridWorld: env steps/s with one finiteness check per update against RLlib's per-tensor checks, in turns.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/sac_gradient_check.py [--warm-up 2000] [--calls 3] [--blocks 4]

One trial of the harness's config (0 env runners, no evaluation), trained past the start of
learning; then blocks of ``--calls`` ``train()`` calls alternate between
``CheckpointedAlphaSACTorchLearner.apply_gradients`` and RLlib's ``TorchLearner.apply_gradients``.
With finite gradients both make the same update (``tests/test_sac_learner.py``), so the run goes
on as one run, and a machine that changes speed moves both sides alike. The paper preset makes one
update per env step, so env steps/s is updates/s.
"""

from __future__ import annotations

import argparse

import ray
import torch
from ray.rllib.core.learner.torch.torch_learner import TorchLearner

from alternating_blocks import alternate_blocks, attribute_switches, train_until
from baselines.sac_learner import CheckpointedAlphaSACTorchLearner
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--warm-up", type=int, default=2000, help="env steps sampled before timing")
    parser.add_argument("--calls", type=int, default=3, help="train() calls per block")
    parser.add_argument("--blocks", type=int, default=4, help="blocks per side")
    args = parser.parse_args()
    torch.set_num_threads(1)
    ray.init(num_cpus=1, include_dashboard=False)
    settings = TrialSettings(env=get_env("gridworld"), episodes=10**6, seed=0, baselines="paper")
    algo = build_algorithm_config("sac", settings).evaluation(evaluation_interval=None).build_algo()
    sides = {"one check": CheckpointedAlphaSACTorchLearner.apply_gradients, "rllib": TorchLearner.apply_gradients}
    try:
        steps = train_until(algo, args.warm_up)
        switches = attribute_switches(CheckpointedAlphaSACTorchLearner, "apply_gradients", sides)
        rates = alternate_blocks(algo, switches, args.calls, args.blocks, steps)
    finally:
        algo.stop()
        ray.shutdown()
    print(f"one check / rllib = {rates['one check'] / rates['rllib']:.3f}x")


if __name__ == "__main__":
    main()
