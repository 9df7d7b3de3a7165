"""RLlib DQN and SAC with columnar train batches: the batch their own learner connectors would build."""

import gymnasium as gym
import numpy as np
import pytest
from ray.rllib.algorithms.dqn import DQNConfig
from ray.rllib.algorithms.sac import SACConfig
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns

from baselines.columnar_replay import ColumnarReplayDQN, ColumnarReplaySAC
from baselines.rllib_baselines import dqn_config, sac_config
from rllib_prefvec.algorithm.columnar_replay_buffer import ColumnarPrioritizedEpisodeReplayBuffer
from rllib_prefvec.harness.registry import ENVS
from rllib_prefvec.harness.training import TrialSettings
from tests.chain_env import CHAIN_ID
from tests.episodes import random_chain_episodes


def filled_buffer(seed: int) -> ColumnarPrioritizedEpisodeReplayBuffer:
    buffer = ColumnarPrioritizedEpisodeReplayBuffer(capacity=1000, alpha=0.6)
    buffer.add(list(random_chain_episodes(n=30, seed=3).episodes))
    buffer.rng = np.random.default_rng(0)
    buffer.sample_transitions(num_items=50)
    buffer.update_priorities(np.linspace(0.01, 5.0, 50))  # uneven priorities, so uneven IS weights
    buffer.rng = np.random.default_rng(seed)
    return buffer


def small_chain_config(config_class, algo_class, seed=0, **training):
    """A few-second DQN/SAC on the chain env: 64 steps before learning, batches of 32, a prioritized buffer."""
    return (config_class(algo_class=algo_class).environment(CHAIN_ID)
            .env_runners(num_env_runners=0, rollout_fragment_length=8)
            .training(train_batch_size_per_learner=32, num_steps_sampled_before_learning_starts=64, n_step=1,
                      replay_buffer_config={"type": "PrioritizedEpisodeReplayBuffer", "capacity": 1000}, **training)
            .reporting(min_sample_timesteps_per_iteration=64).debugging(seed=seed))


@pytest.mark.parametrize("config_class, algo_class", [(DQNConfig, ColumnarReplayDQN), (SACConfig, ColumnarReplaySAC)])
def test_a_columnar_batch_is_what_rllibs_learner_connector_builds_from_the_same_draws(config_class, algo_class):
    config = (config_class(algo_class=algo_class).environment(CHAIN_ID)
              .training(train_batch_size_per_learner=200, n_step=1,
                        replay_buffer_config={"type": "PrioritizedEpisodeReplayBuffer", "capacity": 1000, "beta": 0.4}))
    env = gym.make(CHAIN_ID)
    learner = config.build_learner(env=env)
    episode_path, columnar = filled_buffer(seed=5), filled_buffer(seed=5)  # both draw the same numbers
    episodes = episode_path.sample(num_items=200, n_step=1, gamma=config.gamma, beta=0.4, sample_episodes=True)
    expected = learner._learner_connector(rl_module=learner.module, batch={}, episodes=episodes,
                                          shared_data={}, metrics=learner.metrics)[DEFAULT_MODULE_ID]

    class Stub:  # the algorithm's state that `_columnar_train_batch` reads
        local_replay_buffer = columnar

    Stub.config = config
    batch = algo_class._columnar_train_batch(Stub()).policy_batches[DEFAULT_MODULE_ID]

    assert columnar._last_sampled_indices == episode_path._last_sampled_indices
    read_by_the_loss = {Columns.OBS, Columns.NEXT_OBS, Columns.ACTIONS, Columns.REWARDS, Columns.TERMINATEDS,
                        "n_step", "weights"}
    assert read_by_the_loss <= set(expected) and read_by_the_loss <= set(batch)
    for name in read_by_the_loss | {Columns.TRUNCATEDS}:
        np.testing.assert_allclose(np.asarray(batch[name], dtype=np.float64),
                                   np.asarray(expected[name], dtype=np.float64).reshape(len(batch[name]), -1).squeeze(-1)
                                   if np.ndim(batch[name]) == 1 else np.asarray(expected[name], dtype=np.float64),
                                   rtol=1e-6, err_msg=name)
    assert np.asarray(batch[Columns.TERMINATEDS]).any() and len(set(np.asarray(batch["weights"]).tolist())) > 1
    assert len(set(np.asarray(batch[Columns.REWARDS]).tolist())) > 1
    env.close()


@pytest.mark.parametrize("baselines", ["matched", "paper"])
def test_dqn_and_sac_in_both_presets_are_the_columnar_algorithms(baselines):
    settings = TrialSettings(env=ENVS["gridworld"], episodes=10, baselines=baselines)
    for config, algo_class in ((dqn_config(settings), ColumnarReplayDQN), (sac_config(settings), ColumnarReplaySAC)):
        assert config.algo_class is algo_class


