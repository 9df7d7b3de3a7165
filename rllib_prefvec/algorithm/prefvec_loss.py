"""The successor-feature TD loss of PrefVeC (paper Eq. 11, docs/design.md): pure torch, no Ray.

For a batch of transitions of the active task with preference ``w``:

    a*      = argmax_a ψ_target(s', a)·w
    target  = φ + γ (1 − terminated) ψ_target(s', a*)
    δ       = target − ψ(s, a)                                 per feature, shape (B, d)
    loss    = sum_b (or mean_b)  IS-weight_b · Σ_j ℓ(δ_bj)

ℓ is ``"squared"`` (δ², the published code's ``FastRLWrapper.calculate_loss_tderror``, summed
over the batch), ``"mse"`` (½δ²) or ``"huber"``.
"""

from __future__ import annotations

from typing import Tuple

import torch

TD_LOSSES = ("squared", "mse", "huber")
LOSS_REDUCTIONS = ("sum", "mean")


def successor_features_td_loss(
    psi: torch.Tensor,
    actions: torch.Tensor,
    phi: torch.Tensor,
    psi_target_next: torch.Tensor,
    terminateds: torch.Tensor,
    w: torch.Tensor,
    gamma: float,
    weights: torch.Tensor | None = None,
    td_loss: str = "huber",
    reduction: str = "mean",
) -> Tuple[torch.Tensor, torch.Tensor]:
    """The loss and the per-feature TD errors δ of a batch.

    Args:
        psi: online ψ(s, ·) of the active head, shape (B, A, d).
        actions: actions taken, shape (B,).
        phi: reward features of each transition, shape (B, d).
        psi_target_next: target ψ(s', ·) of the active head, shape (B, A, d).
        terminateds: True where the target must not bootstrap from s', shape (B,).
        w: the active task's preference, shape (d,).
        gamma: discount factor.
        weights: prioritized-replay importance-sampling weights, shape (B,); None for ones.
        td_loss: ``"squared"`` (δ²), ``"mse"`` (½δ²) or ``"huber"`` (smooth L1 with δ=1) per feature.
        reduction: ``"sum"`` (the published code) or ``"mean"`` over the batch.

    Returns:
        ``(loss, td)`` with ``td`` = target − ψ(s, a), shape (B, d), detached.
    """
    if td_loss not in TD_LOSSES:
        raise ValueError(f"td_loss must be one of {TD_LOSSES}; got {td_loss!r}")
    if reduction not in LOSS_REDUCTIONS:
        raise ValueError(f"reduction must be one of {LOSS_REDUCTIONS}; got {reduction!r}")
    batch = torch.arange(psi.shape[0], device=psi.device)
    psi_taken = psi[batch, actions.long()]  # (B, d)
    with torch.no_grad():
        best_next = (psi_target_next @ w).argmax(dim=-1)  # (B,)
        bootstrap = psi_target_next[batch, best_next]  # (B, d)
        not_done = 1.0 - terminateds.float().unsqueeze(-1)
        target = phi + gamma * not_done * bootstrap
    difference = psi_taken - target
    if td_loss == "huber":
        per_feature = torch.nn.functional.smooth_l1_loss(psi_taken, target, reduction="none", beta=1.0)
    elif td_loss == "mse":
        per_feature = 0.5 * difference.pow(2)
    else:
        per_feature = difference.pow(2)
    per_transition = per_feature.sum(dim=-1)
    if weights is not None:
        per_transition = per_transition * weights
    loss = per_transition.sum() if reduction == "sum" else per_transition.mean()
    return loss, (-difference).detach()
