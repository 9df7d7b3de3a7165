"""The published dynamic rule's step from each finished head of a PrefVeC checkpoint, with both gaps.

    .venv/bin/python benchmarks/curriculum_gap.py TRIAL_OR_CHECKPOINT [--episodes 150] [--epsilon 0.05]

For each head whose task has ended (0 .. active − 1), runs ``--episodes`` episodes of that head's
ε-greedy policy under its own w (episode k of head h seeded 20,000 + h, then the env runs on),
takes its successor features on every visited state and prints the step ``published_step`` takes
with the gap over all features (Eq. 8, ``curriculum(gap="all_features")``) and over the first two
(the authors' code, ``gap="first_two_features"``), raising the first IMC group. The visited states
stand in for the finished task's replay buffer, which the run itself drew from by priority. Heads
are frozen once their task ends, so any later checkpoint gives the same ψ. docs/results-intersection.md,
"The dynamic rule's gap", has a run.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from rllib_prefvec.curriculum import current_group, next_preference_published, published_step
from rllib_prefvec.envs.time_limit import make_with_time_limit
from rllib_prefvec.harness.library_evaluation import load_library

GAPS = ("all_features", "first_two_features")


def visited_states(library, head: int, w: np.ndarray, episodes: int, epsilon: float) -> np.ndarray:
    """Observations of ``episodes`` episodes of head ``head``'s ε-greedy policy under ``w``."""
    env = make_with_time_limit(library.env_id, **library.env_config)
    rng = np.random.default_rng(head)
    states = []
    try:
        obs, _ = env.reset(seed=20_000 + head)
        for _ in range(episodes):
            done = False
            while not done:
                states.append(np.asarray(obs))
                with torch.no_grad():
                    psi = library.module.psi(torch.as_tensor(np.asarray(obs)[None]))[head, 0].numpy()
                explore = rng.random() < epsilon
                action = int(rng.integers(env.action_space.n)) if explore else int(np.argmax(psi @ w))
                obs, _, terminated, truncated, _ = env.step(action)
                done = terminated or truncated
            obs, _ = env.reset()
    finally:
        env.close()
    return np.array(states)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", help="a PrefVeC trial folder or checkpoint folder")
    parser.add_argument("--episodes", type=int, default=150, help="episodes of each head's policy (default 150)")
    parser.add_argument("--epsilon", type=float, default=0.05, help="exploration of those episodes (default 0.05)")
    parser.add_argument("--rho", type=float, default=0.1, help="the rule's ρ (default 0.1, the paper's)")
    args = parser.parse_args()

    library = load_library(args.checkpoint)
    module = library.module
    preferences = module.preferences.numpy().astype(np.float64)
    print(f"{library.checkpoint}: {library.trained_tasks} heads, target {library.target.tolist()}")
    for head in range(library.trained_tasks - 1):
        w = preferences[head]
        group = current_group(w, library.target)
        if group is None:
            print(f"head {head}: w = w_T, no step")
            continue
        direction = np.zeros(len(w))
        direction[group] = np.sign(library.target[group])
        states = visited_states(library, head, w, args.episodes, args.epsilon)
        with torch.no_grad():
            psi = module.psi(torch.as_tensor(states))[head].numpy().astype(np.float64)
        steps = [f"{gap}: step {published_step(psi, w, direction, args.rho, gap):.2f}, next w "
                 f"{np.round(next_preference_published(psi, w, library.target, args.rho, gap), 2).tolist()}"
                 for gap in GAPS]
        print(f"head {head}, w {np.round(w, 2).tolist()}, {len(states)} states; " + "; ".join(steps), flush=True)


if __name__ == "__main__":
    main()
