"""PrefVeCConfig.validate() rejects bad curricula before any worker starts, saying how to fix them."""

import warnings

import numpy as np
import pytest

from rllib_prefvec import PrefVeC, PrefVeCConfig
from tests.chain_env import COUNTER_ID


def gridworld(**curriculum):
    settings = {"budget_episodes": 600, **curriculum}
    return PrefVeCConfig().environment("prefvec/GridWorld-v0").curriculum(**settings)


def test_defaults_are_the_papers():
    config = gridworld()
    assert (config.lr, config.gamma, config.train_batch_size) == (1e-3, 0.99, 128)
    assert (config.rho, config.max_tasks, config.priority, config.curriculum_mode) == (0.1, 6, "weighted", "dynamic")
    assert config.updates_per_episode == 10 and config.replay_buffer_config["capacity"] == 500_000
    assert config.target_network_update_freq == 10 and config.psi_hiddens == [64, 32]
    assert config.exploration_epsilon == (0.5, 0.01, 0.4)
    assert config.algo_class is PrefVeC


def test_a_valid_config_resolves_w_T_from_the_env_and_allocates_the_heads():
    config = gridworld()
    config.validate()
    np.testing.assert_array_equal(config.resolved_target_preference(), [-1000.0, 1.0])
    model = config.model_config
    assert model["num_tasks"] == 6 and model["initial_preferences"] == [[0.0, 1.0]]
    static = gridworld(mode="static", preferences=[[0, 1], [-50, 1], [-1000, 1]])
    static.validate()
    assert static.model_config["num_tasks"] == 3
    assert gridworld(mode="none").model_config["initial_preferences"] == [[-1000.0, 1.0]]


@pytest.mark.parametrize(
    "curriculum, message",
    [
        ({"target_preference": [-1000.0, 1.0, 1.0]}, r"one weight per reward feature \('collision', 'goal'\)"),
        ({"target_preference": [float("nan"), 1.0]}, "target_preference must be finite"),
        ({"target_preference": [float("inf"), 1.0]}, "target_preference must be finite"),
        ({"target_preference": [0.0, 0.0]}, "must not be all zeros"),
        ({"mode": "static"}, r"needs curriculum\(preferences="),
        ({"mode": "static", "preferences": [[0, 1], [-50, 1]]}, r"must end at w_T = \[-1000.0, 1.0\]"),
        ({"mode": "static", "preferences": [[0, 1, 0], [-1000, 1]]}, "static preference 0 must have 2 weights"),
        ({"mode": "static", "preferences": [[np.nan, 1], [-1000, 1]]}, "static preference 0 must be finite"),
        ({"rho": 0.0}, r"rho=...\) must be in \(0, 1\]"),
        ({"rho": 1.5}, r"rho=...\) must be in \(0, 1\]"),
        ({"rho": float("nan")}, r"rho=...\) must be in \(0, 1\]"),
        ({"max_tasks": 0}, "max_tasks=...\\) must be an integer >= 1"),
        ({"priority": "absolute"}, "priority=...\\) must be one of"),
        ({"mode": "curriculum"}, "mode=...\\) must be one of"),
        ({"budget_episodes": None}, "budget_episodes=...\\) must be a positive integer"),
        ({"budget_episodes": 3}, "must give each of the 6 tasks an episode"),
    ],
)
def test_bad_curricula_are_rejected_with_a_fix(curriculum, message):
    with pytest.raises(ValueError, match=message):
        gridworld(**curriculum).validate()


def test_n_step_other_than_one_is_rejected():
    with pytest.raises(ValueError, match="n_step must be 1"):
        gridworld().training(n_step=3).validate()


def test_sigmoid_output_warns_when_the_env_does_not_bound_the_features():
    config = (PrefVeCConfig().environment(COUNTER_ID).curriculum(mode="none", budget_episodes=10))
    with pytest.warns(UserWarning, match="psi_output_activation='linear'"):
        config.validate()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        config.training(psi_output_activation="linear").validate()
        gridworld().validate()  # GridWorld promises its features sum to at most 1


def test_sigmoid_suits_merge_but_not_intersections_accumulating_speed_feature(tmp_path, monkeypatch):
    monkeypatch.setenv("PREFVEC_SUMO_CACHE", str(tmp_path))
    intersection = PrefVeCConfig().environment("prefvec/Intersection-v0").curriculum(budget_episodes=10)
    with pytest.warns(UserWarning, match="psi_output_activation='linear'"):
        intersection.validate()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        PrefVeCConfig().environment("prefvec/Merge-v0").curriculum(budget_episodes=10).validate()


def test_an_env_without_the_contract_is_rejected():
    with pytest.raises(ValueError, match="lacks \\['feature_names', 'target_preference'\\]"):
        PrefVeCConfig().environment("CartPole-v1").curriculum(budget_episodes=10).validate()


def test_a_replay_buffer_class_survives_the_dict_round_trip_of_tune():
    from rllib_prefvec.columnar_replay_buffer import ColumnarPrioritizedEpisodeReplayBuffer

    config = gridworld().training(replay_buffer_config={"type": ColumnarPrioritizedEpisodeReplayBuffer, "capacity": 10})
    assert config.replay_buffer_config["type"] == "rllib_prefvec.columnar_replay_buffer.ColumnarPrioritizedEpisodeReplayBuffer"
    again = PrefVeCConfig.from_dict(config.to_dict())
    assert isinstance(again.replay_buffer_config["type"], str)
