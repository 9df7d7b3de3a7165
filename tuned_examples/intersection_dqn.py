"""RLlib DQN on highway-env's Intersection (left turn) with the paper's settings: the imbalanced-reward baseline.

RLlib DQN learns from the scalar reward phi · w_T with w_T = [-1000, 1, 1]; the paper (Fig. 2b) reports
that it rarely completes the task. Network: rl-agents' ego-attention Q-network, as in the paper
(baselines/ego_attention_dqn.py), Adam lr 1e-3, gamma 0.99, batch 128, the
paper's 10 updates per episode (as 10/13 per env step: exact for full-length episodes),
prioritized replay of 500,000 (baselines/rllib_baselines.py: dqn_config).

How to run (the paper's budget is 90,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/intersection_dqn.py [--episodes 90000] [--seed 0] [--num-env-runners 2]

Results to expect (docs/results-intersection.md): not the paper's, where DQN learns to wait. With
the ego-attention network, seed 0 at commit 0e12238 (2026-12-25) crosses in 0.49-0.65 of the
evaluation episodes with 0.04-0.19 collisions in every round from 6,500 to 20,011 episodes. In an
earlier pilot (seed 0, 2026-12-18, its replay draws then unseeded) the evaluation success stayed at
0.00-0.20 from 4,500 to 10,505 episodes (0.20 / 0.13 at the last round). With the earlier MLP 64-32
(3 seeds, 2,000 episodes, 2026-12-16): 0.00 success in nearly every round from ~750 episodes on,
final 0.007 ± 0.009 success and 0.067 ± 0.009 collisions.
In the 2026-12-25 pilot this DQN made 20,011 episodes in 6,880 s of Tune time (0 env runners,
two trials on the 2 cores), about 2.91 episodes/s, so the paper's 90,000 episodes take about 8.6 h
per trial on that machine; docs/cluster.md projects a cluster.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="intersection", algo="dqn", default_episodes=90_000,
                                description=__doc__.splitlines()[0]))
