"""OmniSafe P3O on the paper's GridWorld, as the paper's authors ran it (or in this project's framing).

`--baselines paper` (the default here) is the authors' framing (their OmniSafe fork, branch
dev-discrete): the full reward phi · w_T, a cost of 1000 on a collision step, cost limit 25 per
episode, a categorical actor on the 5 moves, 500 steps per epoch, 300,000 env steps or the
episode budget, whichever ends first, OmniSafe's YAML defaults otherwise
(baselines/omnisafe_runner.py). `--baselines matched`: the reward without the collision term, the
collision as a 0/1 cost with limit 0.02, a Gaussian actor on a Box action, PrefVeC's 64-32 network.

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_p3o.py [--episodes 20000] [--seed 0] [--baselines paper|matched]

Results to expect (3 seeds, 2026-12-23/24, the 2-core reference machine; see
docs/results-gridworld.md, "Nine algorithms at 20,000 episodes, 3 seeds (archived)"):
`paper`: seed 0 solved at 4,054 episodes, seeds 1 and 2 nearly idle (0.15 and 0.20 success, no
collisions) when the 300,000-step budget ends them at 17,520 and 17,860 episodes; `matched`: solved
in every seed, first at 1,022 / 1,516 / 4,516 episodes, 1.00 / 0.00 at 20,000.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="p3o", default_episodes=20_000, baselines="paper",
                                description=__doc__.splitlines()[0]))
