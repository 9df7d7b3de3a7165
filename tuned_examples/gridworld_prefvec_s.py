"""PrefVeC_S (the paper's static curriculum w^1 in {0, -2, -50, -100, -500, -1000}, w^2 = 1) on the paper's GridWorld.

The config this runs (rllib_prefvec/algorithm/variants.py), with the paper's defaults (§VII-A):

    PrefVeCConfig()
        .environment("prefvec/GridWorld-v0")
        .curriculum(mode="static", preferences=[[0, 1], [-2, 1], [-50, 1], [-100, 1], [-500, 1], [-1000, 1]], budget_episodes=20_000)
        # lr 1e-3, gamma 0.99, batch 128, 10 updates per episode, wPER (alpha 0.9, beta 0.6) of 500,000,
        # and the published code's settings (docs/design.md): target sync every 100 updates, the
        # squared loss summed with a [-1, 1] gradient clamp and AMSGrad, epsilon 0.5 -> 0.01 over the
        # first 40% of each task, psi: one MLP 64-32 per task and feature, sigmoid output; the
        # 20-step time limit ends an episode as a terminal step

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_prefvec_s.py [--episodes 20000] [--seed 0] [--num-env-runners 2]

Results to expect (measured 2026-12-15, 2-core machine, seeds 0-2 at the paper's 20,000-episode
budget; docs/results-gridworld.md): evaluation success >= 0.98 with 0 collisions from 5,004, 5,006
and 6,503 episodes on (seed 2 while still in its second task, w_collision = -2), held in every
later round to 20,000; a 1,000-episode evaluation of the final checkpoint: 1.000 / 0.000 in every
seed.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="prefvec_s", default_episodes=20_000,
                                description=__doc__.splitlines()[0]))
