"""Baseline configs keep the paper's settings and the replay ratio they claim."""

import pytest
from ray.rllib.algorithms.dqn.dqn import calculate_rr_weights

from baselines.rllib_baselines import PAPER_BATCH_SIZE, ROLLOUT_FRAGMENT_LENGTH, dqn_config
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
