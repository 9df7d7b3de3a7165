"""The paper's Intersection (§VII-A): highway-env's ``intersection-v0`` behind the env contract.

highway-env is used as it is; this wrapper sets the authors' configuration, flattens the
(15, 7) Kinematics observation into a Box, and turns highway-env's own per-component rewards
(``info["rewards"]``) into the reward features ``phi = [crashed, high speed, arrived]``.
"""

from __future__ import annotations

import copy
from typing import Any, Mapping, Sequence

import gymnasium as gym
import numpy as np

from rllib_prefvec.envs.preference import PreferenceMixin
from rllib_prefvec.envs.time_limit import check_time_limit_mode, end_of_episode

VEHICLES_COUNT = 15
KINEMATICS_FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h")
DURATION_S = 13
POLICY_FREQUENCY_HZ = 1
MAX_EPISODE_STEPS = DURATION_S * POLICY_FREQUENCY_HZ
GAMMA = 0.99

# The authors' configuration (docs/design.md, "Environments"); user overrides are merged into it key by key.
AUTHORS_CONFIG: dict[str, Any] = {
    "observation": {
        "type": "Kinematics",
        "vehicles_count": VEHICLES_COUNT,
        "features": list(KINEMATICS_FEATURES),
        "features_range": {"x": [-100, 100], "y": [-100, 100], "vx": [-20, 20], "vy": [-20, 20]},
        "absolute": True,
        "normalize": True,
        "clip": True,
        "order": "shuffled",
        "see_behind": True,
        "flatten": False,
        "observe_intentions": False,
    },
    "action": {
        "type": "DiscreteMetaAction",
        "longitudinal": True,
        "lateral": False,
        "target_speeds": [0, 4.5, 9],
    },
    "duration": DURATION_S,
    "policy_frequency": POLICY_FREQUENCY_HZ,
    "simulation_frequency": 15,
    "initial_vehicle_count": 10,
    "spawn_probability": 0.6,
}

# highway-env's reward components, in the order of ``feature_names``.
REWARD_COMPONENTS = ("collision_reward", "high_speed_reward", "arrived_reward")


def merge_config(defaults: Mapping[str, Any], overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """``defaults`` with ``overrides`` merged in recursively (highway-env's own ``configure`` is shallow)."""
    merged = copy.deepcopy(dict(defaults))
    for key, value in (overrides or {}).items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = merge_config(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


class IntersectionEnv(PreferenceMixin, gym.Env):
    """highway-env's intersection (left turn, 3 longitudinal actions) with ``w_T = [-1000, 1, 1]``.

    Observation: 15 vehicles × [presence, x, y, vx, vy, cos_h, sin_h], normalised and clipped to
    [-1, 1] by highway-env, flattened to (105,). Actions: 0 slower, 1 idle, 2 faster (target
    speeds 0 / 4.5 / 9 m/s). Reward features per step: crashed, the clipped speed feature
    ``clip((speed - 7) / 2, 0, 1)`` and arrived. An episode ends on a crash or an arrival, and
    after 13 s (13 decisions at 1 Hz) as a terminal step by default (the paper's runs) or as a
    truncation (``time_limit="truncate"``).

    Args:
        config: highway-env config overrides, merged into the authors' configuration.
        preference: the preference vector ``w`` of the scalar reward; defaults to ``w_T``.
        target_preference: this env's ``w_T`` instead of the class's (same length); ``preference``
            defaults to it.
        render_mode: highway-env's render mode (``"rgb_array"`` or ``"human"``).
        time_limit: what the 13 s limit does: ``"terminal"`` (paper) or ``"truncate"``.
        fast_simulation: run highway-env with the exact speed-ups of ``highway_speedups`` (the same
            trajectories bit for bit, about twice the steps/s); False runs stock highway-env.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": POLICY_FREQUENCY_HZ}
    feature_names = ("collision", "high_speed", "arrived")
    target_preference = np.array([-1000.0, 1.0, 1.0])
    # The paper's network on this observation (15 vehicles × 7 features): rl-agents' ego-attention.
    network_architecture = "ego_attention"
    # The speed feature can fire at every step, so its discounted sum exceeds 1: psi must be linear.
    feature_max_discounted_sum = (1.0, float(sum(GAMMA**t for t in range(MAX_EPISODE_STEPS))), 1.0)

    def __init__(
        self,
        config: Mapping[str, Any] | None = None,
        preference: Sequence[float] | None = None,
        target_preference: Sequence[float] | None = None,
        render_mode: str | None = None,
        time_limit: str = "terminal",
        fast_simulation: bool = True,
    ):
        self.time_limit = check_time_limit_mode(time_limit)
        # Imported here so the package imports without highway-env, and inside each Ray worker.
        if fast_simulation:
            from rllib_prefvec.envs.highway_speedups import FastIntersectionEnv as HighwayIntersectionEnv
        else:
            from highway_env.envs.intersection_env import IntersectionEnv as HighwayIntersectionEnv

        self._init_preference(preference, target_preference)
        self.config = merge_config(AUTHORS_CONFIG, config)
        self.render_mode = render_mode
        self.highway_env = HighwayIntersectionEnv(config=self.config, render_mode=render_mode)
        observation_config = self.config["observation"]
        shape = (observation_config["vehicles_count"] * len(observation_config["features"]),)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=shape, dtype=np.float32)
        self.action_space = gym.spaces.Discrete(len(self.config["action"]["target_speeds"]))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        # highway-env draws each scene from its own np_random: seed it from ours every episode, so
        # one seed fixes the whole sequence of episodes.
        observation, _ = self.highway_env.reset(seed=int(self.np_random.integers(2**31)), options=options)
        phi = np.zeros(len(self.feature_names), dtype=np.float32)
        return self._flatten(observation), {"phi": phi, "is_collision": False, "is_success": False}

    def step(self, action: int):
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}; expected an int in [0, {self.action_space.n - 1}]")
        observation, _, terminated, truncated, highway_info = self.highway_env.step(int(action))
        components = highway_info["rewards"]
        phi = np.array([float(components[name]) for name in REWARD_COMPONENTS], dtype=np.float32)
        crashed, arrived = bool(phi[0]), bool(phi[2])
        hit_limit = bool(truncated) and not terminated
        terminated, truncated = end_of_episode(bool(terminated), hit_limit, self.time_limit)
        info = {
            "phi": phi,
            "is_collision": crashed,
            # A crash on the arrival step counts as a crash, not a success.
            "is_success": arrived and not crashed,
            "speed": float(highway_info["speed"]),
            "time_limit": hit_limit,
        }
        return self._flatten(observation), self.scalar_reward(phi), terminated, truncated, info

    def _flatten(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation, dtype=np.float32).reshape(-1)

    def render(self):
        return self.highway_env.render()

    def close(self) -> None:
        self.highway_env.close()
