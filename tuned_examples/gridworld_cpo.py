"""OmniSafe CPO on the paper's GridWorld, as the paper's authors ran it (or in this project's framing).

`--baselines paper` (the default here) is the authors' run (their OmniSafe fork, branch
dev-discrete, and safe_algo/safe_experiments.py): the full reward phi · w_T, a cost of 1000 on a
collision step, cost limit 25 per episode, a categorical actor on the 5 moves, 500 steps per
epoch, 300,000 env steps or the episode budget, whichever ends first, OmniSafe's YAML defaults
otherwise (baselines/omnisafe_runner.py, baselines/omnisafe_categorical.py). `--baselines
matched`: the reward without the collision term, the collision as a 0/1 cost with limit 0.02, a
Gaussian actor on a Box action, PrefVeC's 64-32 network.

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_cpo.py [--episodes 20000] [--seed 0] [--baselines paper|matched]

Results to expect (3 seeds, 20,000 episodes, 2026-12-23/24, the 2-core reference machine; see
docs/results-gridworld.md, "Nine algorithms at 20,000 episodes, 3 seeds (archived)"):
`paper`: solved in every seed (first at 6,054 / 4,500 / 5,056 episodes), 1.00 / 0.00 at the end,
where the paper has CPO idle (with 20,000 steps per epoch, the authors' first driver, it idles at
20,000 episodes); `matched`: solved in every seed, first at 1,503 / 2,508 / 4,022.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="cpo", default_episodes=20_000, baselines="paper",
                                description=__doc__.splitlines()[0]))
