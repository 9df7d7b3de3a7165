"""ActiveRowsAdam: torch's Adam on the active rows only, bit for bit."""

import pytest
import torch

from rllib_prefvec.algorithm.active_rows_adam import ActiveRowsAdam

SHAPES = [(6, 30, 8), (6, 8), (6, 8, 5), (6, 5)]


def stacked_parameters(seed=0):
    generator = torch.Generator().manual_seed(seed)
    return [torch.nn.Parameter(torch.rand(shape, generator=generator)) for shape in SHAPES]


def step_both(amsgrad, rows, steps=30, fused=False):
    full, sliced = stacked_parameters(), stacked_parameters()
    reference = torch.optim.Adam(full, lr=1e-3, amsgrad=amsgrad, fused=fused)
    ours = ActiveRowsAdam(sliced, active_rows=lambda: rows, lr=1e-3, amsgrad=amsgrad, fused=fused)
    generator = torch.Generator().manual_seed(1)
    for _ in range(steps):
        for a, b in zip(full, sliced):
            grad = torch.zeros_like(a)
            grad[rows] = torch.randn(grad[rows].shape, generator=generator)
            a.grad, b.grad = grad, grad.clone()
        reference.step()
        ours.step()
    return full, sliced, reference, ours


@pytest.mark.parametrize("amsgrad", [True, False])
def test_equals_torchs_adam_bit_for_bit_when_only_the_active_rows_have_gradients(amsgrad):
    full, sliced, reference, ours = step_both(amsgrad, rows=slice(2, 4))
    initial = stacked_parameters()
    for a, b, start in zip(full, sliced, initial):
        assert torch.equal(a, b)
        assert not torch.equal(a[2:4], start[2:4])  # the active rows moved
        assert torch.equal(b[:2], start[:2]) and torch.equal(b[4:], start[4:])
    for a, b in zip(full, sliced):  # the same state layout as torch.optim.Adam, full-size
        assert reference.state[a].keys() == ours.state[b].keys()
        for key in reference.state[a]:
            assert torch.equal(reference.state[a][key], ours.state[b][key])


def test_rows_outside_the_active_ones_never_move_even_with_a_gradient():
    params = stacked_parameters()
    before = [p.detach().clone() for p in params]
    optimizer = ActiveRowsAdam(params, active_rows=lambda: slice(0, 2))
    for p in params:
        p.grad = torch.ones_like(p)
    optimizer.step()
    for p, b in zip(params, before):
        assert torch.equal(p[2:], b[2:]) and not torch.equal(p[:2], b[:2])


def test_refuses_settings_it_does_not_implement():
    optimizer = ActiveRowsAdam(stacked_parameters(), active_rows=lambda: slice(0, 1))
    optimizer.param_groups[0]["weight_decay"] = 0.1
    for p in optimizer.param_groups[0]["params"]:
        p.grad = torch.zeros_like(p)
    with pytest.raises(ValueError, match="weight decay"):
        optimizer.step()


@pytest.mark.parametrize("amsgrad", [True, False])
def test_the_fused_kernel_steps_like_torchs_fused_adam_up_to_rounding_and_leaves_other_rows_alone(amsgrad):
    # The fused kernel vectorises a row slice differently from the whole tensor, so the two agree
    # to rounding, not bit for bit; both also agree with the per-tensor loop to rounding.
    full, sliced, reference, ours = step_both(amsgrad, rows=slice(2, 4), fused=True)
    loop = step_both(amsgrad, rows=slice(2, 4))[1]
    initial = stacked_parameters()
    for a, b, c, start in zip(full, sliced, loop, initial):
        torch.testing.assert_close(b, a, rtol=1e-6, atol=1e-7)
        torch.testing.assert_close(b, c, rtol=1e-6, atol=1e-7)
        assert (b[2:4] - start[2:4]).abs().max() > 1e-3  # moved: 30 steps of lr 1e-3
        assert torch.equal(b[:2], start[:2]) and torch.equal(b[4:], start[4:])
    for a, b in zip(full, sliced):
        assert reference.state[a].keys() == ours.state[b].keys()
        for key in reference.state[a]:
            torch.testing.assert_close(ours.state[b][key], reference.state[a][key], rtol=1e-5, atol=1e-9)
