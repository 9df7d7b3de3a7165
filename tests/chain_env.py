"""Tiny envs with known answers, following the env contract of docs/design.md.

ChainEnv: states 0..3 in a row, one-hot observations, actions 0 left / 1 right. Left from state 0
is a collision (phi = [1, 0]), right from state 3 reaches the goal (phi = [0, 1]); both end the
episode. Starts are uniform so that every state is visited. Its successor features are known in
closed form (the tests solve psi = (I - gamma P_pi)^-1 Phi themselves).

OneStepEnv: a bandit whose every episode is one step long (action 0 collides, action 1 reaches the
goal), like an untrained GridWorld agent that walks off the path at once.

TradeOffEnv: a one-step bandit whose goal costs a collision (action 0: phi = [1, 1]; action 1:
phi = [0, 0]). Under w = [w_c, 1] action 0 is greedy while w_c > -1, so the dynamic rule's step from
[0, 1] is exactly -1.

CounterEnv: the observation is the step index t; the step out of state t emits phi = [t, 0] so a
transition's phi can be told apart from its neighbours' (the alignment test).
"""

import gymnasium as gym
import numpy as np

NUM_STATES = 4
LEFT, RIGHT = 0, 1
CHAIN_ID = "prefvec-test/Chain-v0"
COUNTER_ID = "prefvec-test/Counter-v0"
ONE_STEP_ID = "prefvec-test/OneStep-v0"
TRADE_OFF_ID = "prefvec-test/TradeOff-v0"


class ChainEnv(gym.Env):
    feature_names = ("collision", "goal")
    target_preference = np.array([-1.0, 1.0])
    feature_max_discounted_sum = (1.0, 1.0)
    observation_space = gym.spaces.Box(0.0, 1.0, shape=(NUM_STATES,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, preference=None):
        self.preference = np.asarray(self.target_preference if preference is None else preference, dtype=np.float64)

    def _obs(self):
        obs = np.zeros(NUM_STATES, dtype=np.float32)
        obs[self.state] = 1.0
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = int(self.np_random.integers(NUM_STATES))
        return self._obs(), {"phi": np.zeros(2, np.float32), "is_collision": False, "is_success": False}

    def step(self, action):
        phi = np.zeros(2, np.float32)
        collision = action == LEFT and self.state == 0
        success = action == RIGHT and self.state == NUM_STATES - 1
        if collision:
            phi[0] = 1.0
        elif success:
            phi[1] = 1.0
        else:
            self.state += 1 if action == RIGHT else -1
        info = {"phi": phi, "is_collision": bool(collision), "is_success": bool(success)}
        return self._obs(), float(phi @ self.preference), bool(collision or success), False, info


class OneStepEnv(gym.Env):
    feature_names = ("collision", "goal")
    target_preference = np.array([-1000.0, 1.0])
    feature_max_discounted_sum = (1.0, 1.0)
    observation_space = gym.spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.ones(1, np.float32), {"phi": np.zeros(2, np.float32), "is_collision": False, "is_success": False}

    def step(self, action):
        collision = action == LEFT
        phi = np.array([1.0, 0.0] if collision else [0.0, 1.0], np.float32)
        info = {"phi": phi, "is_collision": bool(collision), "is_success": not collision}
        return np.ones(1, np.float32), float(phi @ self.target_preference), True, False, info


class TradeOffEnv(OneStepEnv):
    target_preference = np.array([-5.0, 1.0])

    def step(self, action):
        risky = action == 0
        phi = np.array([1.0, 1.0] if risky else [0.0, 0.0], np.float32)
        info = {"phi": phi, "is_collision": bool(risky), "is_success": False}
        return np.ones(1, np.float32), float(phi @ self.target_preference), True, False, info


class CounterEnv(gym.Env):
    feature_names = ("step", "unused")
    target_preference = np.array([1.0, -1.0])
    feature_max_discounted_sum = None
    observation_space = gym.spaces.Box(0.0, 100.0, shape=(1,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0], np.float32), {"phi": np.array([-1.0, 0.0], np.float32)}

    def step(self, action):
        phi = np.array([float(self.t), 0.0], np.float32)  # emitted by the step out of state t
        self.t += 1
        return np.array([float(self.t)], np.float32), float(phi[0]), False, self.t >= 7, {"phi": phi}


for env_id, entry_point, steps in [(CHAIN_ID, ChainEnv, 20), (COUNTER_ID, CounterEnv, None), (ONE_STEP_ID, OneStepEnv, None),
                                    (TRADE_OFF_ID, TradeOffEnv, None)]:
    if env_id not in gym.registry:
        gym.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)


def chain_successor_features(gamma: float) -> np.ndarray:
    """Analytic psi(s, a) of the always-right policy on ChainEnv, shape (states, actions, 2).

    Solves the Bellman equations psi(s, a) = phi(s, a) + gamma * psi(s', pi(s')) over
    state-action pairs as a linear system: psi = (I - gamma P_pi)^-1 Phi.
    """
    pairs = [(s, a) for s in range(NUM_STATES) for a in (LEFT, RIGHT)]
    index = {pair: i for i, pair in enumerate(pairs)}
    transition = np.zeros((len(pairs), len(pairs)))
    features = np.zeros((len(pairs), 2))
    for (s, a), i in index.items():
        if a == LEFT and s == 0:
            features[i] = [1.0, 0.0]
        elif a == RIGHT and s == NUM_STATES - 1:
            features[i] = [0.0, 1.0]
        else:
            next_state = s + 1 if a == RIGHT else s - 1
            transition[i, index[(next_state, RIGHT)]] = 1.0
    psi = np.linalg.solve(np.eye(len(pairs)) - gamma * transition, features)
    return psi.reshape(NUM_STATES, 2, 2)
