"""RLlib DQN on the SUMO on-ramp Merge with the paper's settings: the imbalanced-reward baseline.

RLlib DQN learns from the scalar reward phi · w_T with w_T = [-1e6, 1]; the paper (Fig. 2c) reports
that it rarely completes the task. Network MLP 64-32, Adam lr 1e-3, gamma 0.99, batch 128, the
paper's 10 updates per episode (as 10/250 per env step: exact for full-length episodes),
prioritized replay of 500,000 (baselines/rllib_baselines.py: dqn_config).

How to run (the paper's budget is 300,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/merge_dqn.py [--episodes 300000] [--seed 0] [--num-env-runners 2]

Results to expect (docs/results-merge.md, 3 seeds, 1,000 episodes, 2026-12-16): at 1,000 episodes it
has not stalled yet in two of three seeds: final 0.473 ± 0.336 success and 0.173 ± 0.127
collisions (seeds 1 and 2: 0.68 and 0.74 success with 0.30 and 0.22 collisions; seed 0: 0.00 /
0.00). In the paper (300,000 episodes) PrefVeC_D reaches significantly higher success than DQN,
which was not run here (docs/cluster.md has the cluster commands).
These ran on the Merge env as it was before commit e1644b0, which gave it the published scenario's
lanes, highway cars (braking at most 0.5 m/s²) and demand: fixed policies collide about twice as
often there (docs/design.md, "Environments").
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="merge", algo="dqn", default_episodes=300_000,
                                description=__doc__.splitlines()[0]))
