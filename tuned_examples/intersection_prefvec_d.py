"""PrefVeC_D (dynamic curriculum, Eqs. 7-10, weighted PER) on highway-env's Intersection (left turn).

The config this runs (rllib_prefvec/algorithm/variants.py), with the paper's defaults (§VII-A):

    PrefVeCConfig()
        .environment("prefvec/Intersection-v0")
        .curriculum(mode="dynamic", rho=0.1, max_tasks=6, budget_episodes=90_000)
        .training(psi_output_activation="linear", psi_architecture="ego_attention")
        # lr 1e-3, gamma 0.99, batch 128, 10 updates per episode, wPER (alpha 0.9, beta 0.6) of 500,000,
        # and the published code's settings (docs/design.md): target sync every 100 updates, the
        # squared loss summed with a [-1, 1] gradient clamp and AMSGrad, epsilon 0.5 -> 0.01 over the
        # first 40% of each task, psi: one ego-attention network per task and feature (rl-agents'
        # EgoAttentionNetwork, the paper's Intersection model); the time limit ends an episode as a
        # terminal step
        # linear psi: the speed feature can fire at every step, so its discounted sum exceeds 1

How to run (the paper's budget is 90,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/intersection_prefvec_d.py [--episodes 90000] [--seed 0] [--num-env-runners 2]

Results to expect (docs/results-intersection.md): not the paper's at the budgets run here. With the
ego-attention network (seed 0, 2026-12-18) the evaluation under w_T reached 0.33-0.57 success with
0.01-0.06 collisions through the first task (w_collision 0, 5,500 to 15,000 episodes of the 90,000
budget), above DQN's 0.00-0.20, and fell to 0.01 at 17,510, early in the second task: GPI then
follows the new, more careful task's successor features, which favour waiting. A 30,000-episode
curriculum (5,000 per task) showed the same in its second and third tasks (w_collision -42.24 and
-278.82), and with the authors' replay priority sum (curriculum(priority_combine="published")) as
with ours. The authors' published code, run here on a 6,000-episode curriculum, fell the same way
after its first switch. Run again at commit 0e12238 (2026-12-25, to 20,000 episodes), seed 0
scored 0.39-0.57 from 13,522 to 14,525 episodes and 0.00-0.05 in every round but one after its
first switch (w_collision -119.16), 0.00 / 0.04 at 20,012, not above DQN's in any round after
4,000 episodes (DQN: 0.49-0.65 from 6,500 on). The earlier MLP 64-32 runs (3 seeds, 2,000
episodes, 2026-12-16) ended at 0.127 ± 0.025 success and 0.347 ± 0.062 collisions. With unweighted
PER (`prefvec_d_per`, MLP) the replayed collision share falls task by task to 0.014, with wPER it
stays at 0.050-0.068.
The 2026-12-25 pilot's PrefVeC_D trial made 20,012 episodes in 6,487 s of Tune time (0 env
runners, two trials on the 2 cores), about 3.09 episodes/s, so the paper's 90,000 episodes take
about 8 h per trial on that machine; docs/cluster.md projects a cluster.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="intersection", algo="prefvec_d", default_episodes=90_000,
                                description=__doc__.splitlines()[0]))
