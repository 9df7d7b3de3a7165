"""A user's Tune sweep: PrefVeC_D on GridWorld over the dynamic rule's ρ and seeds, with `tune.run`.

The config is a plain PrefVeCConfig; Tune's search spaces go into its dict (`config.to_dict()`),
and `tune.run(PrefVeC, config=...)` runs one trial per (ρ, seed). Each trial reports the common
keys of docs/design.md, "Result keys" (through the same metrics callback `prefvec train` uses) and its curriculum.

How to run:
    .venv/bin/python tuned_examples/gridworld_prefvec_d_rho_sweep.py [--episodes 6000] \
        [--rhos 0.05,0.1,0.3] [--seeds 3] [--first-seed 0] [--storage prefvec_results]

The default budget, 6,000 episodes, is the smallest that trained PrefVeC_D in every seed tried:
each of the 6 tasks gets 1,000 episodes, enough to fill its 1,280-transition warm-up (at 2,000
episodes no task does, and every trial stays untrained).

A sweep stopped by Ctrl+C lists its unfinished trials. It cannot be resumed: Ray 2.61's
``tune.run(resume="AUTO")`` fails on this config, whose RLlib class objects (the env runner class,
the callbacks) Tune stores as placeholders that a restored trial no longer holds. Run the missing
seeds again with ``--first-seed`` into another ``--storage``.

Results to expect: one trial per (ρ, seed) in <storage>/gridworld_rho_sweep; the table printed at
the end has the last evaluation success/collision rate, the number of tasks the rule built and its
last preference per trial. With ρ ∈ {0.02, 0.05, 0.1, 0.3, 0.5} and seeds 0–2 at 6,000 episodes,
every trial solved GridWorld and ended at 1.00 / 0.00, the mean episodes to solve per ρ within
3,180–3,362 (docs/results-gridworld.md, "ρ, the dynamic rule's fraction").
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

from ray import tune

from rllib_prefvec import PrefVeC, PrefVeCConfig
from rllib_prefvec.harness.metrics_callback import EVALUATE_ON_DEMAND, EpisodeOutcomeMetrics


def sweep_config(episodes: int, rhos: list[float], seeds: list[int], eval_episodes: int = 100) -> dict:
    """PrefVeC_D's config dict with Tune grid searches over ``rho`` and ``seed``."""
    config = (
        PrefVeCConfig()
        .environment("rllib_prefvec.envs:prefvec/GridWorld-v0")
        .curriculum(mode="dynamic", rho=0.1, max_tasks=6, budget_episodes=episodes)
        .callbacks(functools.partial(EpisodeOutcomeMetrics, eval_interval_episodes=min(500, episodes),
                                     budget_episodes=episodes))
        .evaluation(evaluation_interval=EVALUATE_ON_DEMAND, evaluation_duration=eval_episodes,
                    evaluation_duration_unit="episodes", evaluation_config={"explore": False})
        .fault_tolerance(restart_failed_env_runners=False)
    )
    return {**config.to_dict(), "rho": tune.grid_search(rhos), "seed": tune.grid_search(seeds)}


def run_sweep(episodes: int, rhos: list[float], seeds: list[int], storage: str,
              stop: dict | None = None, eval_episodes: int = 100):
    """Run the sweep; stops each trial at ``episodes`` (or at ``stop``)."""
    return tune.run(PrefVeC, config=sweep_config(episodes, rhos, seeds, eval_episodes),
                    stop=stop or {"episodes_total": episodes}, name="gridworld_rho_sweep",
                    storage_path=str(Path(storage).resolve()), verbose=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6000)
    parser.add_argument("--rhos", default="0.05,0.1,0.3")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--storage", default="prefvec_results")
    parser.add_argument("--iterations", type=int, default=None, help="stop after this many iterations instead")
    parser.add_argument("--first-seed", type=int, default=0, help="seeds --first-seed onwards (default 0)")
    args = parser.parse_args()
    stop = {"training_iteration": args.iterations} if args.iterations else None
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    analysis = run_sweep(args.episodes, [float(r) for r in args.rhos.split(",")], seeds,
                         args.storage, stop=stop, eval_episodes=10 if args.iterations else 100)
    print("| rho | seed | eval success | eval collisions | tasks | last w |\n| --- | --- | --- | --- | --- | --- |")
    for trial in analysis.trials:
        result = trial.last_result
        if trial.status != "TERMINATED" or "eval" not in result:  # stopped (Ctrl+C) before its budget
            print(f"| {trial.config['rho']} | {trial.config['seed']} | unfinished ({trial.status}) | | | |")
            continue
        print(f"| {trial.config['rho']} | {trial.config['seed']} | {result['eval']['success_rate']:.2f} | "
              f"{result['eval']['collision_rate']:.2f} | {result['curriculum']['task'] + 1} | "
              f"{result['curriculum']['w']} |")


if __name__ == "__main__":
    main()
