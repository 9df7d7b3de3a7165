"""RLlib DQN on the paper's GridWorld with the paper's settings: the imbalanced-reward baseline.

DQN learns from the scalar reward phi · w_T with w_T = [-1000, 1]; the paper (Fig. 2a) reports
that it learns to stay idle. Network MLP 64-32, Adam lr 1e-3, gamma 0.99, batch 128, one update per
env step, prioritized replay of 500,000 (see baselines/rllib_baselines.py).

How to run (the paper's budget is 20,000 episodes; 3 seeds in the paper):
    .venv/bin/python tuned_examples/gridworld_dqn.py --episodes 20000 --seed 0 [--num-env-runners 2]

Results to expect (measured 2026-12-13, 2-core machine, `make demo`: 800 episodes, 2 env runners,
seed 0, 53 s): evaluation collision rate 0.00 and success rate 0.00 at every evaluation — DQN
stands still, as in the paper. Longer runs: see docs/results-gridworld.md.
"""

import argparse
import sys

from rllib_prefvec.harness import run_training

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--num-env-runners", type=int, default=0)
    parser.add_argument("--storage", default="prefvec_results")
    args = parser.parse_args()
    outcome = run_training(env="gridworld", algo="dqn", episodes=args.episodes, seed=args.seed,
                           num_env_runners=args.num_env_runners, storage=args.storage)
    print(outcome.experiment_path)
    sys.exit(1 if outcome.error else 0)
