"""FastRL (successor features trained on w_T only, no curriculum; the paper's ablation) on the paper's GridWorld.

The config this runs (rllib_prefvec/algorithm/variants.py), with the paper's defaults (§VII-A):

    PrefVeCConfig()
        .environment("prefvec/GridWorld-v0")
        .curriculum(mode="none", budget_episodes=20_000)
        # lr 1e-3, gamma 0.99, batch 128, 10 updates per episode, wPER (alpha 0.9, beta 0.6) of 500,000,
        # and the published code's settings (docs/design.md): target sync every 100 updates, the
        # squared loss summed with a [-1, 1] gradient clamp and AMSGrad, epsilon 0.5 -> 0.01 over the
        # first 40% of each task, psi: one MLP 64-32 per task and feature, sigmoid output; the
        # 20-step time limit ends an episode as a terminal step

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_fastrl.py [--episodes 20000] [--seed 0] [--num-env-runners 2]

Results to expect (docs/results-gridworld.md, "FastRL and PrefVeC_D with unweighted PER"): it
stands still, as DQN does. Seed 0 at 20,000 episodes (2026-12-21, 49.4 min): 0.19 success and
0.00 collisions in its GPI evaluation from 1,511 episodes on, never solved. With the earlier
defaults (2026-12-13, 3,000 episodes, 3 seeds): final evaluation success 0.10 +- 0.07, collisions 0.00.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="fastrl", default_episodes=20_000,
                                description=__doc__.splitlines()[0]))
