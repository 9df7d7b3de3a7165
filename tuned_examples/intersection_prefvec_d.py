"""PrefVeC_D (dynamic curriculum, Eqs. 7-10, weighted PER) on highway-env's Intersection (left turn).

The config this runs (rllib_prefvec/algorithm/variants.py), with the paper's defaults (§VII-A):

    PrefVeCConfig()
        .environment("prefvec/Intersection-v0")
        .curriculum(mode="dynamic", rho=0.1, max_tasks=6, budget_episodes=90_000)
        .training(psi_output_activation="linear")
        # lr 1e-3, gamma 0.99, batch 128, 10 updates per episode, wPER (alpha 0.9, beta 0.6) of 500,000,
        # and the published code's settings (docs/design.md): target sync every 100 updates, the
        # squared loss summed with a [-1, 1] gradient clamp and AMSGrad, epsilon 0.5 -> 0.01 over the
        # first 40% of each task, psi: one MLP 64-32 per task and feature; the time limit ends an
        # episode as a terminal step
        # linear psi: the speed feature can fire at every step, so its discounted sum exceeds 1

How to run (the paper's budget is 90,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/intersection_prefvec_d.py [--episodes 90000] [--seed 0] [--num-env-runners 2]

Results to expect: not measured at a useful budget. The paper's 90,000 episodes would take about
3.2-4.0 h of sampling with 2 env runners plus ~0.8 h of PrefVeC learning on
this 2-core machine (docs/cluster.md: 80.8 sampled steps/s with 2 runners, 312 updates/s, measured
2026-12-16). Only 8-episode smoke runs with 2
env runners were made (tests/test_driving_training_integration.py): they train and evaluate.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="intersection", algo="prefvec_d", default_episodes=90_000,
                                description=__doc__.splitlines()[0]))
