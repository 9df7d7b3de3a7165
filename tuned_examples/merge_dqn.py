"""RLlib DQN on the SUMO on-ramp Merge with the paper's settings: the imbalanced-reward baseline.

RLlib DQN learns from the scalar reward phi · w_T with w_T = [-1e6, 1]; the paper (Fig. 2c) reports
that it rarely completes the task. Network MLP 64-32, Adam lr 1e-3, gamma 0.99, batch 128, the
paper's 10 updates per episode (as 10/250 per env step: exact for full-length episodes),
prioritized replay of 500,000 (baselines/rllib_baselines.py: dqn_config).

How to run (the paper's budget is 300,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/merge_dqn.py [--episodes 300000] [--seed 0] [--num-env-runners 2]

Results to expect: not measured with the current defaults (terminal time limit, the published
code's settings), and never at the paper's budget (300,000 episodes: 7.5-9.7 h of sampling with 2 env
runners here plus its learner's time; docs/cluster.md). Only 8-episode smoke runs were made
(tests/test_driving_training_integration.py): they train and evaluate.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="merge", algo="dqn", default_episodes=300_000,
                                description=__doc__.splitlines()[0]))
