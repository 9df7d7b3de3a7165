"""Baseline configs keep the paper's settings and the replay ratio they claim."""

import pytest
from ray.rllib.algorithms.dqn.dqn import calculate_rr_weights

import numpy as np

from baselines.rllib_baselines import PAPER_BATCH_SIZE, ROLLOUT_FRAGMENT_LENGTH, dqn_config, ppo_config, sac_config
from rllib_prefvec.harness import TrialSettings
from rllib_prefvec.registry import ENVS


@pytest.mark.parametrize("num_env_runners", [0, 1, 2, 4])
def test_dqn_does_ten_updates_per_full_length_gridworld_episode(num_env_runners):
    settings = TrialSettings(env=ENVS["gridworld"], episodes=10, num_env_runners=num_env_runners)
    config = dqn_config(settings).env_runners(num_env_runners=num_env_runners)
    store_rounds, updates = calculate_rr_weights(config)  # RLlib's own schedule
    env_steps = store_rounds * ROLLOUT_FRAGMENT_LENGTH * max(num_env_runners, 1)
    assert updates / env_steps == pytest.approx(10 / 20)  # 20 = GridWorld's time limit


def test_dqn_uses_the_paper_network_and_optimiser_settings():
    config = dqn_config(TrialSettings(env=ENVS["gridworld"], episodes=10))
    assert (config.lr, config.gamma, config.train_batch_size) == (1e-3, 0.99, PAPER_BATCH_SIZE)
    assert config.model_config["fcnet_hiddens"] == [64, 32] and config.model_config["head_fcnet_hiddens"] == []
    assert config.replay_buffer_config["capacity"] == 500_000 and not config.dueling


@pytest.mark.parametrize("env_name", sorted(ENVS))
def test_registry_facts_match_the_real_envs(env_name, tmp_path, monkeypatch):
    import gymnasium as gym

    import rllib_prefvec  # noqa: F401  (registers the envs)
    from rllib_prefvec.envs import gridworld, intersection, merge

    monkeypatch.setenv("PREFVEC_SUMO_CACHE", str(tmp_path))
    entry = ENVS[env_name]
    env = gym.make(entry.gym_id)
    try:
        assert env.action_space.n == entry.num_actions
        time_limit = {"gridworld": gridworld.MAX_EPISODE_STEPS, "intersection": intersection.MAX_EPISODE_STEPS,
                      "merge": merge.MAX_EPISODE_STEPS}[env_name]
        assert entry.max_episode_steps == time_limit
        assert len(entry.static_curriculum[-1]) == len(env.unwrapped.feature_names)
        assert list(entry.static_curriculum[-1]) == list(env.unwrapped.target_preference)
    finally:
        env.close()


@pytest.mark.parametrize("num_actions", [3, 5])
def test_sac_target_entropy_is_a_reachable_discrete_entropy(num_actions):
    config = sac_config(TrialSettings(env=ENVS["gridworld" if num_actions == 5 else "merge"], episodes=10))
    assert config.target_entropy == pytest.approx(0.89 * np.log(num_actions))
    assert 0.0 < config.target_entropy < np.log(num_actions)  # RLlib's "auto" would give -1


def test_ppo_and_sac_use_the_paper_network():
    for build in (ppo_config, sac_config):
        config = build(TrialSettings(env=ENVS["gridworld"], episodes=10))
        assert config.model_config["fcnet_hiddens"] == [64, 32]
        assert config.gamma == 0.99
