"""The SF TD loss against hand-computed targets."""

import pytest
import torch

from rllib_prefvec.algorithm.prefvec_loss import successor_features_td_loss


def make_batch():
    # B=2, A=2, d=2
    psi = torch.tensor([[[0.1, 0.5], [0.2, 0.2]], [[0.0, 0.3], [0.4, 0.4]]], requires_grad=True)
    actions = torch.tensor([0, 1])
    phi = torch.tensor([[0.0, 0.0], [1.0, 0.0]])
    # under w = [-1, 1]: state 0' q = [0.4, -0.1] -> a* = 0; state 1' q = [0.1, 0.5] -> a* = 1
    psi_target_next = torch.tensor([[[0.1, 0.5], [0.6, 0.5]], [[0.3, 0.4], [0.0, 0.5]]])
    return psi, actions, phi, psi_target_next


def test_targets_bootstrap_from_the_target_argmax_under_w():
    psi, actions, phi, psi_next = make_batch()
    loss, td = successor_features_td_loss(
        psi, actions, phi, psi_next, terminateds=torch.tensor([False, False]), w=torch.tensor([-1.0, 1.0]),
        gamma=0.5, td_loss="mse",
    )
    # targets: [0,0] + .5*[.1,.5] = [.05,.25]; [1,0] + .5*[0,.5] = [1,.25]
    expected_td = torch.tensor([[0.05 - 0.1, 0.25 - 0.5], [1.0 - 0.4, 0.25 - 0.4]])
    torch.testing.assert_close(td, expected_td)
    torch.testing.assert_close(loss, (0.5 * expected_td.pow(2)).sum(dim=1).mean())


def test_terminal_transitions_do_not_bootstrap_but_truncated_ones_do():
    psi, actions, phi, psi_next = make_batch()
    _, td = successor_features_td_loss(
        psi, actions, phi, psi_next, terminateds=torch.tensor([True, False]), w=torch.tensor([-1.0, 1.0]), gamma=0.5,
    )
    torch.testing.assert_close(td[0], torch.tensor([0.0 - 0.1, 0.0 - 0.5]))  # target = phi only
    torch.testing.assert_close(td[1], torch.tensor([0.6, -0.15]))


def test_importance_weights_scale_each_transition_and_only_psi_gets_gradients():
    psi, actions, phi, psi_next = make_batch()
    kwargs = dict(terminateds=torch.tensor([False, False]), w=torch.tensor([-1.0, 1.0]), gamma=0.5, td_loss="mse")
    unweighted, td = successor_features_td_loss(psi, actions, phi, psi_next, **kwargs)
    weighted, _ = successor_features_td_loss(psi, actions, phi, psi_next, weights=torch.tensor([2.0, 0.0]), **kwargs)
    per_transition = (0.5 * td.pow(2)).sum(dim=1)
    torch.testing.assert_close(weighted, (2.0 * per_transition[0]) / 2)
    weighted.backward()
    assert psi.grad[1].abs().sum() == 0  # zero IS weight: no gradient
    assert psi.grad[0, 1].abs().sum() == 0  # untaken action: no gradient
    assert unweighted.item() > 0


def test_huber_is_quadratic_near_zero_and_linear_far_away():
    psi = torch.zeros(1, 1, 2)
    phi = torch.tensor([[0.5, 3.0]])
    loss, _ = successor_features_td_loss(
        psi, torch.tensor([0]), phi, torch.zeros(1, 1, 2), torch.tensor([True]), torch.tensor([1.0, 1.0]), 0.99,
    )
    torch.testing.assert_close(loss, torch.tensor(0.5 * 0.5**2 + (3.0 - 0.5)))
    with pytest.raises(ValueError, match="td_loss"):
        successor_features_td_loss(psi, torch.tensor([0]), phi, psi, torch.tensor([True]), torch.ones(2), 0.9, td_loss="l1")


def test_the_published_loss_is_the_squared_error_summed_over_batch_and_features():
    psi, actions, phi, psi_next = make_batch()
    kwargs = dict(terminateds=torch.tensor([False, False]), w=torch.tensor([-1.0, 1.0]), gamma=0.5)
    weights = torch.tensor([0.5, 1.0])
    loss, td = successor_features_td_loss(psi, actions, phi, psi_next, weights=weights, td_loss="squared",
                                          reduction="sum", **kwargs)
    expected_td = torch.tensor([[0.05 - 0.1, 0.25 - 0.5], [1.0 - 0.4, 0.25 - 0.4]])
    torch.testing.assert_close(loss, (weights * expected_td.pow(2).sum(dim=1)).sum())
    mean, _ = successor_features_td_loss(psi, actions, phi, psi_next, weights=weights, td_loss="squared", **kwargs)
    torch.testing.assert_close(mean, loss / 2)
    with pytest.raises(ValueError, match="reduction"):
        successor_features_td_loss(psi, actions, phi, psi_next, reduction="max", **kwargs)
