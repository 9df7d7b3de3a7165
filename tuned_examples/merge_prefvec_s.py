"""PrefVeC_S (the paper's static curriculum, weighted PER) on the SUMO on-ramp Merge.

The config this runs (rllib_prefvec/algorithm/variants.py), with the paper's defaults (§VII-A):

    PrefVeCConfig()
        .environment("prefvec/Merge-v0")
        .curriculum(mode="static",
                    preferences=[[w1, 1] for w1 in (0, -2, -50, -1000, -5000, -1e6)], budget_episodes=300_000)
        .training(psi_output_activation="sigmoid")
        # lr 1e-3, gamma 0.99, batch 128, 10 updates per episode, wPER (alpha 0.9, beta 0.6) of 500,000,
        # and the published code's settings (docs/design.md): target sync every 100 updates, the
        # squared loss summed with a [-1, 1] gradient clamp and AMSGrad, epsilon 0.5 -> 0.01 over the
        # first 40% of each task, psi: one MLP 64-32 per task and feature; the time limit ends an
        # episode as a terminal step
        # sigmoid psi (the paper's): collision fires once and the distance feature sums to ~0.33

How to run (the paper's budget is 300,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/merge_prefvec_s.py [--episodes 300000] [--seed 0] [--num-env-runners 2]

Results to expect (docs/results-merge.md, "The published scenario, 10,000 episodes", 2026-12-24):
not yet the paper's. At 10,000 episodes (3.3 % of the paper's budget; 6 tasks of 1,667) and w_T =
[-1e6, 1], seeds 0-2 end at 0.00 +- 0.00 success and 0.01 +- 0.01 collisions under GPI. Seed 1
scores 0.00-0.20 success in every evaluation round under GPI, its best 0.16-0.20 in the third task
(w_collision -50), and ends at 0.00 / 0.02; seed 2's best is 0.14 / 0.08 in the first task, and it
scores 0.00 / 0.00 in every round from 4,000 episodes on. Seed 0's untrained network waits, and it
scores 0.00 / 0.00 in every round from 3,500 episodes on. The trials took 55.9-78.5 min on one core,
so the paper's 300,000 episodes take more than a day per trial on this machine; docs/cluster.md
projects a cluster.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="merge", algo="prefvec_s", default_episodes=300_000,
                                description=__doc__.splitlines()[0]))
