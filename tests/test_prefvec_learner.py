"""PrefVeC's learner: phi alignment through RLlib's replay buffer, frozen heads, task switches."""

import gymnasium as gym
import numpy as np
import torch
from ray.rllib.connectors.learner.add_next_observations_from_episodes_to_train_batch import (
    AddNextObservationsFromEpisodesToTrainBatch,
)
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.env.single_agent_episode import SingleAgentEpisode
from ray.rllib.utils.replay_buffers.prioritized_episode_buffer import PrioritizedEpisodeReplayBuffer

from rllib_prefvec import PrefVeCConfig
from rllib_prefvec.constants import PHI
from rllib_prefvec.prefvec_learner import AddPhiFromEpisodesToTrainBatch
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


def test_phi_of_a_replayed_transition_is_the_info_of_the_step_out_of_s_t():
    buffer = PrioritizedEpisodeReplayBuffer(capacity=100)
    buffer.add([counter_episode(7)])
    sampled = buffer.sample(num_items=64, n_step=1, include_infos=True)
    batch = {}
    for connector in (AddNextObservationsFromEpisodesToTrainBatch(), AddPhiFromEpisodesToTrainBatch()):
        batch = connector(rl_module=None, batch=batch, episodes=sampled, explore=False, shared_data={})
    observations = np.array([episode.get_observations(0)[0] for episode in sampled])
    phis = np.concatenate([np.stack(items) for items in batch[PHI].values()])
    next_obs = np.concatenate([np.stack(items) for items in batch[Columns.NEXT_OBS].values()])
    # s_t = t; the step out of s_t emitted phi = [t, 0] and led to s_{t+1} = t + 1.
    np.testing.assert_array_equal(phis[:, 0], observations)
    np.testing.assert_array_equal(next_obs[:, 0], observations + 1)
    assert -1.0 not in phis[:, 0]  # the reset info (phi = -1 here) never belongs to a transition


def build_learner(**curriculum):
    config = (
        PrefVeCConfig()
        .environment(CHAIN_ID)
        .curriculum(mode="static", preferences=[[0.0, 1.0], [-0.5, 1.0], [-1.0, 1.0]], budget_episodes=30, **curriculum)
        .training(train_batch_size=16)
    )
    config.validate()
    return config.build_learner(env=gym.make(CHAIN_ID))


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


def head_parameters(learner, head):
    net = learner.module[DEFAULT_MODULE_ID].unwrapped().psi_net
    return [p[head].detach().clone() for p in [*net.weights, *net.biases]]


def update(learner, buffer, steps):
    for _ in range(steps):
        learner.update(episodes=buffer.sample(num_items=16, n_step=1, include_infos=True),
                       timesteps={"num_env_steps_sampled_lifetime": 0})


def test_only_the_active_head_trains_and_finished_heads_stay_bit_identical():
    learner = build_learner()
    buffer = random_chain_episodes()
    untouched = head_parameters(learner, 2)
    before = head_parameters(learner, 0)
    update(learner, buffer, 20)
    after_task0 = head_parameters(learner, 0)
    assert any(not torch.equal(a, b) for a, b in zip(before, after_task0))  # head 0 learned
    assert all(torch.equal(a, b) for a, b in zip(untouched, head_parameters(learner, 2)))

    learner.switch_task(1, [-0.5, 1.0])
    assert all(torch.equal(a, b) for a, b in zip(after_task0, head_parameters(learner, 1)))  # copied
    update(learner, buffer, 30)
    assert all(torch.equal(a, b) for a, b in zip(after_task0, head_parameters(learner, 0)))  # frozen, bit for bit
    assert any(not torch.equal(a, b) for a, b in zip(after_task0, head_parameters(learner, 1)))


def test_without_clearing_the_optimizer_state_adam_would_move_the_finished_head():
    # The reason switch_task clears the optimizer state: Adam's momentum alone moves a head
    # whose gradient is exactly zero.
    learner = build_learner()
    buffer = random_chain_episodes()
    update(learner, buffer, 20)
    module = learner.module[DEFAULT_MODULE_ID].unwrapped()
    module.start_task(1, [-0.5, 1.0])  # the module switch alone, optimizer state kept
    frozen = head_parameters(learner, 0)
    update(learner, buffer, 5)
    assert any(not torch.equal(a, b) for a, b in zip(frozen, head_parameters(learner, 0)))


def test_switch_task_syncs_the_target_network_and_sets_the_preference():
    learner = build_learner()
    update(learner, random_chain_episodes(), 5)  # online drifts from target (sync every 10)
    learner.switch_task(1, [-0.5, 1.0])
    module = learner.module[DEFAULT_MODULE_ID].unwrapped()
    for online, target in module.get_target_network_pairs():
        for p, q in zip(online.parameters(), target.parameters()):
            assert torch.equal(p, q)
    assert learner.curriculum_state()["active_task"] == 1
    assert learner.curriculum_state()["preferences"][1] == [-0.5, 1.0]

