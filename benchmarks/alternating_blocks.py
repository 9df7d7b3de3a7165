"""Blocks of ``train()`` calls on one trial, alternating between ways of running the same run, and their env steps/s.

Used by ``weight_sync_speed.py`` and ``dqn_sampling_rounds.py``: where two versions of a step give
the same run, switching between them every few calls of one trial is a comparison that a machine
changing speed over minutes moves alike on both sides.
"""

from __future__ import annotations

import time
from typing import Callable


def env_steps(result: dict) -> float:
    """Env steps sampled over the trial's lifetime, from a ``train()`` result."""
    return result["env_runners"]["num_env_steps_sampled_lifetime"]


def train_until(algo, warm_up_env_steps: float) -> float:
    """``train()`` until at least ``warm_up_env_steps`` env steps are sampled (at least once); the count reached."""
    steps = env_steps(algo.train())
    while steps < warm_up_env_steps:
        steps = env_steps(algo.train())
    return steps


def attribute_switches(owner, attribute: str, sides: dict[str, object]) -> dict[str, Callable[[], None]]:
    """One switch per side, each setting ``owner.attribute`` to that side's value."""
    return {name: (lambda value=value: setattr(owner, attribute, value)) for name, value in sides.items()}


def alternate_blocks(algo, sides: dict[str, Callable[[], None]], calls: int, blocks: int,
                     steps_so_far: float) -> dict[str, float]:
    """Env steps/s per side: ``blocks`` rounds, each side's switch then ``calls`` ``train()`` calls, in order."""
    totals = {name: [0.0, 0.0] for name in sides}  # seconds, env steps
    for _ in range(blocks):
        for name, switch in sides.items():
            switch()
            started = time.perf_counter()
            for _ in range(calls):
                now = env_steps(algo.train())
            totals[name][0] += time.perf_counter() - started
            totals[name][1] += now - steps_so_far
            steps_so_far = now
    for name, (seconds, steps) in totals.items():
        print(f"{name}: {steps / seconds:.1f} env steps/s ({steps:.0f} steps)")
    return {name: steps / seconds for name, (seconds, steps) in totals.items()}
