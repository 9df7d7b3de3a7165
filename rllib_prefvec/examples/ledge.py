"""An example of your own env: a narrow ledge, the goal at its far end, a fall on either side.

A small env with the paper's imbalance: a reward ``-1000·fall + 1·goal``, where a random agent
falls far more often than it arrives. It keeps the env contract of docs/own-env.md and is what
that page walks through:

    prefvec train --env rllib_prefvec.examples.ledge:LedgeEnv --algo prefvec_d --episodes 1500

Cells ``0 .. length`` along the ledge; the goal is cell ``length``. Each episode starts on a
random cell before the goal. Actions: 0 forward, 1 back (the wall at cell 0 stops it), 2 stay,
3 step left, 4 step right (both off the ledge: a fall). Observation: the one-hot cell. The episode
ends at the goal, at a fall, or after ``max_episode_steps`` steps.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from rllib_prefvec.envs.preference import PreferenceMixin
from rllib_prefvec.envs.time_limit import check_time_limit_mode, end_of_episode

FORWARD, BACK, STAY, LEFT, RIGHT = range(5)


class LedgeEnv(PreferenceMixin, gym.Env):
    """A ledge of ``length`` cells to walk, w_T = [-1000, 1] (fall, goal).

    Args:
        length: cells from the start of the ledge to the goal.
        preference: the preference ``w`` of the scalar reward ``phi · w``; defaults to ``w_T``.
        time_limit: ``"terminal"`` (the paper's convention) or ``"truncate"``.
    """

    # The contract: reward features, w_T, and what bounds each feature's discounted sum.
    feature_names = ("collision", "goal")
    target_preference = np.array([-1000.0, 1.0])
    feature_max_discounted_sum = (1.0, 1.0)  # each fires at most once, on the last step: ψ in [0, 1]
    # For PrefVeC_S: the static curriculum, ending at w_T.
    static_curriculum = ((0.0, 1.0), (-2.0, 1.0), (-50.0, 1.0), (-1000.0, 1.0))
    max_episode_steps = 12

    def __init__(self, length: int = 6, preference: Sequence[float] | None = None, time_limit: str = "terminal"):
        self.length = int(length)
        self.time_limit = check_time_limit_mode(time_limit)
        self._init_preference(preference)
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(self.length + 1,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(5)

    def _observation(self) -> np.ndarray:
        observation = np.zeros(self.length + 1, dtype=np.float32)
        observation[self.cell] = 1.0
        return observation

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.cell = int(self.np_random.integers(self.length))
        self.steps = 0
        # The reset info carries zero features: no transition has happened yet.
        return self._observation(), {"phi": np.zeros(2, dtype=np.float32), "is_collision": False, "is_success": False}

    def step(self, action: int):
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}; expected an int in [0, 4]")
        self.steps += 1
        fell = action in (LEFT, RIGHT)
        if action == FORWARD:
            self.cell += 1
        elif action == BACK:
            self.cell = max(self.cell - 1, 0)
        arrived = not fell and self.cell == self.length
        # phi is the features of the transition that just happened, in the info of this step.
        phi = np.array([float(fell), float(arrived)], dtype=np.float32)
        terminated, truncated = end_of_episode(fell or arrived, self.steps >= self.max_episode_steps, self.time_limit)
        info = {"phi": phi, "is_collision": bool(fell), "is_success": bool(arrived)}
        return self._observation(), self.scalar_reward(phi), terminated, truncated, info
