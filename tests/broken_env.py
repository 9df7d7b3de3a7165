"""A deliberately broken env for the fail-loudly tests: it raises on its third step."""

import gymnasium as gym
import numpy as np

BROKEN_ID = "prefvec-test/Broken-v0"
BROKEN_MESSAGE = "deliberately broken env: step 3 raises"


class BrokenEnv(gym.Env):
    observation_space = gym.spaces.Box(0.0, 1.0, shape=(4,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._steps = 0
        return np.zeros(4, dtype=np.float32), {"phi": np.zeros(1, dtype=np.float32)}

    def step(self, action):
        self._steps += 1
        if self._steps >= 3:
            raise RuntimeError(BROKEN_MESSAGE)
        return np.zeros(4, dtype=np.float32), 0.0, False, False, {"phi": np.zeros(1, dtype=np.float32)}


if BROKEN_ID not in gym.registry:
    gym.register(id=BROKEN_ID, entry_point=BrokenEnv)
