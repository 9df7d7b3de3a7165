"""Generalised policy improvement and wPER priorities (paper Eqs. 6, 12, 13): pure maths, no Ray.

Both functions accept numpy arrays or torch tensors and return the same kind; on torch they stay
on the tensor's device (they run on the learner's and env runners' hot paths).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rllib_prefvec._arrays import is_torch, to_numpy

PRIORITY_MODES = ("weighted", "unweighted")
# How the per-feature errors become one number (``sf_priorities``'s ``combine``).
PRIORITY_COMBINES = ("magnitudes", "signed", "published")


def _check_shapes(name: str, x: Any, ndim: int, w: Any) -> None:
    if len(x.shape) != ndim:
        raise ValueError(f"{name} must have {ndim} dimension(s); got shape {tuple(x.shape)}")
    if tuple(w.shape) != (x.shape[-1],):
        raise ValueError(f"w must have shape ({x.shape[-1]},) to match {name}'s last dimension; got {tuple(w.shape)}")


def _check_finite(name: str, x: Any) -> None:
    finite = bool(x.isfinite().all()) if is_torch(x) else bool(np.all(np.isfinite(x)))
    if not finite:
        raise ValueError(f"{name} must be finite; it holds NaN or inf")


def gpi_actions(psi: Any, w: Any):
    """GPI action per state: ``argmax_a max_k ψ_k(s, a)·w`` (Eq. 6).

    Args:
        psi: successor features of K policies, shape (K, B, A, d).
        w: the preference to act under, shape (d,) (``w_T`` at evaluation; any w for GPE).

    Returns:
        Action indices, shape (B,), int64.
    """
    if not is_torch(psi):
        psi, w = to_numpy(psi, "psi", 4), to_numpy(w, "w", 1)
    _check_shapes("psi", psi, 4, w)
    _check_finite("psi", psi)
    _check_finite("w", w)
    if is_torch(psi):
        w = w.to(dtype=psi.dtype, device=psi.device) if is_torch(w) else psi.new_tensor(np.asarray(w))
        return (psi @ w).amax(dim=0).argmax(dim=-1)
    return (psi @ w).max(axis=0).argmax(axis=-1).astype(np.int64)


def sf_priorities(td: Any, w: Any, mode: str = "weighted", combine: str = "magnitudes"):
    """Replay priority of each transition from its per-feature TD errors ``δ_j``.

    ``mode`` says whether the errors are weighted by the active task's ``w`` (wPER, Eq. 12) or not
    (PER, Eq. 13); ``combine`` how they are summed:

    ============== ========================= ====================
    ``combine``     ``"weighted"``            ``"unweighted"``
    ============== ========================= ====================
    ``magnitudes``  ``Σ_j |w_j δ_j|``         ``Σ_j |δ_j|``
    ``signed``      ``|Σ_j w_j δ_j|``         ``|Σ_j δ_j|``
    ``published``   ``|Σ_j w_j |δ_j||``       ``|Σ_j δ_j|``
    ============== ========================= ====================

    ``signed`` is Eqs. 12 and 13 as printed (the magnitude of the summed error; weighted, the TD
    error of Q = ψ·w). ``published`` is what the authors' code computes
    (``model_prefvec/model.py``: ``calculate_loss_tderror``): the errors' magnitudes summed with
    the signed weights, so a negative collision weight subtracts the collision error from the
    others. ``magnitudes`` (this project's default) never lets one feature's error cancel another's.

    Args:
        td: per-feature TD errors, shape (B, d).
        w: the active task's preference, shape (d,).
        mode: ``"weighted"`` or ``"unweighted"``.
        combine: ``"magnitudes"``, ``"signed"`` or ``"published"``.

    Returns:
        Priorities, shape (B,).
    """
    if mode not in PRIORITY_MODES:
        raise ValueError(f"mode must be one of {PRIORITY_MODES}; got {mode!r}")
    if combine not in PRIORITY_COMBINES:
        raise ValueError(f"combine must be one of {PRIORITY_COMBINES}; got {combine!r}")
    if not is_torch(td):
        td, w = to_numpy(td, "td", 2), to_numpy(w, "w", 1)
    _check_shapes("td", td, 2, w)
    _check_finite("td", td)
    _check_finite("w", w)
    if is_torch(td):
        w = w.to(dtype=td.dtype, device=td.device) if is_torch(w) else td.new_tensor(np.asarray(w))
    if mode == "unweighted":
        summed = abs(td).sum(-1) if combine == "magnitudes" else abs(td.sum(-1))
    elif combine == "magnitudes":
        summed = abs(td * w).sum(-1)
    elif combine == "signed":
        summed = abs((td * w).sum(-1))
    else:
        summed = abs((abs(td) * w).sum(-1))
    return summed
