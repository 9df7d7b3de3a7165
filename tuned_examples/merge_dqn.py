"""RLlib DQN on the SUMO on-ramp Merge with the paper's settings: the imbalanced-reward baseline.

RLlib DQN learns from the scalar reward phi · w_T with w_T = [-1e6, 1]; the paper (Fig. 2c) reports
that it rarely completes the task. Network MLP 64-32, Adam lr 1e-3, gamma 0.99, batch 128, the
paper's 10 updates per episode (as 10/250 per env step: exact for full-length episodes),
prioritized replay of 500,000 (baselines/rllib_baselines.py: dqn_config).

How to run (the paper's budget is 300,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/merge_dqn.py [--episodes 300000] [--seed 0] [--num-env-runners 2]

Results to expect: not measured at the paper's budget (300,000 episodes: ~7 h of sampling with
2 env runners here, docs/performance.md). Measured 2026-12-13, with the defaults of that day (time limit bootstrapped, target sync every
10 env steps), on the 2-core machine, 600
episodes, seed 0, 0 env runners (`prefvec compare`, 5.1 min): final evaluation (20 episodes)
success 0.00, collisions 0.00; the best round, early on, reached success 0.70 (the ego's random
initial speed carries it through, as the paper notes for DQN's non-zero rewards).
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="merge", algo="dqn", default_episodes=300_000,
                                description=__doc__.splitlines()[0]))
