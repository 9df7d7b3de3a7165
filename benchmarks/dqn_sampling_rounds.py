"""A DQN trial of the harness sampling an update's k fragments in k calls (RLlib) or, once ε settles, in one: digest and speed.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/dqn_sampling_rounds.py --rounds rllib|one|alternate [--env merge] \
        [--warm-up 45] [--iterations 40]

Trains the harness's DQN config (0 env runners, no evaluation) from seed 0: ``--warm-up``
``train()`` calls (45 on Merge: about 11,900 env steps, past the end of RLlib's default ε
schedule at 10,000), then ``--iterations`` timed ones. Prints the timed seconds and a digest of
the learner's weights and of the replay buffer's stored transitions. ``--rounds one`` is the
harness (``ColumnarReplayDQN._can_sample_rounds_at_once``); ``--rounds rllib`` samples fragment
by fragment throughout; the digests of the two must be equal. ``--rounds alternate`` switches
between the two every 10 timed calls (the same run goes on either way, so a machine that changes
speed moves both alike) and prints each side's env steps/s and the ratio.
"""

from __future__ import annotations

import argparse
import hashlib
import time

import numpy as np
import ray
import torch
from ray.rllib.core import DEFAULT_MODULE_ID

from baselines.columnar_replay import ColumnarReplayDQN
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", required=True, choices=["rllib", "one", "alternate"])
    parser.add_argument("--env", default="merge")
    parser.add_argument("--warm-up", type=int, default=45, help="train() calls before timing")
    parser.add_argument("--iterations", type=int, default=40, help="train() calls timed")
    args = parser.parse_args()
    harness_rule = ColumnarReplayDQN._can_sample_rounds_at_once
    sides = {"one": harness_rule, "rllib": lambda algo, rounds: False}
    if args.rounds != "alternate":
        ColumnarReplayDQN._can_sample_rounds_at_once = sides[args.rounds]
    totals = {name: [0.0, 0] for name in sides}  # seconds, env steps
    torch.set_num_threads(1)
    ray.init(num_cpus=1, include_dashboard=False)
    settings = TrialSettings(env=get_env(args.env), episodes=10**6, seed=0, num_env_runners=0)
    algo = build_algorithm_config("dqn", settings).evaluation(evaluation_interval=None).build_algo()
    try:
        for _ in range(args.warm_up):
            algo.train()
        last = algo.train()["env_runners"]["num_env_steps_sampled_lifetime"]
        started = time.perf_counter()
        for call in range(args.iterations):
            if args.rounds == "alternate" and call % 10 == 0:
                side = "one" if call % 20 == 0 else "rllib"
                ColumnarReplayDQN._can_sample_rounds_at_once = sides[side]
            block_started = time.perf_counter()
            result = algo.train()
            now = result["env_runners"]["num_env_steps_sampled_lifetime"]
            if args.rounds == "alternate":
                totals[side][0] += time.perf_counter() - block_started
                totals[side][1] += now - last
            last = now
        seconds = time.perf_counter() - started
        digest = hashlib.sha256()
        for parameter in algo.learner_group._learner.module[DEFAULT_MODULE_ID].parameters():
            digest.update(parameter.detach().numpy().tobytes())
        buffer = algo.local_replay_buffer
        digest.update(np.asarray(buffer._indices, dtype=np.int64).tobytes())
        for name in sorted(buffer._columns):
            digest.update(np.ascontiguousarray(buffer._columns[name]).tobytes())
    finally:
        algo.stop()
        ray.shutdown()
    print(f"{args.rounds}: {last:.0f} env steps in all, {args.iterations} timed train() calls in {seconds:.1f} s, "
          f"digest {digest.hexdigest()[:16]}")
    if args.rounds == "alternate":
        rates = {name: steps / seconds for name, (seconds, steps) in totals.items()}
        for name, rate in rates.items():
            print(f"{name}: {rate:.1f} env steps/s ({totals[name][1]:.0f} steps)")
        print(f"one / rllib = {rates['one'] / rates['rllib']:.3f}x")


if __name__ == "__main__":
    main()
