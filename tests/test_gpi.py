"""GPI (Eq. 6) and the wPER priorities (Eqs. 12, 13) on hand-computed cases."""

import numpy as np
import pytest
import torch

from rllib_prefvec.gpi import gpi_actions, sf_priorities

# K=2 policies, B=2 states, A=3 actions, d=2 features [collision, goal]
PSI = np.array(
    [
        [[[0.0, 0.5], [0.9, 1.0], [0.0, 0.1]], [[0.0, 0.2], [0.0, 0.3], [0.1, 0.9]]],  # policy 0
        [[[0.0, 0.6], [0.0, 0.4], [0.0, 0.2]], [[0.0, 0.8], [0.0, 0.1], [0.5, 1.0]]],  # policy 1
    ]
)


def test_gpi_takes_the_best_action_over_all_policies_under_w():
    # w = [-1000, 1]: state 0 q0=[.5,-899,.1], q1=[.6,.4,.2] -> max [.6,.4,.2] -> action 0
    # state 1 q0=[.2,.3,-99.1], q1=[.8,.1,-499] -> max [.8,.3,-99.1] -> action 0
    np.testing.assert_array_equal(gpi_actions(PSI, [-1000.0, 1.0]), [0, 0])
    # w = [0, 1] (collisions ignored): state 0 max [.6, 1.0, .2] -> 1; state 1 max [.8, .3, 1.0] -> 2
    np.testing.assert_array_equal(gpi_actions(PSI, [0.0, 1.0]), [1, 2])


def test_gpi_with_one_policy_is_greedy():
    np.testing.assert_array_equal(gpi_actions(PSI[:1], [0.0, 1.0]), [1, 2])
    np.testing.assert_array_equal(gpi_actions(PSI[1:], [0.0, 1.0]), [0, 2])


def test_gpi_torch_in_torch_out():
    actions = gpi_actions(torch.tensor(PSI, dtype=torch.float32), torch.tensor([0.0, 1.0]))
    assert isinstance(actions, torch.Tensor) and actions.dtype == torch.int64
    assert actions.tolist() == [1, 2]
    assert gpi_actions(torch.tensor(PSI), np.array([0.0, 1.0])).tolist() == [1, 2]


@pytest.mark.parametrize("combine, weighted, unweighted", [
    # δ = [0.01, -0.5, 0.25] and [-0.002, 0.1, 0], w = [-1000, 1, 1], by hand:
    ("magnitudes", [10 + 0.5 + 0.25, 2 + 0.1], [0.76, 0.102]),   # Σ|w δ|, Σ|δ|
    ("signed", [abs(-10 - 0.5 + 0.25), abs(2 + 0.1)], [0.24, 0.098]),   # |Σ w δ|, |Σ δ|
    ("published", [abs(-10 + 0.5 + 0.25), abs(-2 + 0.1)], [0.24, 0.098]),   # |Σ w |δ||, |Σ δ|
])
def test_priorities_combine_the_errors_as_named(combine, weighted, unweighted):
    td = np.array([[0.01, -0.5, 0.25], [-0.002, 0.1, 0.0]])
    w = np.array([-1000.0, 1.0, 1.0])
    np.testing.assert_allclose(sf_priorities(td, w, combine=combine), weighted)
    np.testing.assert_allclose(sf_priorities(td, w, mode="unweighted", combine=combine), unweighted)
    on_torch = sf_priorities(torch.tensor(td, dtype=torch.float32), torch.tensor(w), combine=combine)
    assert isinstance(on_torch, torch.Tensor) and on_torch.dtype == torch.float32
    np.testing.assert_allclose(on_torch.numpy(), weighted, rtol=1e-6)


def test_priorities_weighted_and_unweighted():
    td = np.array([[0.01, 0.5], [-0.002, -0.1]])
    w = np.array([-1000.0, 1.0])
    np.testing.assert_allclose(sf_priorities(td, w), [10.5, 2.1])
    np.testing.assert_allclose(sf_priorities(td, w, mode="unweighted"), [0.51, 0.102])
    result = sf_priorities(torch.tensor(td), torch.tensor(w))
    assert isinstance(result, torch.Tensor)
    np.testing.assert_allclose(result.numpy(), [10.5, 2.1])


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: gpi_actions(np.zeros((2, 3, 2)), [0, 1]), "psi must have 4 dimension"),
        (lambda: gpi_actions(np.zeros((1, 2, 3, 2)), [0, 1, 2]), r"w must have shape \(2,\)"),
        (lambda: gpi_actions(torch.full((1, 2, 3, 2), float("nan")), torch.zeros(2)), "psi must be finite"),
        (lambda: sf_priorities(np.zeros((4, 2)), [0, 1], mode="absolute"), "mode must be one of"),
        (lambda: sf_priorities(np.zeros((4, 2)), [0, 1], combine="max"), "combine must be one of"),
        (lambda: sf_priorities(np.zeros(4), [0, 1]), "td must have 2 dimension"),
        (lambda: sf_priorities(torch.zeros(4, 3), torch.zeros(2)), r"w must have shape \(3,\)"),
        (lambda: sf_priorities(np.zeros((4, 2)), [np.inf, 1]), "w must be finite"),
    ],
)
def test_bad_input_is_rejected(call, match):
    with pytest.raises(ValueError, match=match):
        call()