@pytest.mark.integration
@pytest.mark.single_core
@pytest.mark.parametrize("config_class, algo_class", [(DQNConfig, ColumnarReplayDQN), (SACConfig, ColumnarReplaySAC)])
def test_training_learns_from_columnar_batches_and_a_checkpoint_restores_the_buffer(config_class, algo_class,
                                                                                     two_cpu_ray):
    import torch

    config = small_chain_config(config_class, algo_class)
    algo = config.build_algo()
    restored = config.build_algo()
    try:
        before = [p.detach().clone() for p in algo.learner_group._learner.module[DEFAULT_MODULE_ID].parameters()]
        calls = []
        original = algo._columnar_train_batch
        algo._columnar_train_batch = lambda: calls.append(1) or original()
        for _ in range(4):
            algo.train()
        after = list(algo.learner_group._learner.module[DEFAULT_MODULE_ID].parameters())
        assert calls and any(not torch.equal(b, a) for b, a in zip(before, after))
        buffer = algo.local_replay_buffer
        assert type(buffer) is ColumnarPrioritizedEpisodeReplayBuffer and buffer._alpha == 0.6  # RLlib's default α
        restored.set_state(algo.get_state())
        copy = restored.local_replay_buffer
        assert copy.get_num_timesteps() == buffer.get_num_timesteps() > 64
        used = sorted(buffer._tree_idx_to_sample_idx)
        np.testing.assert_array_equal(copy._sum_segment.value[np.array(used) + copy._sum_segment.capacity],
                                      buffer._sum_segment.value[np.array(used) + buffer._sum_segment.capacity])
        assert len(set(buffer._sum_segment.value[np.array(used) + buffer._sum_segment.capacity].tolist())) > 1
        assert copy.rng.bit_generator.state == buffer.rng.bit_generator.state  # the next draws too
    finally:
        algo.stop()
        restored.stop()


@pytest.mark.integration
@pytest.mark.single_core
def test_two_dqn_runs_of_one_seed_replay_the_same_transitions_and_learn_the_same_weights(two_cpu_ray):
    """RLlib's episode buffers draw from an unseeded generator; the baselines' follows the run's seed."""
    import torch

    def trained_weights(seed):
        config = small_chain_config(DQNConfig, ColumnarReplayDQN, seed=seed)
        algo = config.build_algo()
        try:
            for _ in range(4):
                algo.train()
            return [p.detach().clone() for p in algo.learner_group._learner.module[DEFAULT_MODULE_ID].parameters()]
        finally:
            algo.stop()

    first, again, other = trained_weights(0), trained_weights(0), trained_weights(1)
    assert all(torch.equal(a, b) for a, b in zip(first, again))
    assert not all(torch.equal(a, b) for a, b in zip(first, other))


@pytest.mark.integration
@pytest.mark.single_core
@pytest.mark.parametrize("config_class, algo_class, training", [
    (DQNConfig, ColumnarReplayDQN, {"epsilon": [(0, 0.1)]}),  # mostly greedy, so stale weights would act otherwise
    (SACConfig, ColumnarReplaySAC, {}),
])
def test_without_remote_runners_the_local_runner_gets_the_weights_rllibs_sync_would_give(
        config_class, algo_class, training, two_cpu_ray, monkeypatch):
    import torch
    from ray.rllib.env.env_runner_group import EnvRunnerGroup

    import baselines.columnar_replay as columnar_replay

    def run(sync):
        monkeypatch.setattr(columnar_replay, "sync_env_runner_weights", sync)
        # SAC's iterations last at least 1 s by default; fixed-length ones make train() calls comparable.
        config = small_chain_config(config_class, algo_class, **training).reporting(min_time_s_per_iteration=0)
        algo = config.build_algo()
        try:
            for _ in range(4):
                algo.train()
                learner_state = algo.learner_group._learner.module[DEFAULT_MODULE_ID].state_dict()
                acting = algo.env_runner_group.local_env_runner.module.state_dict()
                assert acting and all(torch.equal(value, learner_state[name]) for name, value in acting.items())
            return [p.detach().clone() for p in algo.learner_group._learner.module[DEFAULT_MODULE_ID].parameters()]
        finally:
            algo.stop()

    rllib_calls = []
    original_sync_weights = EnvRunnerGroup.sync_weights
    monkeypatch.setattr(EnvRunnerGroup, "sync_weights",
                        lambda group, *args, **kwargs: rllib_calls.append(1) or original_sync_weights(group, *args, **kwargs))
    direct = run(columnar_replay.sync_env_runner_weights)
    assert not rllib_calls  # no object-store put on this path
    through_rllib = run(lambda algo: algo.env_runner_group.sync_weights(
        from_worker_or_learner_group=algo.learner_group, inference_only=True))
    assert rllib_calls
    assert all(torch.equal(a, b) for a, b in zip(direct, through_rllib))


