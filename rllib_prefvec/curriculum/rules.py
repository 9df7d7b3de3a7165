"""The preference-vector curriculum of PrefVeC (paper §V, docs/design.md): pure maths, no Ray.

Incremental Magnitude Curriculum (IMC): the components of the target preference ``w_T`` are
raised one magnitude group at a time, smallest first. The dynamic rule (PrefVeC_D, Eqs. 7–10)
chooses how far to raise the current group. It has two readings, both here:

- ``published_step`` / ``next_preference_published`` (``rule="published"``, the default): Eq. 10
  with signed values, as the authors' code evaluates it (``model_prefvec/model.py``,
  ``FastRLWrapper.calculate_min_changes`` and ``select_min_value_from_list``;
  ``model_prefvec/preferences.py``, ``CLPreferenceSelector.set_new_value``). It takes few, large
  steps: on GridWorld w_collision 0 → −250 … −573 (or straight to −1000) → −1000.
- ``min_switch_deltas`` / ``next_preference`` (``rule="rho_fraction"``): Eq. 7 read as "a fraction
  ρ of the visited states changes its greedy action". It takes many small steps.

Every function accepts numpy arrays or torch tensors and returns the same kind.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rllib_prefvec._arrays import check_feature_width, like, to_numpy

DEFAULT_EPSILON = 1e-3


def imc_groups(w_target: Any) -> list[list[int]]:
    """Component indices of ``w_target`` grouped by ascending magnitude ``|w_T^j|``.

    Components of equal magnitude form one group (they move together); zero-weight components
    form no group. Example: ``[-1000, 1, 1] -> [[1, 2], [0]]``.
    """
    w = to_numpy(w_target, "w_target", 1)
    magnitudes = np.abs(w)
    groups = []
    for magnitude in np.unique(magnitudes[magnitudes > 0]):  # np.unique sorts ascending
        groups.append([int(j) for j in np.flatnonzero(magnitudes == magnitude)])
    return groups


def initial_preference(w_target: Any):
    """Task 1 of the IMC: the lowest-magnitude group at its target values, every other component 0."""
    w = to_numpy(w_target, "w_target", 1)
    groups = imc_groups(w)
    if not groups:
        raise ValueError("w_target must have at least one non-zero component")
    first = np.zeros_like(w)
    first[groups[0]] = w[groups[0]]
    return like(first, w_target)


def current_group(w: np.ndarray, w_target: np.ndarray) -> list[int] | None:
    """The first IMC group of ``w_target`` not yet at its target in ``w``; None when ``w == w_T``."""
    for group in imc_groups(w_target):
        if not np.array_equal(w[group], w_target[group]):
            return group
    return None


def _check_rho(rho: float) -> None:
    if not (isinstance(rho, (int, float)) and 0.0 < rho <= 1.0):
        raise ValueError(f"rho must be in (0, 1]; got {rho!r}")


def _states(psi: Any, w: Any, other: Any, other_name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``psi`` (N ≥ 1, A, d), ``w`` and ``other`` (both (d,)) as checked float64 arrays."""
    psi_np = to_numpy(psi, "psi", 3)
    w_np = to_numpy(w, "w", 1)
    other_np = to_numpy(other, other_name, 1)
    d = psi_np.shape[2]
    check_feature_width("w", w_np, d)
    check_feature_width(other_name, other_np, d)
    if len(psi_np) == 0:
        raise ValueError("psi must hold at least one state")
    return psi_np, w_np, other_np


