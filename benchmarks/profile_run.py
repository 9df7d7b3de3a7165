"""cProfile a real run of the harness (PrefVeC_D by default; evaluation included) after learning has started.

Prints the functions by cumulative time, and writes the raw profile for ``pstats``/``snakeviz``.
Read the shares, not the seconds, when other processes share the cores. Evaluation in a process
of its own (Merge) is not in the profile: the trial's process waits for it in ``evaluate``.

    .venv/bin/python benchmarks/profile_run.py [--env gridworld] [--algo prefvec_d] [--warm-up 60] [--iterations 20] [--out run.prof]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import ray
import torch

from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config


def counts(result) -> tuple[float, float]:
    """Env steps sampled and items trained so far."""
    learned = result.get("learners", {}).get("default_policy", {}).get("num_module_steps_trained_lifetime", 0)
    return result["env_runners"]["num_env_steps_sampled_lifetime"], learned


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="gridworld", help="a built-in env: gridworld, intersection, merge")
    parser.add_argument("--algo", default="prefvec_d", help="an RLlib algorithm of the harness: prefvec_d, dqn, ...")
    parser.add_argument("--warm-up", type=int, default=60,
                        help="train() calls before profiling (60: ~2,800 GridWorld episodes)")
    parser.add_argument("--iterations", type=int, default=20, help="train() calls profiled")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="run.prof", help="where the raw profile goes")
    args = parser.parse_args()
    torch.set_num_threads(1)
    ray.init(num_cpus=2, include_dashboard=False)
    settings = TrialSettings(env=get_env(args.env), episodes=20_000, seed=args.seed)
    algo = build_algorithm_config(args.algo, settings).build_algo()
    try:
        for _ in range(args.warm_up):
            result = algo.train()
        (steps_before, trained_before), batch = counts(result), algo.config.train_batch_size
        profile = cProfile.Profile()
        started = time.monotonic()
        profile.enable()
        for _ in range(args.iterations):
            result = algo.train()
        profile.disable()
        wall = time.monotonic() - started
    finally:
        algo.stop()
        ray.shutdown()
    steps, trained = counts(result)
    print(f"profiled {wall:.1f} s: {steps - steps_before:.0f} env steps, {(trained - trained_before) / batch:.0f} "
          f"updates, at {result['episodes_total']} episodes")
    profile.dump_stats(args.out)
    pstats.Stats(args.out).sort_stats("cumulative").print_stats(40)


if __name__ == "__main__":
    main()