@pytest.mark.integration
@pytest.mark.single_core
def test_sampling_an_updates_rounds_in_one_call_once_epsilon_settles_is_the_same_dqn_run(two_cpu_ray, monkeypatch):
    import torch

    at_once = ColumnarReplayDQN._can_sample_rounds_at_once

    def run(allowed):
        used = []
        monkeypatch.setattr(ColumnarReplayDQN, "_can_sample_rounds_at_once",
                            lambda algo, rounds: used.append(allowed and at_once(algo, rounds)) or used[-1])
        # Batches of 32, fragments of 8, one update per 3 fragments; ε falls to 0.1 by step 200, so
        # the runs first sample fragment by fragment, then (if allowed) 24 steps at once.
        config = small_chain_config(DQNConfig, ColumnarReplayDQN, training_intensity=32 / 24,
                                    epsilon=[(0, 0.5), (200, 0.1)])
        algo = config.build_algo()
        try:
            for _ in range(8):
                result = algo.train()
            buffer = algo.local_replay_buffer
            stored = (list(buffer._indices), {name: column.copy() for name, column in buffer._columns.items()})
            weights = [p.detach().clone() for p in algo.learner_group._learner.module[DEFAULT_MODULE_ID].parameters()]
            return weights, result["env_runners"]["num_env_steps_sampled_lifetime"], stored, used
        finally:
            algo.stop()

    rounds, steps, stored, used = run(False)
    at_once_weights, steps_again, stored_again, used_again = run(True)
    assert not any(used) and used_again[0] is False and any(used_again)  # fragment by fragment while ε moves
    assert steps == steps_again > 200
    assert len(stored[0]) == steps and stored[1] and stored[0] == stored_again[0]
    assert stored[1].keys() == stored_again[1].keys()
    for name, column in stored[1].items():
        np.testing.assert_array_equal(column, stored_again[1][name], err_msg=name)
    assert all(torch.equal(a, b) for a, b in zip(rounds, at_once_weights))


@pytest.mark.integration
@pytest.mark.single_core
def test_a_diverged_learner_fails_the_step_before_its_td_errors_reach_the_priorities(two_cpu_ray):
    # SAC, because RLlib's DQN loss turns NaN Q-values into 0 (`nan_to_num`) before its TD errors.
    config = small_chain_config(SACConfig, ColumnarReplaySAC)
    algo = config.build_algo()
    try:
        for _ in range(2):
            algo.train()
        buffer = algo.local_replay_buffer
        used = np.array(sorted(buffer._tree_idx_to_sample_idx)) + buffer._sum_segment.capacity
        priorities = buffer._sum_segment.value[used].copy()
        assert np.isfinite(priorities).all() and len(set(priorities.tolist())) > 1  # it has been learning
        # As after a diverged update: every weight NaN (the env runner keeps its copy until the step's end).
        weights = algo.learner_group.get_weights()
        algo.learner_group.set_weights({module_id: {name: np.full_like(value, np.nan) for name, value in state.items()}
                                        for module_id, state in weights.items()})
        with pytest.raises(FloatingPointError, match=r"default_policy: 32 of 32 TD errors are NaN or inf at env step"):
            algo.training_step()
        np.testing.assert_array_equal(buffer._sum_segment.value[used], priorities)  # no NaN reached them
    finally:
        algo.stop()


@pytest.mark.integration
@pytest.mark.single_core
def test_a_restored_sac_keeps_its_entropy_temperature(two_cpu_ray):
    """RLlib's SAC learner leaves log α out of its state; a restored run would restart at α = 1."""
    import torch

    from baselines.sac_learner import CheckpointedAlphaSACTorchLearner

    config = small_chain_config(SACConfig, ColumnarReplaySAC).learners(learner_class=CheckpointedAlphaSACTorchLearner)
    algo, restored = config.build_algo(), config.build_algo()
    try:
        for _ in range(4):
            algo.train()
        trained = algo.learner_group._learner.curr_log_alpha[DEFAULT_MODULE_ID].detach().clone()
        assert float(trained) != 0.0  # it moved from log(initial_alpha = 1)
        restored.set_state(algo.get_state())
        learner = restored.learner_group._learner
        assert torch.equal(learner.curr_log_alpha[DEFAULT_MODULE_ID], trained)
        optimized = [p for optimizer in learner._named_optimizers.values() for group in optimizer.param_groups
                     for p in group["params"]]
        assert any(p is learner.curr_log_alpha[DEFAULT_MODULE_ID] for p in optimized)  # still the tensor α's Adam steps
    finally:
        algo.stop()
        restored.stop()


@pytest.mark.parametrize("baselines", ["matched", "paper"])
def test_both_sac_presets_use_the_learner_that_checkpoints_alpha(baselines):
    from baselines.sac_learner import CheckpointedAlphaSACTorchLearner

    assert sac_config(TrialSettings(env=ENVS["gridworld"], episodes=10, baselines=baselines)).learner_class \
        is CheckpointedAlphaSACTorchLearner
