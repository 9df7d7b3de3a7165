"""PrefVeC's learner: phi alignment through RLlib's replay buffer, frozen heads, task switches,
and its update step against RLlib's."""

import functools

import gymnasium as gym
import pytest
import numpy as np
import torch
from ray.rllib.connectors.learner.add_next_observations_from_episodes_to_train_batch import (
    AddNextObservationsFromEpisodesToTrainBatch,
)
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.torch.torch_learner import TorchLearner
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.minibatch_utils import MiniBatchCyclicIterator
from ray.rllib.utils.replay_buffers.prioritized_episode_buffer import PrioritizedEpisodeReplayBuffer

from ray.rllib.utils.torch_utils import clip_gradients

from rllib_prefvec import PrefVeCConfig
from rllib_prefvec.constants import PHI
from rllib_prefvec.algorithm.prefvec_learner import AddPhiFromEpisodesToTrainBatch, consecutive_minibatches
from tests.chain_env import CHAIN_ID
from tests.episodes import counter_episode, random_chain_episodes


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


def head_parameters(learner, head):
    module = learner.module[DEFAULT_MODULE_ID].unwrapped()
    return [p.detach().clone() for p in module.task_parameters(head)]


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


def test_a_switch_restarts_adams_step_count_and_never_moves_the_finished_head():
    # The published code builds a new optimizer per task; clearing the state at a switch does
    # the same: the new head's bias correction starts again from step 1.
    buffer = random_chain_episodes()
    batches = [buffer.sample(num_items=16, n_step=1, include_infos=True) for _ in range(25)]
    cleared, kept = build_learner(), build_learner()
    kept.set_state(cleared.get_state())
    for learner in (cleared, kept):
        for episodes in batches[:20]:
            learner.update(episodes=episodes, timesteps={"num_env_steps_sampled_lifetime": 0})
    finished = head_parameters(cleared, 0)
    cleared.switch_task(1, [-0.5, 1.0])
    kept.module[DEFAULT_MODULE_ID].unwrapped().start_task(1, [-0.5, 1.0])  # the module alone: state kept
    (optimizer,) = cleared._named_optimizers.values()
    assert not optimizer.state
    for learner in (cleared, kept):
        for episodes in batches[20:]:
            learner.update(episodes=episodes, timesteps={"num_env_steps_sampled_lifetime": 0})
        assert all(torch.equal(a, b) for a, b in zip(finished, head_parameters(learner, 0)))
    assert all(state["step"].item() == 5 for state in optimizer.state.values())
    assert any(not torch.equal(a, b) for a, b in zip(head_parameters(cleared, 1), head_parameters(kept, 1)))


def target_equals_online(learner) -> bool:
    module = learner.module[DEFAULT_MODULE_ID].unwrapped()
    return all(torch.equal(p, q) for online, target in module.get_target_network_pairs()
               for p, q in zip(online.parameters(), target.parameters()))


def test_the_target_network_is_synced_every_n_gradient_steps_and_only_then():
    config = (
        PrefVeCConfig().environment(CHAIN_ID).curriculum(mode="none", budget_episodes=30)
        .training(train_batch_size=16, target_network_update_freq=4)
    )
    config.validate()
    learner = config.build_learner(env=gym.make(CHAIN_ID))
    buffer = random_chain_episodes()
    assert target_equals_online(learner)
    synced_after = []
    for step in range(1, 13):
        update(learner, buffer, 1)  # one gradient step per call
        if target_equals_online(learner):
            synced_after.append(step)
    assert synced_after == [4, 8, 12]


def test_the_target_sync_counts_gradient_steps_not_learner_calls():
    # Three calls of two minibatches each with a sync every 3 steps: the syncs fall after steps 3
    # and 6, the first one in the middle of the second call.
    config = (
        PrefVeCConfig().environment(CHAIN_ID).curriculum(mode="none", budget_episodes=30)
        .training(train_batch_size=16, target_network_update_freq=3)
    )
    config.validate()
    learner = config.build_learner(env=gym.make(CHAIN_ID))
    buffer = random_chain_episodes()
    synced_at, online_at_sync = [], []
    sync = learner.sync_target_networks

    def recording_sync():
        synced_at.append(learner._gradient_steps)
        sync()
        module = learner.module[DEFAULT_MODULE_ID].unwrapped()
        online_at_sync.append([p.clone() for online, _ in module.get_target_network_pairs() for p in online.parameters()])

    learner.sync_target_networks = recording_sync
    for _ in range(3):
        learner.update(episodes=buffer.sample(num_items=32, n_step=1, include_infos=True), minibatch_size=16,
                       num_epochs=1, shuffle_batch_per_epoch=False, timesteps={"num_env_steps_sampled_lifetime": 0})
    assert learner._gradient_steps == 6
    assert synced_at == [3, 6]
    # The target holds the weights of step 6, not of the call's start.
    module = learner.module[DEFAULT_MODULE_ID].unwrapped()
    target = [p for _, target in module.get_target_network_pairs() for p in target.parameters()]
    assert all(torch.equal(p, q) for p, q in zip(target, online_at_sync[-1]))
    assert not all(torch.equal(p, q) for p, q in zip(online_at_sync[0], online_at_sync[-1]))


