"""An example of your own env: a two-lane ledge with gaps, the goal at its far end.

A small env with the paper's imbalance: a reward ``-1000·fall + 1·goal``, where a random agent
falls far more often than it arrives, and the way to the goal passes cells where one of the two
moves forward is a fall. It keeps the env contract of docs/own-env.md and is what that page walks
through:

    prefvec train --env rllib_prefvec.examples.ledge:LedgeEnv --algo prefvec_d --episodes 1500

The ledge has two lanes (0 and 1) and cells ``0 .. length``; the goal is cell ``length``. Every
odd cell has a gap in one lane, alternating: cell 1 in lane 1, cell 3 in lane 0, cell 5 in lane 1,
and so on; even cells have none. So the way from cell 0 is: forward in the lane without the next
gap, change lanes on an even cell, forward again. Actions: 0 forward, 1 back (the wall at cell 0
stops it), 2 stay, 3 left (to lane 0), 4 right (to lane 1). Stepping into a gap, or left from lane
0 / right from lane 1 (off the ledge), is a fall. Each episode starts on a random cell before the
goal, in a lane without a gap. Observation: the one-hot cell, then the one-hot lane. The episode
ends at the goal, at a fall, or after ``max_episode_steps`` steps.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np

from rllib_prefvec.envs.preference import PreferenceMixin
from rllib_prefvec.envs.time_limit import check_time_limit_mode, end_of_episode

FORWARD, BACK, STAY, LEFT, RIGHT = range(5)


class LedgeEnv(PreferenceMixin, gym.Env):
    """A two-lane ledge of ``length`` cells with gaps, w_T = [-1000, 1] (fall, goal).

    Args:
        length: cells from the start of the ledge to the goal.
        preference: the preference ``w`` of the scalar reward ``phi · w``; defaults to ``w_T``.
        time_limit: ``"terminal"`` (the paper's convention) or ``"truncate"``.
        target_preference: this env's ``w_T`` instead of the class's.
    """

    # The contract: reward features, w_T, and what bounds each feature's discounted sum.
    feature_names = ("collision", "goal")
    target_preference = np.array([-1000.0, 1.0])
    feature_max_discounted_sum = (1.0, 1.0)  # each fires at most once, on the last step: ψ in [0, 1]
    # For PrefVeC_S: the static curriculum, ending at w_T.
    static_curriculum = ((0.0, 1.0), (-2.0, 1.0), (-50.0, 1.0), (-1000.0, 1.0))
    max_episode_steps = 12

    def __init__(self, length: int = 6, preference: Sequence[float] | None = None, time_limit: str = "terminal",
                 target_preference: Sequence[float] | None = None):
        if not 1 <= int(length) <= 8:  # from cell 0 in lane 1, length 9 takes 13 steps: past the time limit
            raise ValueError(f"length must be in [1, 8] for the {self.max_episode_steps}-step time limit; got {length}")
        self.length = int(length)
        self.time_limit = check_time_limit_mode(time_limit)
        self._init_preference(preference, target_preference)
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(self.length + 3,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(5)

    def gap_lane(self, cell: int) -> int | None:
        """The lane with a gap at ``cell``: 1 at cell 1, 0 at cell 3, 1 at cell 5, ...; None elsewhere."""
        if cell % 2 == 0 or cell >= self.length:
            return None
        return 1 if (cell // 2) % 2 == 0 else 0

    def _observation(self) -> np.ndarray:
        observation = np.zeros(self.length + 3, dtype=np.float32)
        observation[self.cell] = 1.0
        observation[self.length + 1 + self.lane] = 1.0
        return observation

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.cell = int(self.np_random.integers(self.length))
        gap = self.gap_lane(self.cell)
        self.lane = int(self.np_random.integers(2)) if gap is None else 1 - gap
        self.steps = 0
        # The reset info carries zero features: no transition has happened yet.
        return self._observation(), {"phi": np.zeros(2, dtype=np.float32), "is_collision": False, "is_success": False}

    def step(self, action: int):
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}; expected an int in [0, 4]")
        self.steps += 1
        fell = (action == LEFT and self.lane == 0) or (action == RIGHT and self.lane == 1)  # off the ledge
        if action == FORWARD:
            self.cell += 1
        elif action == BACK:
            self.cell = max(self.cell - 1, 0)
        elif action in (LEFT, RIGHT):
            self.lane = 0 if action == LEFT else 1
        fell = fell or self.gap_lane(self.cell) == self.lane
        arrived = not fell and self.cell == self.length
        # phi is the features of the transition that just happened, in the info of this step.
        phi = np.array([float(fell), float(arrived)], dtype=np.float32)
        terminated, truncated = end_of_episode(fell or arrived, self.steps >= self.max_episode_steps, self.time_limit)
        info = {"phi": phi, "is_collision": bool(fell), "is_success": bool(arrived)}
        return self._observation(), self.scalar_reward(phi), terminated, truncated, info


def greedy_outcomes(act: Callable[[np.ndarray], int], episodes: int = 50, first_seed: int = 1000) -> tuple[int, int]:
    """(successes, falls) of ``act(observation) -> action`` over ``episodes`` ledge episodes seeded from ``first_seed``."""
    env, successes, falls = LedgeEnv(), 0, 0
    for episode in range(episodes):
        observation, _ = env.reset(seed=first_seed + episode)
        while True:
            observation, _, terminated, truncated, info = env.step(act(observation))
            if terminated or truncated:
                successes += info["is_success"]
                falls += info["is_collision"]
                break
    return successes, falls
