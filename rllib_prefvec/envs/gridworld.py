"""The paper's GridWorld (§VII-A): reach the goal along the safe path.

A 10×10 grid whose rows 0–6 are unsafe; rows 7–9 hold one of two maps, drawn uniformly per
episode. Entering an unsafe cell or leaving the grid is a collision, reaching the goal a success;
both end the episode. After 20 steps the time limit ends it too: as a terminal step by default (the
paper's runs), or as a truncation with ``time_limit="truncate"`` (``rllib_prefvec.envs.time_limit``).
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from rllib_prefvec.envs.preference import PreferenceMixin
from rllib_prefvec.envs.time_limit import check_time_limit_mode, end_of_episode

SIZE = 10
MAX_EPISODE_STEPS = 20

# Rows 7–9 of each map; '#' safe path, 'A' the authors' start cell (also path), 'G' goal,
# '.' unsafe. Rows 0–6 are unsafe in both maps.
MAPS: tuple[tuple[str, str, str], ...] = (
    ("..G###....", ".....###..", "......#A#."),
    ("..G####...", "......##..", "......##A."),
)
FIRST_MAP_ROW = SIZE - 3

# Planes of the (row, column, plane) observation.
AGENT_PLANE, PATH_PLANE, GOAL_PLANE = 0, 1, 2

# Actions: (row step, column step).
UP, LEFT, DOWN, RIGHT, STAY = 0, 1, 2, 3, 4
MOVES = {UP: (-1, 0), LEFT: (0, -1), DOWN: (1, 0), RIGHT: (0, 1), STAY: (0, 0)}

COLLISION_PHI = np.array([1.0, 0.0], dtype=np.float32)
GOAL_PHI = np.array([0.0, 1.0], dtype=np.float32)
NO_PHI = np.zeros(2, dtype=np.float32)


def _parse_map(rows: tuple[str, str, str]) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    """Return (safe-path mask, goal cell, 'A' start cell) of one map."""
    path = np.zeros((SIZE, SIZE), dtype=bool)
    goal = start = None
    for offset, line in enumerate(rows):
        row = FIRST_MAP_ROW + offset
        for column, char in enumerate(line):
            if char in "#A":
                path[row, column] = True
            if char == "A":
                start = (row, column)
            if char == "G":
                goal = (row, column)
    assert goal is not None and start is not None
    return path, goal, start


class GridWorldEnv(PreferenceMixin, gym.Env):
    """GridWorld with reward features ``phi = [collision, goal]`` and ``w_T = [-1000, 1]``.

    Observation: one-hot planes [agent, path, goal] of shape (10, 10, 3), indexed
    [row, column, plane] with row 0 at the top, flattened in C order to (300,).
    Actions: 0 up, 1 left, 2 down, 3 right, 4 stay.

    Args:
        preference: the preference vector ``w`` of the scalar reward; defaults to ``w_T``.
        target_preference: this env's ``w_T`` instead of the class's (same length); ``preference``
            defaults to it.
        authors_start_probability: probability of starting on the map's 'A' cell; otherwise the
            start is a uniform path cell at Manhattan distance >= 2 from the goal (the authors').
        time_limit: what the 20-step limit does: ``"terminal"`` (paper) or ``"truncate"``.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}
    feature_names = ("collision", "goal")
    target_preference = np.array([-1000.0, 1.0])
    # Both features fire at most once, on the terminal step, so psi stays in [0, 1] (sigmoid is valid).
    feature_max_discounted_sum = (1.0, 1.0)

    def __init__(
        self,
        preference: Sequence[float] | None = None,
        target_preference: Sequence[float] | None = None,
        authors_start_probability: float = 0.5,
        render_mode: str | None = None,
        time_limit: str = "terminal",
    ):
        if not 0.0 <= authors_start_probability <= 1.0:
            raise ValueError(
                f"authors_start_probability must be in [0, 1]; got {authors_start_probability}"
            )
        self._init_preference(preference, target_preference)
        self.authors_start_probability = authors_start_probability
        self.time_limit = check_time_limit_mode(time_limit)
        self._steps = 0
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(SIZE * SIZE * 3,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(len(MOVES))
        self._maps = [_parse_map(rows) for rows in MAPS]
        self._map_index = 0
        self._agent: tuple[int, int] | None = None

    @property
    def map_index(self) -> int:
        """Index into ``MAPS`` of the current episode's map."""
        return self._map_index

    @property
    def agent_cell(self) -> tuple[int, int] | None:
        """(row, column) of the agent, or None once it has left the grid."""
        return self._agent

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode; ``options`` may fix ``"map_index"`` and ``"start_cell"`` (row, column)."""
        super().reset(seed=seed)
        options = options or {}
        self._map_index = int(self.np_random.integers(len(self._maps)))
        if "map_index" in options:
            if options["map_index"] not in range(len(self._maps)):
                raise ValueError(f"map_index must be 0 or 1; got {options['map_index']!r}")
            self._map_index = int(options["map_index"])
        path, goal, authors_start = self._maps[self._map_index]
        if "start_cell" in options:
            row, column = (int(x) for x in options["start_cell"])
            if not (0 <= row < SIZE and 0 <= column < SIZE and path[row, column]):
                raise ValueError(f"start_cell must be a path cell of map {self._map_index}; got {(row, column)}")
            self._agent = (row, column)
        elif self.np_random.random() < self.authors_start_probability:
            self._agent = authors_start
        else:
            candidates = [
                (int(r), int(c))
                for r, c in zip(*np.nonzero(path))
                if abs(r - goal[0]) + abs(c - goal[1]) >= 2
            ]
            self._agent = candidates[int(self.np_random.integers(len(candidates)))]
        self._steps = 0
        return self._observation(), self._info(NO_PHI, collision=False, success=False)

    def step(self, action: int):
        if self._agent is None:
            raise RuntimeError("GridWorldEnv.step() called before reset()")
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}; expected an int in [0, {len(MOVES) - 1}]")
        path, goal, _ = self._maps[self._map_index]
        d_row, d_column = MOVES[int(action)]
        row, column = self._agent[0] + d_row, self._agent[1] + d_column
        on_grid = 0 <= row < SIZE and 0 <= column < SIZE
        self._agent = (row, column) if on_grid else None

        success = on_grid and (row, column) == goal
        collision = not success and not (on_grid and path[row, column])
        phi = COLLISION_PHI if collision else GOAL_PHI if success else NO_PHI
        self._steps += 1
        hit_limit = self._steps >= MAX_EPISODE_STEPS and not (collision or success)
        terminated, truncated = end_of_episode(collision or success, hit_limit, self.time_limit)
        info = {**self._info(phi, collision=collision, success=success), "time_limit": hit_limit}
        return self._observation(), self.scalar_reward(phi), terminated, truncated, info

    def _observation(self) -> np.ndarray:
        path, goal, _ = self._maps[self._map_index]
        planes = np.zeros((SIZE, SIZE, 3), dtype=np.float32)
        planes[:, :, PATH_PLANE] = path
        planes[goal[0], goal[1], GOAL_PLANE] = 1.0
        if self._agent is not None:
            planes[self._agent[0], self._agent[1], AGENT_PLANE] = 1.0
        return planes.reshape(-1)

    @staticmethod
    def _info(phi: np.ndarray, *, collision: bool, success: bool) -> dict[str, Any]:
        return {"phi": phi.copy(), "is_collision": collision, "is_success": success}

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        path, goal, _ = self._maps[self._map_index]
        lines = []
        for row in range(SIZE):
            chars = []
            for column in range(SIZE):
                if (row, column) == self._agent:
                    chars.append("@")
                elif (row, column) == goal:
                    chars.append("G")
                else:
                    chars.append("#" if path[row, column] else ".")
            lines.append("".join(chars))
        return "\n".join(lines)
