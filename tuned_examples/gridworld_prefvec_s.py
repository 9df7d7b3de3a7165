"""PrefVeC_S (the paper's static curriculum w^1 in {0, -2, -50, -100, -500, -1000}, w^2 = 1) on the paper's GridWorld.

The config this runs (rllib_prefvec/variants.py), with the paper's defaults (§VII-A):

    PrefVeCConfig()
        .environment("prefvec/GridWorld-v0")
        .curriculum(mode="static", preferences=[[0, 1], [-2, 1], [-50, 1], [-100, 1], [-500, 1], [-1000, 1]], budget_episodes=20_000)
        # lr 1e-3, gamma 0.99, batch 128, 10 updates per episode, wPER (alpha 0.9, beta 0.6) of 500,000,
        # target sync every 10 updates, epsilon 0.5 -> 0.01 over the first 40% of each task,
        # psi: MLP 64-32 per task, sigmoid output

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_prefvec_s.py [--episodes 20000] [--seed 0] [--num-env-runners 2]

Results to expect (measured 2026-12-13, 2-core machine; docs/results-gridworld.md): at 3,000
episodes, 3 seeds (2.6 min a run), final evaluation success 0.06 ± 0.04 and collisions 0.00 — it
stands still. At 10,000 episodes, seed 0, with `.training(truncation_is_terminal=True)` (measured
before the learning warm-up was counted once per run): success 1.00 and collisions 0.00, first
>= 90% at 9,543 episodes.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="prefvec_s", default_episodes=20_000,
                                description=__doc__.splitlines()[0]))
