"""Where one PrefVeC update's time goes inside RLlib's loop, against the plain loop's costs, in one process.

``throughput.py`` compares whole ``train()`` calls with a plain PyTorch loop. This script splits
the same PrefVeC column (GridWorld, 6 heads, ``REPLAY_RATIO`` updates per env step unless
``--updates-per-env-step`` says otherwise, 0 env runners) into the calls RLlib and this project
make, per gradient update, and times the plain loop's update and env step in turns with it (each
``train()`` call, then 0.5 s of plain updates and 0.25 s of plain env steps), so that both see
the same machine:

- the minibatch step (``TorchLearner._update``: forward, SF loss, backward, clip, Adam), the work
  the plain loop's update does;
- the env runner's ``sample()`` (acting forward, env step, episode bookkeeping) and its
  ``get_metrics()``;
- the prioritized replay: ``add``, ``sample_transitions``, ``update_priorities`` (the plain loop
  has its data in tensors and no priorities);
- the rest of the learner call, the weight sync, the rest of ``training_step`` and what
  ``train()`` does around the training steps (RLlib's iteration loop and result compilation).

It then prints what share of the plain loop's updates/s PrefVeC reaches, and what it would reach
if some of those parts cost nothing: a bound, not a measurement.

    .venv/bin/python benchmarks/update_budget.py [--seconds 60] [--updates-per-env-step 0.5]
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import torch

from loop_context import timed
from throughput import (BATCH, REPLAY_RATIO, calls_per_s, plain_env_step, plain_update, prefvec_config,
                        sampled_and_trained, train_until_learning)


def main() -> None:
    import ray
    from ray.rllib.algorithms.algorithm import Algorithm
    from ray.rllib.core.learner.learner_group import LearnerGroup
    from ray.rllib.core.learner.torch.torch_learner import TorchLearner
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    from rllib_prefvec.algorithm.columnar_replay_buffer import ColumnarPrioritizedEpisodeReplayBuffer as Buffer
    from rllib_prefvec.algorithm.prefvec import PrefVeC

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="time spent in PrefVeC's train() calls")
    parser.add_argument("--updates-per-env-step", type=float, default=REPLAY_RATIO,
                        help=f"PrefVeC's replay ratio (default {REPLAY_RATIO}, the paper's)")
    args = parser.parse_args()
    torch.set_num_threads(1)

    totals: dict[str, list[float]] = defaultdict(lambda: [0.0, 0])
    for owner, name in ((Algorithm, "train"), (PrefVeC, "training_step"), (SingleAgentEnvRunner, "sample"),
                        (SingleAgentEnvRunner, "get_metrics"), (Buffer, "add"), (Buffer, "sample_transitions"),
                        (Buffer, "update_priorities"), (LearnerGroup, "update"), (TorchLearner, "_update"),
                        (PrefVeC, "_sync_env_runner_weights")):
        timed(owner, name, totals)
    ray.init(num_cpus=2, include_dashboard=False)
    algo = prefvec_config(args.updates_per_env_step).build_algo()
    update, step = plain_update(), plain_env_step()
    plain = {"updates": [0, 0.0], "env steps": [0, 0.0]}
    env_steps = updates = 0.0
    try:
        train_until_learning(algo)
        last = algo.train()
        totals.clear()
        while totals["train"][0] < args.seconds:
            result = algo.train()
            steps, trained = sampled_and_trained(last, result)
            env_steps, updates, last = env_steps + steps, updates + trained, result
            for name, call, block in (("updates", update, 0.5), ("env steps", step, 0.25)):
                calls, elapsed = calls_per_s(call, block)
                plain[name][0] += calls
                plain[name][1] += elapsed
    finally:
        algo.stop()
        ray.shutdown()

    ms = {name: seconds / updates * 1e3 for name, (seconds, _) in totals.items()}  # per update
    plain_update_ms = plain["updates"][1] / plain["updates"][0] * 1e3
    plain_step_ms = plain["env steps"][1] / plain["env steps"][0] * 1e3
    steps_per_update = env_steps / updates
    parts = {
        "minibatch step": ms["_update"],
        "env runner sample()": ms["sample"],
        "env runner get_metrics()": ms["get_metrics"],
        "replay add": ms["add"],
        "replay sample_transitions": ms["sample_transitions"],
        "replay update_priorities": ms["update_priorities"],
        "rest of the learner call": ms["update"] - ms["_update"],
        "weight sync": ms["_sync_env_runner_weights"],
    }
    parts["rest of training_step"] = ms["training_step"] - sum(parts.values())
    parts["train() around the training steps"] = ms["train"] - ms["training_step"]
    print(f"PrefVeC: {updates:.0f} updates, {env_steps:.0f} env steps ({steps_per_update:.2f} per update; "
          f"replay ratio {args.updates_per_env_step}) in {totals['train'][0]:.1f} s of train(), batch {BATCH}")
    print(f"per update: {ms['train']:.3f} ms")
    for name, value in parts.items():
        print(f"  {name:36s} {value:6.3f} ms  {value / ms['train']:6.1%}")
    print(f"plain loop, in turns: update {plain_update_ms:.3f} ms, env step {plain_step_ms:.3f} ms")

    plain_work = plain_update_ms + steps_per_update * plain_step_ms
    replay = parts["replay add"] + parts["replay sample_transitions"] + parts["replay update_priorities"]
    runner = parts["env runner sample()"] + parts["env runner get_metrics()"]
    print(f"PrefVeC / plain loop's updates/s: {plain_update_ms / ms['train']:.1%}; "
          f"at the replay ratio (the plain loop also taking {steps_per_update:.2f} env steps): "
          f"{plain_work / ms['train']:.1%}")
    print("bounds, by updates alone, if only these parts took time (the rest free):")
    bounds = {
        "minibatch step, env runner, replay": ms["_update"] + runner + replay,
        "minibatch step, env runner": ms["_update"] + runner,
        "minibatch step, replay, env steps at the plain loop's cost": ms["_update"] + replay
        + steps_per_update * plain_step_ms,
    }
    for name, value in bounds.items():
        print(f"  {name:58s} {value:6.3f} ms -> {plain_update_ms / value:6.1%}")


if __name__ == "__main__":
    main()
