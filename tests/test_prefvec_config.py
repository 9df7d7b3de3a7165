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
    assert config.psi_hiddens == [64, 32]
    assert config.exploration_epsilon == (0.5, 0.01, 0.4)
    assert config.algo_class is PrefVeC


def test_defaults_follow_the_published_code_where_the_paper_is_silent_or_differs():
    config = gridworld()
    # run_trainer.py --update_target_after 100 (the paper's text says 10), --mem_alpha/--mem_beta
    assert config.target_network_update_freq == 100
    assert (config.replay_buffer_config["alpha"], config.replay_buffer_config["beta"]) == (0.9, 0.6)
    # utils/helper_functions.py limit_gradients; utils/utils.py select_optimizer (amsgrad)
    assert (config.grad_clip, config.grad_clip_by, config.adam_amsgrad) == (1.0, "value", True)
    # model_prefvec/model.py FastRLWrapper.calculate_loss_tderror: squared error summed over the batch
    assert (config.td_loss, config.loss_reduction) == ("squared", "sum")
    # utils/memory.py PrioritizedReplayBuffer: (|e| + 0.01)^alpha, IS weights / the batch's max
    assert (config.priority_epsilon, config.is_weight_normalization) == (0.01, "batch_max")
    # model_prefvec/model.py PrefVeC: one MLP per task and feature
    assert config.psi_network == "per_feature"
    # utils/wrapper.py apply_batch_update: a fresh buffer must hold > 1,280, then catch up
    assert config.learning_starts_per_task and config.catch_up_updates
    assert config.num_steps_sampled_before_learning_starts == 1280
    # calculate_min_changes on 50,000 prioritized samples; preferences.py set_new_value
    assert (config.curriculum_rule, config.curriculum_num_states, config.curriculum_state_sampling) == (
        "published", 50_000, "prioritized")
    assert config.after_target == "repeat"
    assert config.truncation_is_terminal is False  # the env's time limit is terminal itself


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
        ({"priority_combine": "max"}, "priority_combine=...\\) must be one of"),
        ({"mode": "curriculum"}, "mode=...\\) must be one of"),
        ({"budget_episodes": None}, "budget_episodes=...\\) must be a positive integer"),
        ({"budget_episodes": 3}, "must give each of the 6 tasks an episode"),
        ({"rule": "fraction"}, r"rule=...\) must be one of \('published', 'rho_fraction'\)"),
        ({"gap": "arrival"}, r"gap=...\) must be one of \('all_features', 'first_two_features'\)"),
        ({"after_target": "continue"}, r"after_target=...\) must be one of"),
        ({"state_sampling": "random"}, r"state_sampling=...\) must be one of"),
    ],
)
def test_bad_curricula_are_rejected_with_a_fix(curriculum, message):
    with pytest.raises(ValueError, match=message):
        gridworld(**curriculum).validate()


@pytest.mark.parametrize(
    "training, message",
    [
        ({"psi_network": "dueling"}, r"psi_network=...\) must be one of \('per_feature', 'shared'\)"),
        ({"loss_reduction": "median"}, r"loss_reduction=...\) must be one of"),
        ({"td_loss": "l1"}, r"td_loss=...\) must be one of"),
        ({"is_weight_normalization": "none"}, r"is_weight_normalization=...\) must be one of"),
        ({"priority_epsilon": -0.1}, r"priority_epsilon=...\) must be a number >= 0"),
        ({"adam_fused": "false"}, r"adam_fused=...\) must be True or False; got 'false'"),
        ({"adam_amsgrad": 0}, r"adam_amsgrad=...\) must be True or False; got 0"),
        ({"learning_starts_per_task": None}, r"learning_starts_per_task=...\) must be True or False"),
    ],
)
def test_bad_training_settings_are_rejected_with_a_fix(training, message):
    with pytest.raises(ValueError, match=message):
        gridworld().training(**training).validate()


@pytest.mark.parametrize("training, message", [
    ({"psi_architecture": "transformer"}, r"psi_architecture=...\) must be one of \('auto', 'mlp', 'ego_attention'\)"),
    ({"psi_ego_attention": {"heads": 4}}, r"psi_ego_attention=...\) has unknown keys \['heads'\]"),
])
def test_bad_network_settings_are_rejected_with_a_fix(training, message):
    with pytest.raises(ValueError, match=message):
        gridworld().training(**training).validate()


def test_more_than_one_learner_is_refused_saying_why():
    gridworld().learners(num_learners=1).validate()
    with pytest.raises(ValueError, match=r"num_learners=2: PrefVeC trains on one learner .* DDP would average"):
        gridworld().learners(num_learners=2).validate()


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
    from rllib_prefvec.algorithm.columnar_replay_buffer import ColumnarPrioritizedEpisodeReplayBuffer

    config = gridworld().training(replay_buffer_config={"type": ColumnarPrioritizedEpisodeReplayBuffer, "capacity": 10})
    assert config.replay_buffer_config["type"] == "rllib_prefvec.algorithm.columnar_replay_buffer.ColumnarPrioritizedEpisodeReplayBuffer"
    again = PrefVeCConfig.from_dict(config.to_dict())
    assert isinstance(again.replay_buffer_config["type"], str)


def test_the_psi_network_follows_the_env_unless_set():
    # Intersection says the paper's network on it is the ego-attention one; GridWorld says nothing.
    def config(env):
        return PrefVeCConfig().environment(env).curriculum(budget_episodes=10).training(psi_output_activation="linear")

    intersection = config("prefvec/Intersection-v0")
    intersection.validate()
    assert intersection.model_config["architecture"] == "ego_attention"
    gridworld = config("prefvec/GridWorld-v0")
    gridworld.validate()
    assert gridworld.model_config["architecture"] == "mlp"
    chosen = config("prefvec/Intersection-v0").training(psi_architecture="mlp")
    chosen.validate()
    assert chosen.model_config["architecture"] == "mlp"
