"""RLlib DQN on the paper's GridWorld with the paper's settings: the imbalanced-reward baseline.

DQN learns from the scalar reward phi · w_T with w_T = [-1000, 1]; the paper (Fig. 2a) reports
that it learns to stay idle. Network MLP 64-32, Adam lr 1e-3, gamma 0.99, batch 128, the paper's 10
updates per episode (as 0.5 per env step: exact for the 20-step episodes of an idle agent),
prioritized replay of 500,000 (baselines/rllib_baselines.py: dqn_config).

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_dqn.py [--episodes 20000] [--seed 0] [--num-env-runners 2]

Results to expect (measured 2026-12-13, 2-core machine, `make demo`: 800 episodes, 2 env runners,
seed 0, 53 s): evaluation collision rate 0.00 and success rate 0.00 at every evaluation — DQN
stands still, as in the paper. Longer runs: docs/results-gridworld.md.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="dqn", default_episodes=20_000,
                                description=__doc__.splitlines()[0]))
