"""PrefVeC_D (dynamic curriculum, Eqs. 7-10, weighted PER) on the paper's GridWorld.

The config this runs (rllib_prefvec/algorithm/variants.py), with the paper's defaults (§VII-A):

    PrefVeCConfig()
        .environment("prefvec/GridWorld-v0")
        .curriculum(mode="dynamic", rho=0.1, max_tasks=6, budget_episodes=20_000)
        # lr 1e-3, gamma 0.99, batch 128, 10 updates per episode, wPER (alpha 0.9, beta 0.6) of 500,000,
        # and the published code's settings (docs/design.md): target sync every 100 updates, the
        # squared loss summed with a [-1, 1] gradient clamp and AMSGrad, epsilon 0.5 -> 0.01 over the
        # first 40% of each task, psi: one MLP 64-32 per task and feature, sigmoid output; the
        # 20-step time limit ends an episode as a terminal step

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_prefvec_d.py [--episodes 20000] [--seed 0] [--num-env-runners 2]

Results to expect (measured 2026-12-15, 2-core machine, seeds 0-2 at the paper's 20,000-episode
budget, 74-153 min each with other runs sharing the cores; docs/results-gridworld.md): every seed
reaches evaluation success >= 0.98 with 0 collisions by 4,518-5,009 episodes and holds it in every
later round to 20,000; a 1,000-episode evaluation of the final checkpoint solves 1.000 with 0.000
collisions in every seed. Curricula w_collision 0 -> -573 / -250 / -1000 -> -1000, then w_T again
(the paper: three tasks, the middle one at -397 ... -480). With the code of 2026-12-16 seed 0 is
the same run in 21 min (one other run on the second core).
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="prefvec_d", default_episodes=20_000,
                                description=__doc__.splitlines()[0]))
