"""How an env's time limit ends an episode: the same rule for every algorithm that trains on it.

``"terminal"`` (the default) ends the episode at the limit with ``terminated=True``: nothing
bootstraps past it. This is what produced the paper's numbers: the authors' envs (gym 0.21) had
only ``done``, so PrefVeC and every baseline treated the limit as terminal. ``"truncate"`` is
gymnasium's convention, ``truncated=True``, and algorithms bootstrap from the last state.

The choice lives in the env, not in an algorithm, so a comparison cannot give PrefVeC one
convention and its baselines the other. ``info["time_limit"]`` is True on the step that hit it.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator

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


class TerminalTimeLimit(gym.Wrapper):
    """Turns an env's time-limit truncations into terminations (``time_limit="terminal"`` for any env)."""

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        if truncated and not terminated:
            terminated, truncated = True, False
        return observation, reward, terminated, truncated, info


def make_with_time_limit(gym_id: str, **kwargs: Any) -> gym.Env:
    """``gymnasium.make(gym_id, **kwargs)``, applying a ``time_limit`` keyword to any env.

    This project's envs take ``time_limit=`` themselves. Another env gets it as a wrapper: with
    ``"terminal"`` its truncations become terminations, with ``"truncate"`` it is left as it is.
    """
    mode = kwargs.pop("time_limit", None)
    if mode is None:
        return gym.make(gym_id, **kwargs)
    check_time_limit_mode(mode)
    if ":" in gym_id:  # "module:id", as gymnasium.make accepts: importing the module registers the id
        module, _, registered_id = gym_id.partition(":")
        importlib.import_module(module)
    else:
        registered_id = gym_id
    entry_point = gym.spec(registered_id).entry_point
    creator = load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point
    parameters = inspect.signature(creator).parameters
    if "time_limit" in parameters:
        return gym.make(gym_id, time_limit=mode, **kwargs)
    env = gym.make(gym_id, **kwargs)
    return TerminalTimeLimit(env) if mode == "terminal" else env
