"""RLlib DQN on the paper's GridWorld with the paper's settings: the imbalanced-reward baseline.

DQN learns from the scalar reward phi · w_T with w_T = [-1000, 1]; the paper (Fig. 2a) reports
that it learns to stay idle. Network MLP 64-32, Adam lr 1e-3, gamma 0.99, batch 128, the paper's 10
updates per episode (as 0.5 per env step: exact for the 20-step episodes of an idle agent),
prioritized replay of 500,000 with PrefVeC's alpha 0.9 / beta 0.6, a target sync every 100 updates
(baselines/rllib_baselines.py: dqn_config).

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_dqn.py [--episodes 20000] [--seed 0] [--num-env-runners 2]

Results to expect (measured 2026-12-15, 2-core machine, seed 0, the first 6,000 episodes of the
20,000-episode run, the same terminal time limit, replay, batch, update ratio and target cadence
as PrefVeC, 41 min with other runs sharing the cores; docs/results-gridworld.md): evaluation
success 0.00 and collisions 0.00 at every round, and 0.000 / 0.000 over 1,000 episodes at 6,000 --
DQN stands still, as in the paper. The same seed to the full 20,000 episodes (2026-12-16, 116 min
with other runs sharing the cores): 0 collisions in every round, success 0.07-0.20 in 11 of the 29
rounds after 6,000 and 0.00 in the others; 0.092 / 0.000 over 1,000 final episodes. Seeds 1 and 2
to 20,000 (114 min each, two runs on the 2 cores): 0.00 success in every round to 6,016 / 7,006,
later mostly 0.00 with single rounds up to 0.60 / 0.50, never a collision after the first rounds;
0.116 / 0.000 and 0.030 / 0.000 over 1,000 final episodes. DQN never solves GridWorld here.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="dqn", default_episodes=20_000,
                                description=__doc__.splitlines()[0]))
