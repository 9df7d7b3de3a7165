"""RLlib SAC (discrete actions) on the paper's GridWorld, as the paper's authors ran it (or with PrefVeC's settings).

SAC learns from the scalar reward phi · w_T with w_T = [-1000, 1]; the paper (Fig. 2a) reports
that it stays idle. `--baselines paper` (the default here) is the authors' run: a stock
SACConfig() of ray 2.4.0, i.e. [256, 256] relu, batch 256, one update per env step after 1,500
steps, lr 3e-4, tau 0.005, a prioritized buffer of 1e6 and ray 2.4's target entropy 0.98 log|A|
(baselines/rllib_baselines.py: RLLIB_24_SAC_*). `--baselines matched` gives it PrefVeC's network,
replay and 10 updates per episode.

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_sac.py [--episodes 20000] [--seed 0] [--baselines paper|matched]

Results to expect (2026-12-23/24, the 2-core reference machine; see
docs/results-gridworld.md, "Nine algorithms at 20,000 episodes, 3 seeds (archived)"):
`matched`: 0.00 success and 0.00 collisions at 20,000 episodes in seeds 0, 1 and 2: it stands still.
`paper`: 0.00 success and 0.00 collisions at 20,000 episodes in seeds 0, 1 and 2 (one update of
[256, 256] networks per env step: 80.9, 89.3 and 105.7 min on one core here, its training episodes
mostly ending in an early collision).
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="sac", default_episodes=20_000, baselines="paper",
                                description=__doc__.splitlines()[0]))
