"""Your own env behind ``--env``: a registered gymnasium id or ``module:Class``, checked against the contract.

``prefvec train --env my_package.envs:MyEnv`` (or ``--env my-namespace/MyEnv-v0``) trains on any
env that keeps the env contract of docs/own-env.md. ``resolve_env_id`` turns either form into an id
``gymnasium.make`` knows in this process (a Ray worker calls it again in its own process);
``check_env_contract`` builds the env once, resets and steps it, and names everything the contract
needs that it lacks, in one line, before Ray starts.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

import gymnasium as gym
import numpy as np

# Namespace of the gymnasium ids under which ``module:Class`` envs are registered.
USER_NAMESPACE = "prefvec-user"


def resolve_env_id(env: str) -> str:
    """A gymnasium id for ``env`` that ``gymnasium.make`` can build in this process.

    Args:
        env: a registered id (``"ns/Name-v0"``), gymnasium's ``"module:ns/Name-v0"`` (the module
            registers the id when imported), or ``"module:Class"`` (a ``gymnasium.Env`` subclass,
            registered here under ``prefvec-user/<module>.<Class>``, with its ``max_episode_steps``
            attribute as the time limit if it has one).

    Raises:
        ValueError: the id is unknown, the module cannot be imported, or the class is not an env.
    """
    if env in gym.registry:
        return env
    if ":" not in env:
        raise ValueError(f"unknown env {env!r}: not a gymnasium id registered in this process; pass "
                         "'module:Class' or 'module:registered-id' so that its module is imported first")
    module_name, _, attribute = env.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ValueError(f"--env {env}: cannot import {module_name!r} ({error})") from None
    if attribute in gym.registry:
        return attribute
    target = getattr(module, attribute, None)
    if not (inspect.isclass(target) and issubclass(target, gym.Env)):
        raise ValueError(f"--env {env}: {module_name} has no gymnasium.Env subclass or registered id {attribute!r}")
    env_id = f"{USER_NAMESPACE}/{module_name}.{attribute}"
    if env_id not in gym.registry:
        gym.register(id=env_id, entry_point=env, max_episode_steps=getattr(target, "max_episode_steps", None))
    return env_id


def _is_flag(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def contract_problems(env: gym.Env) -> list[str]:
    """What ``env`` lacks of the env contract (an empty list when it keeps it); resets and steps it once."""
    base = env.unwrapped
    problems = []
    if not isinstance(env.action_space, gym.spaces.Discrete):
        problems.append(f"a Discrete action space (it has {type(env.action_space).__name__})")
    if not (isinstance(env.observation_space, gym.spaces.Box) and len(env.observation_space.shape) == 1):
        problems.append("a flat (1-D) Box observation space")
    names = getattr(base, "feature_names", None)
    target = getattr(base, "target_preference", None)
    if names is None:
        problems.append("a feature_names attribute")
    if target is None:
        problems.append("a target_preference attribute")
    elif names is not None and np.shape(target) != (len(names),):
        problems.append(f"target_preference with one weight per feature ({len(names)})")
    if not callable(getattr(base, "set_preference", None)):
        problems.append("a set_preference(w) method")
    if problems or names is None:
        return problems
    d = len(names)
    _, info = env.reset(seed=0)
    phi = np.asarray(info.get("phi", None)) if isinstance(info, dict) else None
    if phi is None or phi.shape != (d,) or np.any(phi != 0):
        problems.append(f'reset info["phi"] of zeros, shape ({d},)')
    _, _, terminated, truncated, info = env.step(env.action_space.sample())
    phi = info.get("phi", None) if isinstance(info, dict) else None
    if phi is None or np.shape(phi) != (d,):
        problems.append(f'step info["phi"] of shape ({d},)')
    for flag in ("is_collision", "is_success"):
        if not (isinstance(info, dict) and _is_flag(info.get(flag))):
            problems.append(f'a bool info["{flag}"] on every step')
    return problems


def check_env_contract(env_id: str, env_config: dict[str, Any] | None = None) -> gym.Env:
    """Build ``env_id`` and raise ValueError (one line) naming what the contract needs that it lacks.

    Returns the env, reset, for its caller to read (and close).
    """
    env = gym.make(env_id, **dict(env_config or {}))
    problems = contract_problems(env)
    if problems:
        env.close()
        raise ValueError(f"env {env_id} does not keep the env contract (docs/own-env.md): it needs "
                         + "; ".join(problems))
    return env


def check_env_options(gym_id: str, options: dict[str, Any] | None) -> dict[str, Any]:
    """``options`` (env keyword arguments) if the env takes them, else a one-line ValueError.

    The env is built once with them and closed, so a misspelt name or a bad value fails before
    Ray starts rather than in every trial. ``time_limit`` has its own flag and is refused here.
    """
    from rllib_prefvec.envs.time_limit import make_with_time_limit

    options = dict(options or {})
    if not options:
        return options
    if "time_limit" in options:
        raise ValueError("set the time limit with --time-limit, not as an env option")
    try:
        instance = make_with_time_limit(resolve_env_id(gym_id), **options)
    except Exception as error:  # noqa: BLE001 (any failure to build the env is the options' one-line error)
        raise ValueError(f"{gym_id} does not take the env options {options}: {error}") from None
    instance.close()
    return options
