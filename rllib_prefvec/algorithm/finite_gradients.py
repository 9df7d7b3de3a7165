"""RLlib's ``TorchLearner.apply_gradients`` for its common case, with one finiteness check instead of two per tensor.

RLlib's method runs ``torch.isfinite(grad).all()`` over every gradient tensor before setting it,
and again before each optimizer's step. When every gradient is finite and no gradient scaler or
learning-rate scheduler is configured, all it then does is set the gradients and step the
optimizers. One total norm of the gradients is finite exactly when every entry is (a norm that
overflows counts as not finite, and RLlib's own method then decides), so one check can stand for
all of them: on PrefVeC's six stacked heads the per-tensor passes cost more than Adam itself
(``docs/design.md``), and without them the paper preset's SAC makes 1.08–1.25× the updates per
second (``docs/performance.md``).
"""

from __future__ import annotations

from typing import Callable, Sequence

import torch


def all_finite(grads: Sequence[torch.Tensor]) -> bool:
    """Whether every entry of ``grads`` is finite, from one total norm (torch's ``get_total_norm``, one device and dtype)."""
    grads = [grad for grad in grads if grad is not None]
    if not grads:
        return True
    return bool(torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads))).isfinite())


def apply_if_finite(learner, gradients_dict: dict, finite: Callable[[dict], bool]) -> bool:
    """Set ``gradients_dict`` and step ``learner``'s optimizers, as RLlib's method would, if ``finite(gradients_dict)``.

    Returns ``False`` without touching anything when the gradients are not finite or a gradient
    scaler or learning-rate scheduler is configured: the caller then runs RLlib's own
    ``apply_gradients``, with its NaN handling and warnings.
    """
    if learner._grad_scalers is not None or learner._lr_scheduler_classes is not None or not finite(gradients_dict):
        return False
    for param_ref, grad in gradients_dict.items():
        learner._params[param_ref].grad = grad
    for optimizer in learner._named_optimizers.values():
        optimizer.step()
    return True
