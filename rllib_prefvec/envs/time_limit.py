"""How an env's time limit ends an episode: the same rule for every algorithm that trains on it.

``"terminal"`` (the default) ends the episode at the limit with ``terminated=True``: nothing
bootstraps past it. This is what produced the paper's numbers: the authors' envs (gym 0.21) had
only ``done``, so PrefVeC and every baseline treated the limit as terminal. ``"truncate"`` is
gymnasium's convention, ``truncated=True``, and algorithms bootstrap from the last state.

The choice lives in the env, not in an algorithm, so a comparison cannot give PrefVeC one
convention and its baselines the other. ``info["time_limit"]`` is True on the step that hit it.
"""

from __future__ import annotations

TIME_LIMIT_MODES = ("terminal", "truncate")


def check_time_limit_mode(mode: str) -> str:
    """Return ``mode`` or raise ValueError naming the allowed values."""
    if mode not in TIME_LIMIT_MODES:
        raise ValueError(f"time_limit must be one of {TIME_LIMIT_MODES}; got {mode!r}")
    return mode


def end_of_episode(terminated: bool, hit_limit: bool, mode: str) -> tuple[bool, bool]:
    """``(terminated, truncated)`` of a step, given whether it reached the time limit.

    A step that terminates on its own (a collision, the goal) stays terminated either way.
    """
    if terminated:
        return True, False
    if hit_limit:
        return (True, False) if mode == "terminal" else (False, True)
    return False, False