def _gaps_and_rates(psi: np.ndarray, w: np.ndarray, u: np.ndarray,
                    gap_weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per state and action: gap ``(ψ(a_o) − ψ(a))·gap_weights`` (default ``w``: ≥ 0), rate
    ``(ψ(a) − ψ(a_o))·u``, and ``a_o = argmax_a ψ(a)·w``."""
    q = psi @ w  # (N, A)
    rows = np.arange(len(q))
    greedy = np.argmax(q, axis=1)
    gapped = q if gap_weights is None else psi @ gap_weights
    gap = gapped[rows, greedy][:, None] - gapped
    rate = (psi - psi[rows, greedy][:, None, :]) @ u
    return gap, rate, greedy


def min_switch_deltas(psi: Any, w: Any, direction: Any):
    """Per state, the smallest step ``δ`` along ``direction`` that changes the greedy action (Eq. 10).

    With ``a_o = argmax_a ψ(s,a)·w``, an action ``a' ≠ a_o`` overtakes ``a_o`` once
    ``δ > g / c`` with gap ``g = (ψ(s,a_o) − ψ(s,a'))·w ≥ 0`` and rate
    ``c = (ψ(s,a') − ψ(s,a_o))·direction``; only ``c > 0`` can overtake.

    Args:
        psi: successor features, shape (N, A, d).
        w: current preference, shape (d,).
        direction: direction ``u`` of the change, shape (d,).

    Returns:
        ``δ*_s``, shape (N,); ``+inf`` where no action can ever overtake (Eq. 10's zero and
        wrong-sign denominators).
    """
    psi_np = to_numpy(psi, "psi", 3)
    if len(psi_np) == 0:
        return like(np.zeros(0), psi)
    psi_np, w_np, u = _states(psi_np, w, direction, "direction")
    gap, rate, greedy = _gaps_and_rates(psi_np, w_np, u)
    rows = np.arange(len(gap))
    can_overtake = rate > 0
    can_overtake[rows, greedy] = False
    ratios = np.full(gap.shape, np.inf)
    np.divide(gap, rate, out=ratios, where=can_overtake)
    deltas = ratios.min(axis=1, initial=np.inf)
    return like(deltas, psi)


def next_preference(psi: Any, w: Any, w_target: Any, rho: float, epsilon: float = DEFAULT_EPSILON):
    """The next task's preference by the dynamic rule (Eqs. 7–10), generalised to any d and sign.

    Raises the current IMC group ``G`` (the first not at target) along ``u_j = sign(w_T^j)``,
    ``j ∈ G``, by ``δ = L[⌈ρN⌉ − 1] + ε``, where ``L`` is the ascending list of finite
    ``min_switch_deltas`` over the N states; if fewer than ``⌈ρN⌉`` states can switch at all, ``G``
    jumps straight to its target. Components that reach or pass ``|w_T^j|`` are set to ``w_T^j``.

    Args:
        psi: the finished task's online successor features on N sampled states, shape (N, A, d).
        w: the finished task's preference, shape (d,).
        w_target: the target preference ``w_T``, shape (d,).
        rho: fraction of states whose greedy action should change, in (0, 1]. Paper: 0.1.
        epsilon: margin added to the chosen ``δ`` so the inequality holds. Paper: 1e-3.

    Returns:
        ``w_{i+1}``, shape (d,); ``w_T`` itself once every group is at target.
    """
    _check_rho(rho)
    if not (math.isfinite(epsilon) and epsilon >= 0.0):
        raise ValueError(f"epsilon must be finite and >= 0; got {epsilon!r}")
    psi_np, w_np, target = _states(psi, w, w_target, "w_target")
    d = psi_np.shape[2]

    group = current_group(w_np, target)
    if group is None:
        return like(target.copy(), w_target)
    direction = np.zeros(d)
    direction[group] = np.sign(target[group])

    deltas = min_switch_deltas(psi_np, w_np, direction)
    finite = np.sort(deltas[np.isfinite(deltas)])
    n = math.ceil(rho * len(deltas))
    following = w_np.copy()
    if n <= len(finite):
        following = w_np + (finite[n - 1] + epsilon) * direction
    else:
        following[group] = target[group]
    reached = [j for j in group if abs(following[j]) >= abs(target[j])]
    following[reached] = target[reached]
    return like(following, w_target)


RULES = ("published", "rho_fraction")
# What the published rule's gap (ψ(a_o) − ψ(a))·w reads: every feature (Eq. 8), or what the
# authors' code reads, which was written for two features.
GAPS = ("all_features", "first_two_features")


def published_gap_weights(w: Any, gap: str = "all_features") -> np.ndarray | None:
    """The weights of the published rule's gap: None for ``w`` itself (``"all_features"``, Eq. 8).

    ``"first_two_features"`` is what the authors' code computes (``model_prefvec/model.py``,
    ``FastRLWrapper.calculate_min_changes``: ``kl * w[0] + sf_12 - sf_22`` from features 0 and 1
    only): ``w_0`` on feature 0, 1 on feature 1 and 0 on every other, whatever their weights. With
    two features and ``w_1 = 1`` (GridWorld, Merge) that is ``w`` itself; on Intersection it leaves
    the arrival feature out.
    """
    if gap not in GAPS:
        raise ValueError(f"gap must be one of {GAPS}; got {gap!r}")
    w_np = to_numpy(w, "w", 1)
    if gap == "all_features" or len(w_np) < 2:
        return None
    weights = np.zeros(len(w_np))
    weights[0], weights[1] = w_np[0], 1.0
    return None if np.array_equal(weights, w_np) else weights


def published_step(psi: Any, w: Any, direction: Any, rho: float, gap: str = "all_features") -> float:
    """The signed step of the published dynamic rule along ``direction`` (Eq. 10 as the authors' code computes it).

    Per state s, with ``a_o = argmax_a ψ(s,a)·w``, gap ``g_a = (ψ(s,a_o) − ψ(s,a))·w ≥ 0`` and rate
    ``c_a = (ψ(s,a) − ψ(s,a_o))·direction``, action ``a`` ties with ``a_o`` at the step ``g_a / c_a``
    (positive: towards the target). The published code keeps, per state, the *largest* such step
    (its ``min`` over signed changes of w; the last action to overtake), sorts the states' values
    and takes the one at index ``int(N·ρ) + 1`` from the largest. Its division edge cases are kept:
    ``c_a = 0`` with ``g_a > 0`` is an infinite step (its −inf), ``c_a = 0`` with ``g_a = 0`` (and
    ``a_o`` itself) never counts (its NaN, set to +inf). If the chosen step is not positive, the
    smallest non-negative step of the list is used instead (its "last negative entry"); if there is
    none (or it is 0), the result is ≤ 0, which the caller treats as "repeat the previous task".

    Args:
        psi: the finished task's online successor features on N sampled states, shape (N, A, d).
        w: the finished task's preference, shape (d,).
        direction: unit direction ``u`` of the group being raised (``sign(w_T^j)`` on the group), shape (d,).
        rho: the published code's ρ, in (0, 1]. Paper: 0.1.
        gap: the features the gap reads (``published_gap_weights``): ``"all_features"`` (Eq. 8)
            or ``"first_two_features"`` (the authors' code; a gap may then be negative).

    Returns:
        The step along ``direction``: > 0 (maybe ``inf``) to move, ≤ 0 to repeat the task.
    """
    _check_rho(rho)
    psi_np, w_np, u = _states(psi, w, direction, "direction")
    gap, rate, greedy = _gaps_and_rates(psi_np, w_np, u, published_gap_weights(w_np, gap))
    rows = np.arange(len(gap))
    steps = np.full(gap.shape, -np.inf)  # "never": the published NaN -> +inf change
    moving = rate != 0
    np.divide(gap, rate, out=steps, where=moving)
    steps[~moving & (gap > 0)] = np.inf  # g / 0 with g > 0: the published -inf change
    steps[rows, greedy] = -np.inf
    per_state = np.sort(steps.max(axis=1))[::-1]  # descending = the published ascending signed changes

    index = min(int(len(per_state) * rho) + 1, len(per_state) - 1)
    step = float(per_state[index])
    if step > 0:
        return step
    not_negative = per_state[per_state >= 0]
    return float(not_negative[-1]) if len(not_negative) else step


def next_preference_published(psi: Any, w: Any, w_target: Any, rho: float, gap: str = "all_features"):
    """The next task's preference by the published dynamic rule; ``w`` itself means "repeat the task".

    Raises the current IMC group ``G`` along ``u_j = sign(w_T^j)``, ``j ∈ G``, by
    ``published_step``; components that reach or pass ``|w_T^j|`` are set to ``w_T^j`` (the
    published ``max(w_prev + change, w_T)``). A step ≤ 0 returns ``w`` unchanged: the published code
    then trains the previous task again.

    Args:
        psi: the finished task's online successor features on N sampled states, shape (N, A, d).
        w: the finished task's preference, shape (d,).
        w_target: the target preference ``w_T``, shape (d,).
        rho: in (0, 1]. Paper: 0.1.
        gap: the features ``published_step``'s gap reads: ``"all_features"`` or ``"first_two_features"``.

    Returns:
        ``w_{i+1}``, shape (d,): ``w_T`` once every group is at target.
    """
    w_np = to_numpy(w, "w", 1)
    target = to_numpy(w_target, "w_target", 1)
    check_feature_width("w_target", target, len(w_np))
    group = current_group(w_np, target)
    if group is None:
        return like(target.copy(), w_target)
    direction = np.zeros(len(w_np))
    direction[group] = np.sign(target[group])
    step = published_step(psi, w_np, direction, rho, gap)
    following = w_np.copy()
    if step > 0:
        following = w_np + min(step, np.finfo(np.float64).max) * direction
        reached = [j for j in group if abs(following[j]) >= abs(target[j])]
        following[reached] = target[reached]
    return like(following, w_target)
