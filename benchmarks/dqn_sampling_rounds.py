"""A DQN trial of the harness sampling an update's k fragments in k calls (RLlib) or, once ε settles, in one: digest and speed.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/dqn_sampling_rounds.py --rounds rllib|one|alternate [--env merge] \
        [--warm-up 45] [--iterations 40] [--calls 10] [--blocks 4]

Trains the harness's DQN config (0 env runners, no evaluation) from seed 0: ``--warm-up`` + 1
``train()`` calls (46 on Merge: about 12,100 env steps, past the end of RLlib's default ε schedule
at 10,000), then the timed ones. ``--rounds one`` is the harness
(``ColumnarReplayDQN._can_sample_rounds_at_once``), ``--rounds rllib`` samples fragment by fragment
throughout; each makes ``--iterations`` timed calls and prints their seconds and a digest of the
learner's weights and of the replay buffer's stored transitions, which must be equal for the
two. ``--rounds alternate`` switches one trial between the two every ``--calls`` calls,
``--blocks`` times a side (the same run goes on either way, so a machine that changes speed moves
both alike), and prints each side's env steps/s and the ratio.
"""

from __future__ import annotations

import argparse
import hashlib
import time

import numpy as np
import ray
import torch
from ray.rllib.core import DEFAULT_MODULE_ID

from alternating_blocks import alternate_blocks, attribute_switches, env_steps
from baselines.columnar_replay import ColumnarReplayDQN
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config


def digest_of(algo) -> str:
    """SHA-256 (first 16 hex digits) of the learner's weights and the replay buffer's rows and their order."""
    digest = hashlib.sha256()
    for parameter in algo.learner_group._learner.module[DEFAULT_MODULE_ID].parameters():
        digest.update(parameter.detach().numpy().tobytes())
    buffer = algo.local_replay_buffer
    digest.update(np.asarray(buffer._indices, dtype=np.int64).tobytes())
    for name in sorted(buffer._columns):
        digest.update(np.ascontiguousarray(buffer._columns[name]).tobytes())
    return digest.hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", required=True, choices=["rllib", "one", "alternate"])
    parser.add_argument("--env", default="merge")
    parser.add_argument("--warm-up", type=int, default=45, help="train() calls before timing")
    parser.add_argument("--iterations", type=int, default=40, help="train() calls timed (rllib, one)")
    parser.add_argument("--calls", type=int, default=10, help="train() calls per block (alternate)")
    parser.add_argument("--blocks", type=int, default=4, help="blocks per side (alternate)")
    args = parser.parse_args()
    sides = {"one": ColumnarReplayDQN._can_sample_rounds_at_once, "rllib": lambda algo, rounds: False}
    torch.set_num_threads(1)
    ray.init(num_cpus=1, include_dashboard=False)
    settings = TrialSettings(env=get_env(args.env), episodes=10**6, seed=0, num_env_runners=0)
    algo = build_algorithm_config("dqn", settings).evaluation(evaluation_interval=None).build_algo()
    try:
        if args.rounds != "alternate":
            ColumnarReplayDQN._can_sample_rounds_at_once = sides[args.rounds]
        for _ in range(args.warm_up):
            algo.train()
        steps = env_steps(algo.train())
        if args.rounds == "alternate":
            rates = alternate_blocks(algo, attribute_switches(ColumnarReplayDQN, "_can_sample_rounds_at_once", sides),
                                     args.calls, args.blocks, steps)
            print(f"one / rllib = {rates['one'] / rates['rllib']:.3f}x")
        else:
            started = time.perf_counter()
            for _ in range(args.iterations):
                steps = env_steps(algo.train())
            print(f"{args.rounds}: {steps:.0f} env steps in all, {args.iterations} timed train() calls in "
                  f"{time.perf_counter() - started:.1f} s, digest {digest_of(algo)}")
    finally:
        algo.stop()
        ray.shutdown()


if __name__ == "__main__":
    main()
