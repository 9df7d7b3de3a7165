"""RLlib PPO on the paper's GridWorld, as the paper's authors ran it (or with PrefVeC's settings).

PPO learns from the scalar reward phi · w_T with w_T = [-1000, 1]; the paper (Fig. 2a) reports
about 50 % success. `--baselines paper` (the default here) is the authors' run: a stock PPOConfig()
of ray 2.4.0 (their example/rllib_examples.py), i.e. [256, 256] tanh with a separate value
network, 4,000 steps per iteration, 30 passes in minibatches of 128, lr 5e-5, lambda 1.0, clip
0.3 (baselines/rllib_baselines.py: RLLIB_24_PPO_*). `--baselines matched` gives it PrefVeC's
64-32 network and lr 1e-3, 1,280 steps and 10 passes per iteration.

How to run (the paper's budget is 20,000 episodes, 3 seeds):
    .venv/bin/python tuned_examples/gridworld_ppo.py [--episodes 20000] [--seed 0] [--baselines paper|matched]

Results to expect (3 seeds, 20,000 episodes, 2026-12-23/24, the 2-core reference machine; see
docs/results-gridworld.md, "Nine algorithms at 20,000 episodes, 3 seeds (archived)"):
`paper`: final greedy success 0.54 / 0.10 / 0.58 in seeds 0 / 1 / 2 (0.41 +- 0.22), no collisions,
never solved; `matched`: solved in every seed (first round >= 0.98 success and <= 0.01 collisions at
4,104 / 4,555 / 5,157 episodes), 1.00 / 0.00 at 20,000.
"""

import sys

from rllib_prefvec.harness import tuned_example_main

if __name__ == "__main__":
    sys.exit(tuned_example_main(env="gridworld", algo="ppo", default_episodes=20_000, baselines="paper",
                                description=__doc__.splitlines()[0]))