def test_switch_task_syncs_the_target_network_and_sets_the_preference():
    learner = build_learner()
    update(learner, random_chain_episodes(), 5)  # online drifts from target (sync every 100)
    learner.switch_task(1, [-0.5, 1.0])
    module = learner.module[DEFAULT_MODULE_ID].unwrapped()
    for online, target in module.get_target_network_pairs():
        for p, q in zip(online.parameters(), target.parameters()):
            assert torch.equal(p, q)
    assert learner.curriculum_state()["active_task"] == 1
    assert learner.curriculum_state()["preferences"][1] == [-0.5, 1.0]


@pytest.mark.parametrize("combine", ["magnitudes", "published"])
def test_minibatched_updates_return_priorities_in_the_sampled_order(combine):
    from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
    from ray.rllib.utils.metrics import TD_ERROR_KEY

    from rllib_prefvec.algorithm.columnar_replay_buffer import ColumnarPrioritizedEpisodeReplayBuffer
    from rllib_prefvec.gpi import sf_priorities
    from rllib_prefvec.algorithm.prefvec_loss import successor_features_td_loss

    config = (
        PrefVeCConfig().environment(CHAIN_ID).curriculum(mode="none", budget_episodes=30, priority_combine=combine)
        .training(train_batch_size=16, lr=0.0)  # lr 0: the network is the same for every minibatch
    )
    config.validate()
    learner = config.build_learner(env=gym.make(CHAIN_ID))
    buffer = ColumnarPrioritizedEpisodeReplayBuffer(capacity=1000)
    buffer.add(list(random_chain_episodes(n=30).episodes))
    columns = buffer.sample_transitions(num_items=48)
    results = learner.update(
        batch=MultiAgentBatch({DEFAULT_MODULE_ID: SampleBatch(dict(columns))}, env_steps=48),
        minibatch_size=16, num_epochs=1, shuffle_batch_per_epoch=False, timesteps={},
    )
    logged = results[DEFAULT_MODULE_ID][TD_ERROR_KEY]
    logged = torch.cat([torch.as_tensor(v) for v in (logged.peek() if hasattr(logged, "peek") else logged)])

    module = learner.module[DEFAULT_MODULE_ID].unwrapped()
    with torch.no_grad():
        obs, next_obs = torch.as_tensor(columns[Columns.OBS]), torch.as_tensor(columns[Columns.NEXT_OBS])
        w = module.preferences[0]
        _, td = successor_features_td_loss(
            module.active_psi(obs), torch.as_tensor(columns[Columns.ACTIONS]), torch.as_tensor(columns[PHI]),
            module._psi_from(module._target_psi_net, next_obs, 0), torch.as_tensor(columns[Columns.TERMINATEDS]),
            w, config.gamma,
        )
    # the published code's priority floor, added before RLlib's buffer raises it to the power α
    torch.testing.assert_close(logged, sf_priorities(td, w, combine=combine) + config.priority_epsilon)
    other = "published" if combine == "magnitudes" else "magnitudes"
    assert not torch.allclose(logged, sf_priorities(td, w, combine=other) + config.priority_epsilon)  # w_T = [-1, 1]
    assert config.priority_epsilon == 0.01


def test_time_limits_bootstrap_unless_configured_as_terminal():
    from types import SimpleNamespace

    from rllib_prefvec.algorithm.prefvec_learner import PrefVeCTorchLearner

    batch = {Columns.TERMINATEDS: torch.tensor([True, False, False]), Columns.TRUNCATEDS: torch.tensor([False, True, False])}
    default = PrefVeCTorchLearner._ends_bootstrapping(batch, SimpleNamespace(truncation_is_terminal=False))
    ablation = PrefVeCTorchLearner._ends_bootstrapping(batch, SimpleNamespace(truncation_is_terminal=True))
    assert default.tolist() == [True, False, False] and ablation.tolist() == [True, True, False]
    # The env decides (its time limit is terminal by default); the learner follows what it says.
    assert PrefVeCConfig().truncation_is_terminal is False


