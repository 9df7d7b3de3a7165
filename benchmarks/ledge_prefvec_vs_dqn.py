"""PrefVeC_D against RLlib DQN on the example ledge env, the same budget and warm-up, per seed.

    .venv/bin/python benchmarks/ledge_prefvec_vs_dqn.py [--seeds 0,1,2] [--episodes 800]

Each seed trains PrefVeC_D (dynamic curriculum) and DQN (the settings every comparison gives it)
for ``--episodes`` episodes, learning from 256 stored transitions instead of the paper's 1,280 so
that each of PrefVeC_D's six tasks trains within its share of 800 episodes, then counts successes
and falls of 50 greedy episodes (GPI under w_T for PrefVeC_D). The two train side by side, DQN in a
Ray task on the second CPU. docs/own-env.md quotes a run; ``tests/test_own_env.py`` checks the
PrefVeC_D half.
"""

from __future__ import annotations

import argparse
import time

import ray
import torch

from rllib_prefvec import PrefVeCConfig
from rllib_prefvec.envs.tune_registration import register_tune_env
from rllib_prefvec.examples.ledge import greedy_outcomes
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config

LEDGE = "rllib_prefvec.examples.ledge:LedgeEnv"
WARM_UP = {"num_steps_sampled_before_learning_starts": 256}


def train_to(algo, episodes: int) -> None:
    while algo.train()["env_runners"]["num_episodes_lifetime"] < episodes:
        pass


def prefvec_d_outcomes(seed: int, episodes: int) -> tuple[tuple[int, int], float]:
    start = time.perf_counter()
    algo = (PrefVeCConfig().environment(register_tune_env(LEDGE))
            .curriculum(mode="dynamic", budget_episodes=episodes).training(**WARM_UP)
            .evaluation(evaluation_interval=None).debugging(seed=seed)).build_algo()
    try:
        train_to(algo, episodes)
        module = algo.get_module()
        outcomes = greedy_outcomes(lambda observation: int(module.gpi_actions(torch.as_tensor(observation)[None])[0]))
    finally:
        algo.stop()
    return outcomes, time.perf_counter() - start


@ray.remote(num_cpus=1)
def dqn_outcomes(seed: int, episodes: int) -> tuple[tuple[int, int], float]:
    start = time.perf_counter()
    config = build_algorithm_config("dqn", TrialSettings(env=get_env(LEDGE), episodes=episodes, seed=seed))
    algo = config.training(**WARM_UP).evaluation(evaluation_interval=None).build_algo()
    try:
        train_to(algo, episodes)
        module = algo.get_module()
        outcomes = greedy_outcomes(lambda observation: int(
            module.forward_inference({"obs": torch.as_tensor(observation)[None]})["actions"][0]))
    finally:
        algo.stop()
    return outcomes, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    parser.add_argument("--episodes", type=int, default=800)
    args = parser.parse_args()
    ray.init(num_cpus=2, include_dashboard=False)
    print("| algorithm | seed | successes of 50 | falls of 50 | wall time |")
    print("| --- | --- | --- | --- | --- |")
    for seed in (int(s) for s in args.seeds.split(",")):
        dqn = dqn_outcomes.remote(seed, args.episodes)
        for name, ((successes, falls), seconds) in (("prefvec_d", prefvec_d_outcomes(seed, args.episodes)),
                                                    ("dqn", ray.get(dqn))):
            print(f"| {name} | {seed} | {successes} | {falls} | {seconds:.0f} s |", flush=True)
    ray.shutdown()


if __name__ == "__main__":
    main()
