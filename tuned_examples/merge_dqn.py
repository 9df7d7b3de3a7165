"""RLlib DQN on the SUMO on-ramp Merge with the paper's settings: the imbalanced-reward baseline.

RLlib DQN learns from the scalar reward phi · w_T with w_T = [-1e6, 1]; the paper (Fig. 2c) reports
that it rarely completes the task. Network MLP 64-32, Adam lr 1e-3, gamma 0.99, batch 128, the
paper's 10 updates per episode (as 10/250 per env step: exact for full-length episodes),
prioritized replay of 500,000 (baselines/rllib_baselines.py: dqn_config).

How to run (the paper's budget is 300,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/merge_dqn.py [--episodes 300000] [--seed 0] [--num-env-runners 2]
Fig. 2c's other collision penalties (-100, -1000) and the ego starting at rest, from the CLI:
    .venv/bin/prefvec train --env merge --algo dqn --episodes 300000 --env-set 'target_preference=[-100,1]'
    .venv/bin/prefvec train --env merge --algo dqn --episodes 300000 --env-set initial_ego_speed_ms=0

Results to expect (docs/results-merge.md, "The published scenario, 10,000 episodes", 2026-12-24):
at 10,000 episodes and w_T = [-1e6, 1], seeds 0-2 end at 0.19 +- 0.22 success and 0.36 +- 0.21
collisions, and they part ways: seed 0's greedy policy waits in 15 of its 20 evaluation rounds and
ends at 0.00 / 0.06; seed 2 sets off in 15 rounds, collides in 0.48-0.92 of the episodes of 13 of
them and ends at 0.08 / 0.52; seed 1 sets off and collides in every round, 0.50 / 0.50 at 10,000. At
w_T = [-1000, 1] seeds 0-2 collide less and end at 0.11 +- 0.11 / 0.04 +- 0.04, ahead of PrefVeC_D
seeds 0-2 there (0.07 +- 0.09 / 0.01 +- 0.02): seed 0's best round is 0.68 / 0.24 at 1,501
episodes and it ends at 0.26 / 0.10; seeds 1 and 2 end nearly waiting. At w_T = [-100, 1] seeds 0-2
end at 0.27 +- 0.08 / 0.06 +- 0.03 (seed 0's best round 0.50 / 0.24), ahead of PrefVeC_D's three
seeds there on mean success (0.17 +- 0.09 / 0.01 +- 0.01). With the ego starting at rest (w_T =
[-1e6, 1]) seeds 0-2 set off and collide, 0.43 +- 0.07 success and 0.57 +- 0.07 collisions at
10,000; the final networks of seeds 0 and 2 speed up at every step of their 50 evaluation scenes.
The trials took 53.8-130.9 min on one core: waiting episodes run to the 250-step limit.
In the paper (300,000 episodes) PrefVeC_D reaches significantly higher success than DQN.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="merge", algo="dqn", default_episodes=300_000,
                                description=__doc__.splitlines()[0]))
