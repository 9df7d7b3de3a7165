"""RLlib DQN on the SUMO on-ramp Merge with the paper's settings: the imbalanced-reward baseline.

RLlib DQN learns from the scalar reward phi · w_T with w_T = [-1e6, 1]; the paper (Fig. 2c) reports
that it rarely completes the task. Network MLP 64-32, Adam lr 1e-3, gamma 0.99, batch 128, the
paper's 10 updates per episode (as 10/250 per env step: exact for full-length episodes),
prioritized replay of 500,000 (baselines/rllib_baselines.py: dqn_config).

How to run (the paper's budget is 300,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/merge_dqn.py [--episodes 300000] [--seed 0] [--num-env-runners 2]

Results to expect (docs/results-merge.md, "The published scenario, 10,000 episodes", 2026-12-24):
at 10,000 episodes and w_T = [-1e6, 1], seed 0's greedy policy waits in 15 of its 20 evaluation
rounds and collides in most episodes of the others (0.24 / 0.62, 0.32 / 0.42 and 0.32 / 0.66 between
8,001 and 9,500 episodes); it ends at 0.00 success and 0.06 collisions. Seeds 1-2 have not
finished. That trial took 130.9 min on one core: its waiting episodes run to the 250-step limit.
In the paper (300,000 episodes) PrefVeC_D reaches significantly higher success than DQN.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="merge", algo="dqn", default_episodes=300_000,
                                description=__doc__.splitlines()[0]))