def test_the_optimizer_is_fused_adam_with_amsgrad_unless_configured_off():
    assert (PrefVeCConfig().adam_amsgrad, PrefVeCConfig().adam_fused) == (True, True)
    for amsgrad, fused in ((True, True), (False, True), (True, False)):
        config = PrefVeCConfig().environment(CHAIN_ID).curriculum(mode="none", budget_episodes=30)
        config.training(adam_amsgrad=amsgrad, adam_fused=fused)
        config.validate()
        learner = config.build_learner(env=gym.make(CHAIN_ID))
        (optimizer,) = learner._named_optimizers.values()
        assert isinstance(optimizer, torch.optim.Adam)
        assert (optimizer.param_groups[0]["amsgrad"], optimizer.param_groups[0]["fused"]) == (amsgrad, fused)


def test_the_gradient_step_count_survives_the_learners_checkpoint_state():
    # Without it a resumed run would restart "every N steps" from zero and sync off schedule.
    learner = build_learner()
    update(learner, random_chain_episodes(), 7)
    state = learner.get_state()
    fresh = build_learner()
    fresh.set_state(state)
    assert (fresh._gradient_steps, fresh._gradient_steps_at_last_sync) == (7, 0)


def test_the_single_finiteness_check_steps_exactly_as_rllibs_per_tensor_check_and_keeps_its_nan_handling():
    buffer = random_chain_episodes()
    batches = [buffer.sample(num_items=16, n_step=1, include_infos=True) for _ in range(10)]
    ours, rllibs = build_learner(), build_learner()
    rllibs.set_state(ours.get_state())
    rllibs._all_finite = lambda gradients_dict: False  # always RLlib's own apply_gradients
    initial = head_parameters(ours, 0)
    for learner in (ours, rllibs):
        for episodes in batches:
            learner.update(episodes=episodes, timesteps={"num_env_steps_sampled_lifetime": 0})
    assert any(not torch.equal(a, b) for a, b in zip(head_parameters(ours, 0), initial))
    assert all(torch.equal(a, b) for a, b in zip(head_parameters(ours, 0), head_parameters(rllibs, 0)))

    # A nan gradient takes RLlib's path (nan set to 0), so it never reaches the weights.
    module = ours.module[DEFAULT_MODULE_ID].unwrapped()
    grads = {ours.get_param_ref(p): torch.zeros_like(p) for p in module.psi_net.parameters()}
    next(iter(grads.values()))[0, 0, 0] = float("nan")
    assert not ours._all_finite(grads)
    ours.apply_gradients(grads)
    assert all(torch.isfinite(p).all() for p in module.psi_net.parameters())


def test_backward_into_the_active_rows_gives_rllibs_gradients_of_the_sliced_parameters_across_a_switch():
    """Bit for bit, after a task switch too; a module that slices still gets RLlib's own backward."""
    buffer = random_chain_episodes()
    batches = [buffer.sample(num_items=16, n_step=1, include_infos=True) for _ in range(6)]
    ours, rllibs, sliced = build_learner(), build_learner(), build_learner()
    rllibs.set_state(ours.get_state())
    sliced.set_state(ours.get_state())
    # RLlib's own path: a forward through slices of the stacked parameters, RLlib's backward; and
    # our learner on a module that slices (it must then do what RLlib does).
    assert ours.module[DEFAULT_MODULE_ID].unwrapped().train_through_leaf_rows
    for learner in (rllibs, sliced):
        learner.module[DEFAULT_MODULE_ID].unwrapped().train_through_leaf_rows = False
    rllibs.compute_gradients = functools.partial(TorchLearner.compute_gradients, rllibs)
    gradients = {}
    for name, learner in (("ours", ours), ("rllibs", rllibs), ("sliced", sliced)):
        compute = learner.compute_gradients

        def recording(loss_per_module, compute=compute, name=name, **kwargs):
            gradients[name] = {ref: None if g is None else g.clone() for ref, g in compute(loss_per_module).items()}
            return gradients[name]

        learner.compute_gradients = recording
    for task, preference in ((0, None), (1, [-0.5, 1.0])):
        for learner in (ours, rllibs, sliced):
            if preference is not None:
                learner.switch_task(task, preference)
            for episodes in batches:
                learner.update(episodes=episodes, timesteps={"num_env_steps_sampled_lifetime": 0})
        # After the switch the finished task's rows must be zero again, as slicing gives them.
        # (Parameter references are the parameters themselves; the learners list them in one order.)
        for name in ("ours", "sliced"):
            assert len(gradients[name]) == len(gradients["rllibs"])
            for grad, reference in zip(gradients[name].values(), gradients["rllibs"].values()):
                assert (grad is None) == (reference is None)
                assert grad is None or torch.equal(grad, reference)
        assert any(grad is not None and grad.abs().sum() > 0 for grad in gradients["ours"].values())
    for learner in (rllibs, sliced):
        assert all(torch.equal(a, b) for a, b in zip(head_parameters(ours, 1), head_parameters(learner, 1)))


