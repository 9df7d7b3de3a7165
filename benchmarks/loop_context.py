"""The same PrefVeC code timed inside RLlib's training loop and alone, in one process.

``benchmarks/throughput.py`` compares PrefVeC's updates/s with a plain PyTorch loop whose working
set (one task's weights, one batch) stays in the cache. Inside RLlib's loop the learner's
minibatch step and the env runner's acting forward run between env steps, episode and replay
bookkeeping and metrics, each of which moves memory of its own. This script runs the
throughput script's PrefVeC column (GridWorld, 6 heads, its replay ratio, 0 env runners) for
``--seconds`` after learning starts, timing two calls where RLlib makes them:

- ``TorchLearner._update``: one minibatch step (forward, SF loss, backward, clip, Adam);
- ``SuccessorFeaturesTorchModule.forward_exploration``: the ε-greedy forward of one env step;

and then the same two calls alone, repeated in a tight loop in the same process: ``_update`` on
one minibatch drawn from the run's own buffer, the forward on one observation. The plain loop's
update (``throughput.py``'s limit) is timed first, in the same process. The two measurements
alternate ``--rounds`` times, as the machine's speed drifts.

    .venv/bin/python benchmarks/loop_context.py [--seconds 20] [--repeats 1000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import functools
import time
from collections import defaultdict

import torch

from throughput import BATCH, plain_loop_updates_per_s, prefvec_config, train_until_learning


def timed(owner: type, name: str, totals: dict[str, list[float]]) -> None:
    """Replace ``owner.name`` by a wrapper adding each call's seconds and count to ``totals[name]``."""
    original = getattr(owner, name)

    @functools.wraps(original)
    def wrapper(*args, **kwargs):
        started = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[name][0] += time.perf_counter() - started
            totals[name][1] += 1

    setattr(owner, name, wrapper)


def main() -> None:
    import ray
    from ray.rllib.core import DEFAULT_MODULE_ID
    from ray.rllib.core.columns import Columns
    from ray.rllib.core.learner.torch.torch_learner import TorchLearner
    from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

    from rllib_prefvec.algorithm.successor_features_module import SuccessorFeaturesTorchModule

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="training time measured inside the loop")
    parser.add_argument("--repeats", type=int, default=1000, help="calls of each measured alone")
    parser.add_argument("--rounds", type=int, default=3, help="alternations of the two measurements")
    args = parser.parse_args()
    torch.set_num_threads(1)
    plain_update_us = 1e6 / plain_loop_updates_per_s(min(args.seconds, 10.0))

    totals: dict[str, list[float]] = defaultdict(lambda: [0.0, 0])
    timed(TorchLearner, "_update", totals)
    timed(SuccessorFeaturesTorchModule, "forward_exploration", totals)
    ray.init(num_cpus=2, include_dashboard=False)
    algo = prefvec_config().build_algo()
    learner, runner_module = algo.learner_group._learner, algo.env_runner.module
    rows = []
    try:
        train_until_learning(algo)
        for _ in range(args.rounds):
            totals.clear()
            started = time.monotonic()
            while time.monotonic() - started < args.seconds:
                algo.train()
            in_loop = {name: seconds / calls * 1e6 for name, (seconds, calls) in totals.items()}

            # Alone: the learner's step on one minibatch of the run's buffer, the forward on one
            # observation of it.
            columns = algo.local_replay_buffer.sample_transitions(num_items=BATCH, beta=0.6, normalize_per=BATCH)
            minibatch = learner._convert_batch_type(MultiAgentBatch({DEFAULT_MODULE_ID: SampleBatch(columns)}, BATCH))
            acting = {Columns.OBS: torch.as_tensor(columns[Columns.OBS][:1])}
            totals.clear()
            for _ in range(args.repeats):
                learner._update(minibatch.policy_batches)
            for _ in range(3 * args.repeats):
                runner_module.forward_exploration(acting)
            rows.append((in_loop, {name: seconds / calls * 1e6 for name, (seconds, calls) in totals.items()}))
            # What those calls logged (their TD errors, for priorities nobody sampled) is dropped,
            # so the next round's training writes back only its own priorities.
            learner.metrics.reduce()
    finally:
        algo.stop()
        ray.shutdown()
    print(f"plain loop update    {plain_update_us:7.0f} µs (one task's networks, data in tensors, fused Adam)")
    for round_index, (in_loop, alone) in enumerate(rows, 1):
        for name in ("_update", "forward_exploration"):
            print(f"round {round_index}: {name:20s} in RLlib's loop {in_loop[name]:6.0f} µs per call, "
                  f"alone {alone[name]:6.0f} µs ({in_loop[name] / alone[name]:.2f}x)")

if __name__ == "__main__":
    main()
