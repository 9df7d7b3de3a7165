"""What a trained Merge policy does on its trial's evaluation scenes, set beside always speeding up.

Outcome rates alone cannot tell a learnt policy from a fixed one; this plays the checkpoint's greedy
policy on the 50 scenes every evaluation round of its trial replays (the trial's seed, as
``--scenes-of-trial-seed`` of ``merge_fixed_policies.py``), logs every action, and plays always
+0.3 m/s (``faster``) on the same scenes:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/merge_greedy_actions.py TRIAL_OR_CHECKPOINT

The checkpoint's own env config is used (its penalty and initial ego speed). Prints one JSON line:
the greedy policy's action shares (0: −0.5 m/s, 1: keep, 2: +0.3 m/s), its outcome rates and
``faster``'s, how many episodes it ends as ``faster`` does (same outcome, same step) and in how
many every action is +0.3 m/s. The greedy policy is the module's ``forward_inference``: greedy in Q
for DQN, GPI over the trained heads under w_T for PrefVeC (what the trial's evaluation rounds play;
``prefvec evaluate`` also plays single heads and other preferences).
"""

from __future__ import annotations

import argparse
import json
import pickle
from collections import Counter

import numpy as np
import torch
from ray.rllib.core.rl_module.rl_module import RLModule

from merge_fixed_policies import fixed_policy, outcome_rates, play
from rllib_prefvec.envs.tune_registration import make_env
from rllib_prefvec.harness.library_evaluation import MODULE_PATH, evaluation_env_seed, find_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", help="a Merge trial folder (its latest checkpoint) or checkpoint folder")
    parser.add_argument("--episodes", type=int, default=50, help="the trial's --eval-episodes")
    args = parser.parse_args()
    try:
        checkpoint = find_checkpoint(args.checkpoint)
    except ValueError:
        raise SystemExit(f"error: {args.checkpoint} holds no RLlib checkpoint (rllib_checkpoint.json)") from None
    with open(checkpoint / "class_and_ctor_args.pkl", "rb") as handle:
        (config,), _ = pickle.load(handle)["ctor_args_and_kwargs"]
    if config["env"] != "prefvec/Merge-v0":
        raise SystemExit(f"error: {checkpoint} is a checkpoint of {config['env']}, not of prefvec/Merge-v0")

    module = RLModule.from_checkpoint(checkpoint / MODULE_PATH)
    module.eval()

    def greedy(observation: np.ndarray) -> int:
        with torch.no_grad():
            output = module.forward_inference({"obs": torch.as_tensor(observation, dtype=torch.float32)[None]})
        if "actions" not in output:
            raise SystemExit(f"error: {checkpoint}'s module gives no greedy actions")
        return int(output["actions"][0])

    first_seed = evaluation_env_seed(int(config["seed"]), int(config["evaluation_num_env_runners"] or 0))
    env = make_env(config["env"], dict(config["env_config"]))
    try:
        learnt = play(env, greedy, args.episodes, first_seed)
        faster = play(env, fixed_policy("faster"), args.episodes, first_seed)
    finally:
        env.close()
    counts = Counter(action for episode in learnt for action in episode.actions)
    steps = sum(counts.values())
    print(json.dumps({
        "checkpoint": str(checkpoint), "episodes": args.episodes, "first_seed": first_seed,
        "env_config": dict(config["env_config"]),
        "action_shares": {str(a): round(counts[a] / steps, 4) for a in range(3)},
        "greedy": outcome_rates(learnt), "faster": outcome_rates(faster),
        "episodes_ending_as_faster": sum(a.outcome == b.outcome and len(a.actions) == len(b.actions)
                                         for a, b in zip(learnt, faster)),
        "episodes_all_faster": sum(all(action == 2 for action in episode.actions) for episode in learnt)}))


if __name__ == "__main__":
    main()