def test_clipping_by_value_on_the_active_rows_steps_exactly_as_rllibs_clip_of_the_whole_tensors():
    buffer = random_chain_episodes()
    batches = [buffer.sample(num_items=16, n_step=1, include_infos=True) for _ in range(10)]
    ours, rllibs = build_learner(), build_learner()
    rllibs.set_state(ours.get_state())
    rllibs._get_clip_function = lambda: clip_gradients  # RLlib's own, over every row
    clipped = []
    for learner in (ours, rllibs):
        learner.config.grad_clip = 1e-3  # small enough that the clip binds
        learner.switch_task(1, [-0.5, 1.0])  # the active rows are not the first ones
        before = head_parameters(learner, 1)
        for episodes in batches:
            learner.update(episodes=episodes, timesteps={"num_env_steps_sampled_lifetime": 0})
        clipped.append(head_parameters(learner, 1))
    module = ours.module[DEFAULT_MODULE_ID].unwrapped()
    grads = {ours.get_param_ref(p): torch.full_like(p, 5.0) for p in module.psi_net.parameters()}
    ours._get_clip_function()(grads, grad_clip=1.0, grad_clip_by="value")
    rows = module.active_rows()
    assert all(torch.all(g[rows] == 1.0) and torch.all(g[: rows.start] == 5.0) for g in grads.values())
    assert all(torch.equal(a, b) for a, b in zip(*clipped))
    assert any(not torch.equal(a, b) for a, b in zip(clipped[1], before))  # it did train


def test_consecutive_minibatches_are_rllibs_minibatches_and_step_aside_where_rllib_would_do_more():
    rows = torch.arange(40 * 3, dtype=torch.float32).reshape(40, 3)
    columns = SampleBatch({Columns.OBS: rows, Columns.ACTIONS: torch.arange(40)}, _is_training=True, _num_grad_updates=3)
    batch = MultiAgentBatch({DEFAULT_MODULE_ID: columns}, 40)
    stock = list(MiniBatchCyclicIterator(batch, minibatch_size=8, shuffle_batch_per_epoch=False))
    ours = list(consecutive_minibatches(MiniBatchCyclicIterator(batch, minibatch_size=8, shuffle_batch_per_epoch=False)))
    assert len(ours) == len(stock) == 5
    for start, (mine, theirs) in zip(range(0, 40, 8), zip(ours, stock)):
        assert mine.env_steps() == theirs.env_steps()
        mine, theirs, sliced = mine[DEFAULT_MODULE_ID], theirs[DEFAULT_MODULE_ID], columns[start:start + 8]
        assert type(mine) is SampleBatch and set(mine) == set(theirs) == set(sliced) and len(mine) == len(theirs) == 8
        # The flags of RLlib's slicing (its iterator's concatenation resets `is_training`).
        assert (mine.is_training, mine.time_major, mine.num_grad_updates, mine.zero_padded) == (
            sliced.is_training, sliced.time_major, sliced.num_grad_updates, sliced.zero_padded) == (True, None, 3, False)
        for column in (Columns.OBS, Columns.ACTIONS):
            assert torch.equal(mine[column], theirs[column])
            assert mine[column].data_ptr() == sliced[column].data_ptr()  # views, as RLlib's slices are
    with_sequences = MultiAgentBatch({DEFAULT_MODULE_ID: SampleBatch(
        {Columns.OBS: rows, SampleBatch.SEQ_LENS: torch.full((5,), 8)})}, 40)
    assert consecutive_minibatches(MiniBatchCyclicIterator(with_sequences, minibatch_size=8,
                                                           shuffle_batch_per_epoch=False)) is None
    assert consecutive_minibatches(MiniBatchCyclicIterator(batch, minibatch_size=6, shuffle_batch_per_epoch=False)) is None
    assert consecutive_minibatches(MiniBatchCyclicIterator(batch, minibatch_size=8, num_epochs=2,
                                                           shuffle_batch_per_epoch=False)) is None
    assert consecutive_minibatches(MiniBatchCyclicIterator(batch, minibatch_size=8, shuffle_batch_per_epoch=True)) is None


