"""The stacked ego-attention ψ networks: against a per-network reference, invariances, GPI over heads."""

import gymnasium as gym
import numpy as np
import pytest
import torch
import torch.nn.functional as F

from rllib_prefvec.algorithm.stacked_networks import StackedEgoAttention
from rllib_prefvec.algorithm.successor_features_module import SuccessorFeaturesTorchModule
from rllib_prefvec.gpi import gpi_actions

ROWS, FEATURES, OUT = 5, 7, 3


def observations(batch: int, seed: int = 0, present: int = 3) -> torch.Tensor:
    """Flat vehicle lists: the ego and ``present - 1`` other vehicles present, the rest all zeros."""
    generator = torch.Generator().manual_seed(seed)
    rows = torch.rand(batch, ROWS, FEATURES, generator=generator) * 2 - 1
    rows[:, :, 0] = 0.0
    rows[:, :present, 0] = 1.0
    rows[:, present:] = 0.0
    return rows.reshape(batch, -1)


def reference_network(net: StackedEgoAttention, x: torch.Tensor, h: int) -> torch.Tensor:
    """Network ``h`` alone, written as rl-agents describes it, with torch's own attention kernel."""
    rows = x.reshape(x.shape[0], ROWS, FEATURES)

    def embed(mlp, inputs):
        for weight, bias in zip(mlp.weights, mlp.biases):
            inputs = torch.relu(inputs @ weight[h] + bias[h])
        return inputs

    ego = embed(net.ego_embedding, rows[:, :1])  # (B, 1, E)
    others = embed(net.others_embedding, rows[:, 1:])
    everyone = torch.cat([ego, others], dim=1)  # (B, N, E)
    size, heads = ego.shape[-1], net.attention_heads
    key_weight, value_weight = net.key[h], net.value[h]

    def split(t):  # (B, n, E) -> (B, heads, n, E / heads)
        return t.reshape(t.shape[0], t.shape[1], heads, size // heads).transpose(1, 2)

    present = (rows[:, :, 0] >= 0.5)[:, None, None, :]  # True where attention may look
    attended = F.scaled_dot_product_attention(split(ego @ net.query[h]), split(everyone @ key_weight),
                                              split(everyone @ value_weight), attn_mask=present)
    combined = (attended.transpose(1, 2).reshape(x.shape[0], size) @ net.combine[h] + ego[:, 0]) / 2
    out = combined
    layers = list(zip(net.output_mlp.weights, net.output_mlp.biases))
    for i, (weight, bias) in enumerate(layers):
        out = out @ weight[h] + bias[h]
        if i < len(layers) - 1:
            out = torch.relu(out)
    return out


@pytest.fixture
def net():
    torch.manual_seed(0)
    return StackedEgoAttention(4, ROWS, FEATURES, OUT, embedding_sizes=[16, 8], attention_heads=2,
                               output_hiddens=[8, 8])


def test_every_stacked_network_equals_its_reference(net):
    x = observations(6)
    out = net(x)
    assert out.shape == (4, 6, OUT)
    for h in range(4):
        torch.testing.assert_close(out[h], reference_network(net, x, h), rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(net(x, heads=h), out[h])
    # Networks were drawn independently: they differ.
    assert not torch.allclose(out[0], out[1])


def test_the_order_of_the_other_vehicles_does_not_matter(net):
    x = observations(6, present=5).reshape(6, ROWS, FEATURES)
    shuffled = torch.cat([x[:, :1], x[:, 1:][:, torch.tensor([3, 0, 2, 1])]], dim=1)
    torch.testing.assert_close(net(shuffled.reshape(6, -1)), net(x.reshape(6, -1)), rtol=1e-5, atol=1e-6)
    # The ego row is not one of them: moving it changes the output.
    swapped = torch.cat([x[:, 1:2], x[:, :1], x[:, 2:]], dim=1)
    assert not torch.allclose(net(swapped.reshape(6, -1)), net(x.reshape(6, -1)))


def test_absent_vehicles_change_nothing_whatever_their_other_features(net):
    x = observations(6, present=2)
    noisy = x.reshape(6, ROWS, FEATURES).clone()
    noisy[:, 2:, 1:] = torch.randn(6, ROWS - 2, FEATURES - 1)  # presence stays 0
    torch.testing.assert_close(net(noisy.reshape(6, -1)), net(x), rtol=0, atol=0)
    # A present vehicle does change it.
    noisy[:, 2, 0] = 1.0
    assert not torch.allclose(net(noisy.reshape(6, -1)), net(x))


def test_a_forward_through_leaf_rows_trains_those_networks_alone(net):
    x = observations(4)
    leaves = net.leaf_rows(slice(2, 3))
    net.run(net.layers_of(leaves), x).sum().backward()
    assert all(parameter.grad is None for parameter in net.parameters())
    assert all(leaf.grad is not None and leaf.grad.abs().sum() > 0 for leaf in leaves.values())
    net.copy_head(2, 0)
    torch.testing.assert_close(net(x, heads=0), net(x, heads=2), rtol=0, atol=0)


def intersection_module(network="per_feature", num_tasks=3):
    torch.manual_seed(0)
    module = SuccessorFeaturesTorchModule(
        observation_space=gym.spaces.Box(-1.0, 1.0, (ROWS * FEATURES,), np.float32),
        action_space=gym.spaces.Discrete(OUT),
        model_config={"num_tasks": num_tasks, "target_preference": [-1000.0, 1.0, 1.0],
                      "initial_preferences": [[0.0, 1.0, 1.0]], "output_activation": "linear",
                      "network": network, "architecture": "ego_attention",
                      "ego_attention": {"embedding_sizes": [16, 16], "output_hiddens": [16]}},
    )
    module.make_target_networks()
    return module


@pytest.mark.parametrize("network", ["per_feature", "shared"])
def test_the_sf_module_runs_every_head_in_one_op_and_gpi_equals_the_heads_one_by_one(network):
    module = intersection_module(network)
    assert isinstance(module.psi_net, StackedEgoAttention)
    assert module.psi_net.num_heads == 3 * (3 if network == "per_feature" else 1)
    x = observations(8)
    with torch.no_grad():
        psi = module.psi(x)
        assert psi.shape == (3, 8, OUT, 3)
        for task in range(3):
            module.active_task.fill_(task)
            torch.testing.assert_close(module.active_psi(x), psi[task], rtol=1e-5, atol=1e-6)
        # GPI over heads 0..2 under w_T, in one forward, equals GPI over the heads' own ψ.
        w = module.target_preference
        expected = gpi_actions(torch.stack([psi[k] for k in range(3)]), w)
        assert torch.equal(module.gpi_actions(x), expected)


def test_an_observation_of_partial_rows_is_a_clear_error():
    with pytest.raises(ValueError, match="whole rows of 7 features"):
        SuccessorFeaturesTorchModule(
            observation_space=gym.spaces.Box(-1.0, 1.0, (20,), np.float32), action_space=gym.spaces.Discrete(3),
            model_config={"num_tasks": 1, "target_preference": [-1.0, 1.0], "initial_preferences": [[-1.0, 1.0]],
                          "architecture": "ego_attention"},
        )
