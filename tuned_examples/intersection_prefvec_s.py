"""PrefVeC_S (the paper's static curriculum, weighted PER) on highway-env's Intersection (left turn).

The config this runs (rllib_prefvec/algorithm/variants.py), with the paper's defaults (§VII-A):

    PrefVeCConfig()
        .environment("prefvec/Intersection-v0")
        .curriculum(mode="static",
                    preferences=[[w1, 1, 1] for w1 in (0, -2, -50, -100, -500, -1000)], budget_episodes=90_000)
        .training(psi_output_activation="linear", psi_architecture="ego_attention")
        # lr 1e-3, gamma 0.99, batch 128, 10 updates per episode, wPER (alpha 0.9, beta 0.6) of 500,000,
        # and the published code's settings (docs/design.md): target sync every 100 updates, the
        # squared loss summed with a [-1, 1] gradient clamp and AMSGrad, epsilon 0.5 -> 0.01 over the
        # first 40% of each task, psi: one ego-attention network per task and feature (rl-agents'
        # EgoAttentionNetwork, the paper's Intersection model); the time limit ends an episode as a
        # terminal step
        # linear psi: the speed feature can fire at every step, so its discounted sum exceeds 1

How to run (the paper's budget is 90,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/intersection_prefvec_s.py [--episodes 90000] [--seed 0] [--num-env-runners 2]

Results to expect (docs/results-intersection.md): not the paper's at the budgets run here. With the
ego-attention network and a 30,000-episode curriculum (5,000 per task, seed 0, 2026-12-20) the
evaluation under w_T fell from 0.18-0.35 success at the end of the first task to 0.04 / 0.00 at
8,020 episodes, in the second (w_collision -2): GPI follows the new task's successor features,
which favour waiting. The earlier MLP 64-32 runs (3 seeds, 2,000 episodes, 2026-12-16) ended at
0.040 ± 0.043 success and 0.160 ± 0.043 collisions.
The 2026-12-25 pilot's PrefVeC_D trial made 20,012 episodes in 6,487 s of Tune time (0 env
runners, two trials on the 2 cores, docs/results-intersection.md), about 3.09 episodes/s. In the
2026-12-20 switch run PrefVeC_S's trial kept pace with PrefVeC_D's; if it still does, the paper's
90,000 episodes take about 8 h per trial on that machine (not measured for PrefVeC_S there);
docs/cluster.md projects a cluster.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="intersection", algo="prefvec_s", default_episodes=90_000,
                                description=__doc__.splitlines()[0]))
