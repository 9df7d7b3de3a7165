"""Episodes recorded from the test envs exactly as an env runner records them."""

import gymnasium as gym
import numpy as np
from ray.rllib.env.single_agent_episode import SingleAgentEpisode
from ray.rllib.utils.replay_buffers.prioritized_episode_buffer import PrioritizedEpisodeReplayBuffer

from tests.chain_env import CHAIN_ID, CounterEnv


def counter_episode(length: int) -> SingleAgentEpisode:
    """An episode recorded from CounterEnv exactly as an env runner records it."""
    env = CounterEnv()
    obs, info = env.reset(seed=0)
    episode = SingleAgentEpisode(observation_space=env.observation_space, action_space=env.action_space)
    episode.add_env_reset(observation=obs, infos=info)
    for _ in range(length):
        obs, reward, terminated, truncated, info = env.step(0)
        episode.add_env_step(observation=obs, action=0, reward=reward, infos=info, terminated=terminated,
                             truncated=truncated)
    return episode


def random_chain_episodes(n=40, seed=0):
    env = gym.make(CHAIN_ID)
    rng = np.random.default_rng(seed)
    episodes = []
    for i in range(n):
        obs, info = env.reset(seed=seed + i)
        episode = SingleAgentEpisode(observation_space=env.observation_space, action_space=env.action_space)
        episode.add_env_reset(observation=obs, infos=info)
        done = False
        while not done:
            action = int(rng.integers(2))
            obs, reward, terminated, truncated, info = env.step(action)
            episode.add_env_step(observation=obs, action=action, reward=reward, infos=info,
                                 terminated=terminated, truncated=truncated)
            done = terminated or truncated
        episodes.append(episode)
    buffer = PrioritizedEpisodeReplayBuffer(capacity=1000)
    buffer.add(episodes)
    return buffer
