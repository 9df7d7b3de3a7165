"""Train PrefVeC_D on GridWorld for N iterations from a fixed seed; print a digest of the module state.

Run it on two checkouts (the code before and after a speed change, each from its own directory,
started together) to show the change does not change what is learnt: the digests must be equal.
It also prints the wall time at every 10th iteration, so the same run gives the speed-up.

    .venv/bin/python benchmarks/same_seed_digest.py [--iterations 40] [--seed 0] [--set adam_fused=false]

``--set NAME=VALUE`` (JSON value) goes to PrefVeC's ``.training()``, as in ``gridworld_reproduce.py``.
"""

from __future__ import annotations

import argparse
import hashlib
import time

import ray
import torch

from gridworld_reproduce import parse_settings
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=40, help="train() calls (40: ~2,000 episodes)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="a PrefVeC training setting, e.g. adam_fused=false (repeatable)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    ray.init(num_cpus=2, include_dashboard=False)
    settings = TrialSettings(env=get_env("gridworld"), episodes=20_000, seed=args.seed)
    algo = build_algorithm_config("prefvec_d", settings).training(**parse_settings(args.set, "--set")).build_algo()
    try:
        started, times = time.monotonic(), []
        for _ in range(args.iterations):
            result = algo.train()
            times.append(time.monotonic() - started)
        state = algo.learner_group._learner.module["default_policy"].state_dict()
        batch = algo.config.train_batch_size
    finally:
        algo.stop()
        ray.shutdown()
    digest = hashlib.sha256(b"".join(value.detach().cpu().numpy().tobytes() for _, value in sorted(state.items())))
    trained = result["learners"]["default_policy"]["num_module_steps_trained_lifetime"]
    print(f"{result['episodes_total']} episodes, {result['env_runners']['num_env_steps_sampled_lifetime']:.0f} env "
          f"steps, {trained / batch:.0f} updates; state digest {digest.hexdigest()[:16]}")
    print("wall time at every 10th iteration: " + ", ".join(f"{times[i]:.0f} s" for i in range(9, len(times), 10)))


if __name__ == "__main__":
    main()