def test_per_call_metrics_equal_rllibs_per_minibatch_logging_and_report_the_last_minibatchs_loss():
    import types

    from ray.rllib.core.learner.learner import Learner
    from ray.rllib.utils.metrics import (
        ALL_MODULES, MODULE_TRAIN_BATCH_SIZE_MEAN, NUM_ENV_STEPS_TRAINED, NUM_ENV_STEPS_TRAINED_LIFETIME,
        NUM_MODULE_STEPS_TRAINED, NUM_MODULE_STEPS_TRAINED_LIFETIME, WEIGHTS_SEQ_NO,
    )

    from rllib_prefvec.algorithm.columnar_replay_buffer import ColumnarPrioritizedEpisodeReplayBuffer
    from rllib_prefvec.algorithm.prefvec_loss import successor_features_td_loss
    from rllib_prefvec.constants import PRIORITY_MEAN_KEY, SF_LOSS_KEY
    from rllib_prefvec.gpi import sf_priorities

    config = (
        PrefVeCConfig().environment(CHAIN_ID).curriculum(mode="none", budget_episodes=30)
        .training(train_batch_size=16, lr=0.0)  # lr 0: every minibatch sees the same network
    )
    config.validate()
    ours, rllibs = (config.build_learner(env=gym.make(CHAIN_ID)) for _ in range(2))
    rllibs.set_state(ours.get_state())
    # RLlib's own per-minibatch logging of the steps trained.
    rllibs._log_steps_trained_metrics = types.MethodType(Learner._log_steps_trained_metrics, rllibs)
    rllibs._log_steps_trained_this_call = lambda: None
    buffer = ColumnarPrioritizedEpisodeReplayBuffer(capacity=1000)
    buffer.add(list(random_chain_episodes(n=30).episodes))
    keys = [(DEFAULT_MODULE_ID, NUM_MODULE_STEPS_TRAINED), (DEFAULT_MODULE_ID, NUM_MODULE_STEPS_TRAINED_LIFETIME),
            (DEFAULT_MODULE_ID, MODULE_TRAIN_BATCH_SIZE_MEAN), (DEFAULT_MODULE_ID, WEIGHTS_SEQ_NO),
            (ALL_MODULES, NUM_MODULE_STEPS_TRAINED), (ALL_MODULES, NUM_MODULE_STEPS_TRAINED_LIFETIME),
            (ALL_MODULES, NUM_ENV_STEPS_TRAINED), (ALL_MODULES, NUM_ENV_STEPS_TRAINED_LIFETIME)]
    for minibatches in (3, 2):  # two calls, so the lifetime sums add up across them
        columns = buffer.sample_transitions(num_items=16 * minibatches)
        batch = MultiAgentBatch({DEFAULT_MODULE_ID: SampleBatch(dict(columns))}, env_steps=16 * minibatches)
        results = [learner.update(batch=batch, minibatch_size=16, num_epochs=1, shuffle_batch_per_epoch=False,
                                  timesteps={}) for learner in (ours, rllibs)]
        peeked = [{key: result[key[0]][key[1]].peek() for key in keys} for result in results]
        assert peeked[0] == peeked[1]
        assert peeked[0][(DEFAULT_MODULE_ID, NUM_MODULE_STEPS_TRAINED)] == 16 * minibatches

        module = ours.module[DEFAULT_MODULE_ID].unwrapped()
        last = slice(16 * (minibatches - 1), 16 * minibatches)
        with torch.no_grad():
            w = module.preferences[0]
            loss, td = successor_features_td_loss(
                module.active_psi(torch.as_tensor(columns[Columns.OBS][last])),
                torch.as_tensor(columns[Columns.ACTIONS][last]), torch.as_tensor(columns[PHI][last]),
                module._psi_from(module._target_psi_net, torch.as_tensor(columns[Columns.NEXT_OBS][last]), 0),
                torch.as_tensor(columns[Columns.TERMINATEDS][last]), w, config.gamma,
                weights=torch.as_tensor(columns["weights"][last]), td_loss=config.td_loss,
                reduction=config.loss_reduction,
            )
        reported = results[0][DEFAULT_MODULE_ID]
        assert float(reported[SF_LOSS_KEY].peek()) == pytest.approx(float(loss), rel=1e-6)
        expected_mean = (sf_priorities(td, w) + config.priority_epsilon).mean()
        assert float(reported[PRIORITY_MEAN_KEY].peek()) == pytest.approx(float(expected_mean), rel=1e-6)
