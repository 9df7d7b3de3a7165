"""PrefVeC_D (dynamic curriculum, Eqs. 7-10, weighted PER) on the SUMO on-ramp Merge.

The config this runs (rllib_prefvec/algorithm/variants.py), with the paper's defaults (§VII-A):

    PrefVeCConfig()
        .environment("prefvec/Merge-v0")
        .curriculum(mode="dynamic", rho=0.1, max_tasks=6, budget_episodes=300_000)
        .training(psi_output_activation="sigmoid")
        # lr 1e-3, gamma 0.99, batch 128, 10 updates per episode, wPER (alpha 0.9, beta 0.6) of 500,000,
        # and the published code's settings (docs/design.md): target sync every 100 updates, the
        # squared loss summed with a [-1, 1] gradient clamp and AMSGrad, epsilon 0.5 -> 0.01 over the
        # first 40% of each task, psi: one MLP 64-32 per task and feature; the time limit ends an
        # episode as a terminal step
        # sigmoid psi (the paper's): collision fires once and the distance feature sums to ~0.33

How to run (the paper's budget is 300,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/merge_prefvec_d.py [--episodes 300000] [--seed 0] [--num-env-runners 2]
Fig. 2c's other collision penalties (-100, -1000) and the ego starting at rest, from the CLI:
    .venv/bin/prefvec train --env merge --algo prefvec_d --episodes 300000 --env-set 'target_preference=[-100,1]'
    .venv/bin/prefvec train --env merge --algo prefvec_d --episodes 300000 --env-set initial_ego_speed_ms=0

Results to expect (docs/results-merge.md, "The published scenario, 10,000 episodes", 2026-12-24):
not yet the paper's. At 10,000 episodes (3.3 % of the paper's budget; 6 tasks of 1,667) and w_T =
[-1e6, 1], seeds 0-2 end at 0.02 +- 0.02 success and 0.00 +- 0.00 collisions under GPI, seed 0
scoring 0.00-0.12 success in every round: they wait on the ramp. Seed 0's curriculum is 0 -> -11.18
-> -227.60 -> -394.16 -> -1,150.95 -> -1e6, and of its heads alone the first, trained without the
collision penalty, merges the most (0.22 / 0.10). At w_T = [-1000, 1] seeds 0-2 end at 0.07 +- 0.09
/ 0.01 +- 0.02: seeds 0 and 2 wait (seed 0 scores 0.26 / 0.06 just after its first switch, at 2,001
episodes, and 0.00 / 0.00 in every round from 5,000 on), seed 1 merges in 0.14-0.36 of the episodes
of every round from 4,000 on. At w_T = [-100, 1] seeds 0-2 set off again and end at 0.17 +- 0.09
success and 0.01 +- 0.01 collisions; seed 1 merges in 0.24-0.46 of the episodes in every round from
4,000 episodes on, its best 0.46 / 0.02. With the ego starting at rest (env option
initial_ego_speed_ms=0) and w_T = [-1e6, 1] seeds 0-2 end at 0.01 +- 0.02 success and 0.02 +- 0.03
collisions; seed 0's curriculum 0 -> -7.96 -> -7.97 -> -1e6. The trials took 46.4-65.7 min on one
core (33.4 and 39.5 min on a faster machine of the same kind), so the paper's 300,000 episodes take
about a day per trial on this machine; docs/cluster.md projects a cluster.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="merge", algo="prefvec_d", default_episodes=300_000,
                                description=__doc__.splitlines()[0]))
