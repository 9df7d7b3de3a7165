"""SuccessorFeaturesTorchModule: batched heads, GPI over heads 0..active, exploration, task start."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.torch.torch_rl_module import TorchRLModule

from rllib_prefvec.constants import PSI, PSI_TARGET_NEXT, QF_PREDS
from rllib_prefvec.gpi import gpi_actions
from rllib_prefvec.algorithm.stacked_networks import SPARSE_INPUT_MAX_DENSITY
from rllib_prefvec.algorithm.successor_features_module import SuccessorFeaturesTorchModule

OBS, A, D, K = 6, 3, 2, 4


def make_module(output_activation="sigmoid", inference_only=False, network="per_feature"):
    torch.manual_seed(0)
    module = SuccessorFeaturesTorchModule(
        observation_space=gym.spaces.Box(0.0, 1.0, (OBS,), np.float32),
        action_space=gym.spaces.Discrete(A),
        inference_only=inference_only,
        model_config={
            "num_tasks": K,
            "target_preference": [-1000.0, 1.0],
            "initial_preferences": [[0.0, 1.0]],
            "hiddens": [8, 5],
            "output_activation": output_activation,
            "network": network,
            "initial_epsilon": 0.5,
        },
    )
    if not inference_only:
        module.make_target_networks()  # as the learner does; env runners have no target net
    return module


def reference_mlp(module, obs, index):
    """Output of stacked MLP ``index`` with plain per-layer matmuls, independent of the batching."""
    x = obs
    layers = list(zip(module.psi_net.weights, module.psi_net.biases))
    for i, (weight, bias) in enumerate(layers):
        x = x @ weight[index] + bias[index]
        if i < len(layers) - 1:
            x = torch.relu(x)
    return x


def reference_psi(module, obs, head):
    """ψ of one task: one MLP with A·d outputs ("shared"), or d MLPs with A outputs ("per_feature")."""
    if module.network == "shared":
        out = reference_mlp(module, obs, head).reshape(len(obs), A, D)
    else:
        out = torch.stack([reference_mlp(module, obs, head * D + j) for j in range(D)], dim=-1)
    return torch.sigmoid(out) if module.output_activation == "sigmoid" else out


def set_output_bias(module, head, action, feature, value):
    """Set the pre-activation output bias of ψ_head(·, action)[feature]."""
    if module.network == "shared":
        module.psi_net.biases[-1][head].view(A, D)[action, feature] = value
    else:
        module.psi_net.biases[-1][head * D + feature][action] = value


def test_per_feature_networks_are_separate_mlps_per_task_and_feature():
    module = make_module(network="per_feature")
    assert module.psi_net.num_heads == K * D and module.psi_net.weights[-1].shape == (K * D, 5, A)
    shared = make_module(network="shared")
    assert shared.psi_net.num_heads == K and shared.psi_net.weights[-1].shape == (K, 5, A * D)
    # Changing feature 0's network of task 1 changes nothing but ψ_1(·, ·)[0].
    obs = torch.rand(4, OBS)
    before = module.psi(obs)
    with torch.no_grad():
        module.psi_net.weights[0][1 * D + 0].add_(0.5)
    after = module.psi(obs)
    changed = (after != before).any(dim=1).any(dim=1)  # (K, D)
    assert changed.tolist() == [[False, False], [True, False], [False, False], [False, False]]
    with pytest.raises(ValueError, match="network must be one of"):
        make_module(network="dueling")


@pytest.mark.parametrize("network", ["per_feature", "shared"])
@pytest.mark.parametrize("activation", ["sigmoid", "linear"])
def test_batched_heads_equal_each_head_alone(activation, network):
    module = make_module(activation, network=network)
    obs = torch.rand(7, OBS)
    psi = module.psi(obs)
    assert psi.shape == (K, 7, A, D)
    for head in range(K):
        torch.testing.assert_close(psi[head], reference_psi(module, obs, head))
    if activation == "sigmoid":
        assert psi.min() > 0 and psi.max() < 1


@pytest.mark.parametrize("network", ["per_feature", "shared"])
def test_heads_start_different_and_start_task_copies_online_and_target(network):
    module = make_module(network=network)
    obs = torch.rand(5, OBS)
    assert not torch.allclose(module.psi(obs)[0], module.psi(obs)[1])
    with torch.no_grad():
        module.psi_net.weights[0][0].add_(0.1)  # head 0 trained; target not yet synced
    module.start_task(1, [-2.0, 1.0])
    psi = module.psi(obs)
    torch.testing.assert_close(psi[1], psi[0])
    target = module._psi_from(module._target_psi_net, obs, slice(None))
    torch.testing.assert_close(target[1], target[0])
    assert int(module.active_task) == 1 and module.preferences[1].tolist() == [-2.0, 1.0]
    with pytest.raises(ValueError):
        module.start_task(K, [0.0, 1.0])


@pytest.mark.parametrize("network", ["per_feature", "shared"])
def test_gpi_inference_uses_exactly_heads_zero_to_active(network):
    module = make_module(output_activation="linear", network=network)
    # Head k values only action k % A, with goal feature k + 1 (no collision): under w_T the GPI
    # action over heads 0..active is that of the highest head included, i.e. active % A.
    with torch.no_grad():
        module.psi_net.weights[-1].zero_()
        module.psi_net.biases[-1].zero_()
        for head in range(K):
            set_output_bias(module, head, head % A, 1, head + 1.0)
    obs = torch.rand(16, OBS)
    for active in range(K):
        module.active_task.fill_(active)
        actions = module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS]
        assert actions.tolist() == [active % A] * 16
        assert torch.equal(actions, gpi_actions(module.psi(obs)[: active + 1], module.target_preference))


def test_exploration_is_epsilon_greedy_on_the_active_head_under_its_preference():
    module = make_module(output_activation="linear")
    obs = torch.rand(2000, OBS)
    module.start_task(1, [-3.0, 1.0])
    greedy = (module.psi(obs)[1] @ torch.tensor([-3.0, 1.0])).argmax(-1)
    module.set_epsilon(0.0)
    assert torch.equal(module.forward_exploration({Columns.OBS: obs}, t=0)[Columns.ACTIONS], greedy)
    module.set_epsilon(1.0)
    actions = module.forward_exploration({Columns.OBS: obs}, t=0)[Columns.ACTIONS]
    counts = torch.bincount(actions, minlength=A).float() / len(actions)
    assert torch.all((counts - 1 / A).abs() < 0.05)  # uniform random


def test_an_exploring_step_skips_the_network_and_draws_what_every_step_draws():
    module = make_module()
    module.start_task(1, [-3.0, 1.0])
    obs = torch.rand(1, OBS)
    greedy = int((module.psi(obs)[1] @ torch.tensor([-3.0, 1.0])).argmax(-1))
    calls = []
    psi_from = module._psi_from
    module._psi_from = lambda *args, **kw: calls.append(1) or psi_from(*args, **kw)
    torch.manual_seed(3)
    actions = [int(module.forward_exploration({Columns.OBS: obs}, t=0)[Columns.ACTIONS]) for _ in range(400)]
    # ε-greedy by hand: a uniform action and then a uniform number per step, whichever is used.
    torch.manual_seed(3)
    explored = []
    for _ in range(400):
        random, explore = int(torch.randint(A, (1,))), bool(torch.rand(1) < 0.5)
        explored.append((explore, random))
    assert actions == [random if explore else greedy for explore, random in explored]
    assert len(calls) == sum(not explore for explore, _ in explored) > 100  # ψ on the greedy steps only


def test_acting_skips_rllibs_mode_switch_and_autograd_but_draws_the_same_actions():
    module = make_module()
    module.train()
    obs = torch.rand(64, OBS)
    for forward, stock in (("forward_exploration", TorchRLModule.forward_exploration),
                           ("forward_inference", TorchRLModule.forward_inference)):
        torch.manual_seed(1)
        expected = stock(module, {Columns.OBS: obs}, t=0)[Columns.ACTIONS]
        switches, graphs = [], []
        module.eval, module.train = (lambda *a: switches.append("eval")), (lambda *a: switches.append("train"))
        psi_from = module._psi_from
        module._psi_from = lambda *args, **kw: graphs.append(psi_from(*args, **kw).requires_grad) or psi_from(*args, **kw)
        try:
            torch.manual_seed(1)
            actions = getattr(module, forward)({Columns.OBS: obs}, t=0)[Columns.ACTIONS]
        finally:
            del module.eval, module.train, module._psi_from
        assert switches == [] and module.training
        assert graphs == [False] and torch.equal(actions, expected)
    assert module.compute_q_values({Columns.OBS: obs})[QF_PREDS].requires_grad  # training forwards keep autograd


@pytest.mark.parametrize("network", ["per_feature", "shared"])
def test_acting_follows_every_weight_change_while_it_reuses_the_parameter_views(network):
    module, obs = make_module(network=network), torch.rand(32, OBS)

    def acts_like_a_fresh_forward():
        module.set_epsilon(0.0)  # greedy (a loaded state dict brings its own ε)
        task = int(module.active_task)
        greedy = (reference_psi(module, obs, task) @ module.preferences[task]).argmax(-1)
        assert torch.equal(module.forward_exploration({Columns.OBS: obs})[Columns.ACTIONS], greedy)
        heads = torch.stack([reference_psi(module, obs, k) for k in range(task + 1)])
        assert torch.equal(module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS],
                           gpi_actions(heads, module.target_preference))

    acts_like_a_fresh_forward()
    other = make_module(network=network)
    with torch.no_grad():
        for parameter in other.psi_net.parameters():
            parameter.normal_()
    module.load_state_dict(other.state_dict())  # a weight sync: copies into the same storage
    acts_like_a_fresh_forward()
    module.start_task(1, [-3.0, 1.0])  # other rows
    with torch.no_grad():
        module.psi_net.weights[0][D if network == "per_feature" else 1].normal_()  # the new head moves away from its copy
    acts_like_a_fresh_forward()
    for parameter in module.psi_net.parameters():  # new storage, as `to()` or an assigning load would give
        parameter.data = torch.randn_like(parameter)
    acts_like_a_fresh_forward()


@pytest.mark.parametrize("network", ["per_feature", "shared"])
def test_gpi_on_one_sparse_observation_reads_only_the_weight_rows_of_its_nonzero_entries(network):
    module = make_module(output_activation="linear", network=network)
    module.start_task(1, [-3.0, 1.0])
    module.start_task(2, [-9.0, 1.0])
    sparse_count = int(SPARSE_INPUT_MAX_DENSITY * OBS)
    assert sparse_count >= 1
    obs = torch.zeros(1, OBS)
    obs[0, 1:1 + sparse_count] = torch.rand(sparse_count) + 0.5
    denser = obs.clone()
    denser[0, 0] = 1.0  # one non-zero entry more than the sparse path takes
    with torch.no_grad():
        module.psi_net.weights[0].add_(torch.randn_like(module.psi_net.weights[0]))  # heads differ
    # The reference reads every row; then the rows of entries zero in both observations become
    # NaN, which a dense product carries into ψ (0·NaN = NaN) and GPI refuses.
    heads = torch.stack([reference_psi(module, obs, k) for k in range(3)])
    with torch.no_grad():
        module.psi_net.weights[0][:, denser[0] == 0] = float("nan")
    psi = module._psi_from(module.psi_net, obs, slice(0, 3), sparse_input=True)
    torch.testing.assert_close(psi, heads, rtol=1e-6, atol=1e-6)
    assert torch.equal(module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS], gpi_actions(heads, module.target_preference))
    # A denser observation, and a batch of more than one, take the dense product and meet the NaN rows.
    for dense_input in (denser, obs.expand(2, OBS)):
        with pytest.raises(ValueError, match="psi must be finite"):
            module.forward_inference({Columns.OBS: dense_input})


def reference_target_psi(module, obs, head):
    """ψ_head of the *target* network, computed layer by layer like ``reference_psi``."""
    online = module.psi_net
    try:
        module.psi_net = module._target_psi_net
        return reference_psi(module, obs, head)
    finally:
        module.psi_net = online


@pytest.mark.parametrize("network", ["per_feature", "shared"])
def test_train_forward_returns_active_head_psi_and_target_next_psi(network):
    module = make_module(network=network)
    module.start_task(2, [-5.0, 1.0])
    with torch.no_grad():
        # Every head of both nets different, and online different from target, so a forward that
        # read another head, or the online net for s', gives other numbers.
        for net, scale in ((module.psi_net, 0.3), (module._target_psi_net, -0.2)):
            for weight in net.weights:
                weight.add_(scale * torch.randn_like(weight))
    obs, next_obs = torch.rand(4, OBS), torch.rand(4, OBS)
    out = module.forward_train({Columns.OBS: obs, Columns.NEXT_OBS: next_obs})
    torch.testing.assert_close(out[PSI], reference_psi(module, obs, 2))
    torch.testing.assert_close(out[PSI_TARGET_NEXT], reference_target_psi(module, next_obs, 2))
    assert not out[PSI_TARGET_NEXT].requires_grad
    for other in (0, 1, 3):
        assert not torch.allclose(out[PSI_TARGET_NEXT], reference_target_psi(module, next_obs, other))
    assert not torch.allclose(out[PSI_TARGET_NEXT], reference_psi(module, next_obs, 2))


def test_curriculum_state_is_in_the_state_dict_and_target_net_is_not_inference_state():
    module = make_module()
    module.start_task(1, [-7.0, 1.0])
    module.set_epsilon(0.25)
    state = module.get_state(inference_only=True)
    assert int(state["active_task"]) == 1 and float(state["epsilon"]) == 0.25
    assert np.allclose(state["preferences"][1], [-7.0, 1.0])
    assert not any(key.startswith("_target_psi_net") for key in state)
    runner_copy = make_module(inference_only=True)
    runner_copy.set_state(state)
    assert int(runner_copy.active_task) == 1 and float(runner_copy.epsilon) == 0.25
    obs = torch.rand(3, OBS)
    torch.testing.assert_close(runner_copy.psi(obs), module.psi(obs))
