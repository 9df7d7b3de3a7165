"""PrefVeC_D (dynamic curriculum, Eqs. 7-10, weighted PER) on the paper's GridWorld.

The config this runs (rllib_prefvec/variants.py), with the paper's defaults (§VII-A):

    PrefVeCConfig()
        .environment("prefvec/GridWorld-v0")
        .curriculum(mode="dynamic", rho=0.1, max_tasks=6, budget_episodes=20_000)
        # lr 1e-3, gamma 0.99, batch 128, 10 updates per episode, wPER (alpha 0.9, beta 0.6) of 500,000,
        # target sync every 10 updates, epsilon 0.5 -> 0.01 over the first 40% of each task,
        # psi: MLP 64-32 per task, sigmoid output

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_prefvec_d.py [--episodes 20000] [--seed 0] [--num-env-runners 2]

Results to expect (measured 2026-12-13, 2-core machine, 10,000 episodes, 3 seeds, 9.5 min a run
alone; docs/results-gridworld.md): final evaluation success 0.06 ± 0.05, collisions 0.00 — the
agent stands still, short of the paper. With `.training(truncation_is_terminal=True)` (3 seeds):
success 0.70 ± 0.43 and collisions 0.00; seeds 0 and 2 at 1.00 from 7,018 and 9,018 episodes on,
seed 1 at 0.09. See the document for why.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="prefvec_d", default_episodes=20_000,
                                description=__doc__.splitlines()[0]))
