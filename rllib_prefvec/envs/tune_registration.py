"""Make the ``prefvec/…`` gymnasium envs creatable inside Ray workers by their plain ids.

A Ray worker has not imported ``rllib_prefvec``, so ``gym.make("prefvec/GridWorld-v0")`` would not
find the id there. Registering a creator with Tune ships it to every worker; the creator imports
the package (which registers the ids) before calling ``gym.make``.

A remote env runner whose env raises is killed by RLlib (``sys.exit(1)``), and the trial's error
then only says the actor died. With ``error_dir`` set, the creator wraps the env so that the env's
own traceback is written there first, where the harness finds it and reports it with the failure.

``read_env_contract`` builds an env the way RLlib would and reads the contract PrefVeC needs.
"""

from __future__ import annotations

import os
import socket
import traceback
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
from ray.tune.registry import ENV_CREATOR, _global_registry, register_env

from rllib_prefvec.envs import GRIDWORLD_ID, INTERSECTION_ID, MERGE_ID
from rllib_prefvec.envs.time_limit import make_with_time_limit
from rllib_prefvec.envs.user_envs import resolve_env_id

PREFVEC_ENV_IDS = (GRIDWORLD_ID, INTERSECTION_ID, MERGE_ID)


class EnvErrorReporter(gym.Wrapper):
    """Writes the traceback of an exception raised by ``reset``/``step`` to ``error_dir``, then re-raises."""

    def __init__(self, env: gym.Env, error_dir: str):
        super().__init__(env)
        self.error_dir = error_dir

    def reset(self, **kwargs):
        try:
            return self.env.reset(**kwargs)
        except Exception:
            self._report("reset")
            raise

    def step(self, action):
        try:
            return self.env.step(action)
        except Exception:
            self._report("step")
            raise

    def _report(self, method: str) -> None:
        directory = Path(self.error_dir)
        directory.mkdir(parents=True, exist_ok=True)
        header = f"{self.env.spec.id if self.env.spec else type(self.env).__name__}.{method}() raised " \
                 f"on {socket.gethostname()} (pid {os.getpid()}):\n"
        (directory / f"{socket.gethostname()}-{os.getpid()}.txt").write_text(header + traceback.format_exc())


def make_env(gym_id: str, env_config: dict[str, Any] | None = None, error_dir: str | None = None) -> gym.Env:
    """Create ``gym_id`` (an id, ``module:id`` or ``module:Class``) with ``env_config`` as keyword arguments."""
    import rllib_prefvec.envs  # noqa: F401  (registers the prefvec ids in this process)

    env = make_with_time_limit(resolve_env_id(gym_id), **dict(env_config or {}))
    return EnvErrorReporter(env, error_dir) if error_dir else env


def register_tune_env(gym_id: str, error_dir: str | None = None) -> str:
    """Register ``gym_id`` with Tune so RLlib configs can name it; returns ``gym_id``."""
    register_env(gym_id, lambda env_config: make_env(gym_id, env_config, error_dir))
    return gym_id


def register_tune_envs() -> None:
    """Register every env of this package with Tune."""
    for gym_id in PREFVEC_ENV_IDS:
        register_tune_env(gym_id)


def read_env_contract(env: str | Callable[[dict], gym.Env] | None, env_config: dict[str, Any]) -> dict[str, Any]:
    """The env's ``feature_names``, ``target_preference``, ``feature_max_discounted_sum`` and
    ``network_architecture`` (the last two None where the env has none).

    Args:
        env: what ``AlgorithmConfig.environment(env=...)`` names: a Tune-registered id, a
            gymnasium id, or a creator taking the env config.
        env_config: the config the env is built with; the env is closed once read.
    """
    if env is None:
        raise ValueError("PrefVeCConfig needs an env: call .environment('prefvec/GridWorld-v0') or similar")
    if isinstance(env, str) and _global_registry.contains(ENV_CREATOR, env):
        instance = _global_registry.get(ENV_CREATOR, env)(dict(env_config))
    elif isinstance(env, str):
        instance = gym.make(resolve_env_id(env), **dict(env_config))
    else:
        instance = env(dict(env_config))
    try:
        base = instance.unwrapped
        missing = [a for a in ("feature_names", "target_preference") if not hasattr(base, a)]
        if missing:
            raise ValueError(
                f"env {env!r} lacks {missing}: PrefVeC needs the env contract of docs/design.md "
                "(info['phi'], feature_names, target_preference)"
            )
        return {
            "feature_names": tuple(base.feature_names),
            "target_preference": [float(x) for x in np.asarray(base.target_preference)],
            "feature_max_discounted_sum": getattr(base, "feature_max_discounted_sum", None),
            # The network the paper used on it, if the env says (Intersection: "ego_attention").
            "network_architecture": getattr(base, "network_architecture", None),
        }
    finally:
        instance.close()


def read_env_errors(error_dir: str | os.PathLike) -> list[str]:
    """The tracebacks ``EnvErrorReporter`` wrote to ``error_dir``, oldest first."""
    directory = Path(error_dir)
    if not directory.is_dir():
        return []
    return [path.read_text() for path in sorted(directory.glob("*.txt"), key=lambda p: p.stat().st_mtime)]
