"""Input checks shared by the pure maths modules: numpy or torch in, the same kind out.

No Ray and no torch import: a torch tensor is recognised by its type's module, and converted only
when it arrives.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def is_torch(x: Any) -> bool:
    """True for a ``torch.Tensor``, without importing torch."""
    return type(x).__module__.split(".")[0] == "torch"


def to_numpy(x: Any, name: str, ndim: int) -> np.ndarray:
    """``x`` as a float64 numpy array of ``ndim`` dimensions with only finite values.

    Raises:
        ValueError: naming ``name``, on a wrong number of dimensions or on NaN/inf.
    """
    array = x.detach().cpu().double().numpy() if is_torch(x) else np.asarray(x, dtype=np.float64)
    if array.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimension(s); got shape {tuple(array.shape)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite; it holds NaN or inf")
    return array


def check_feature_width(name: str, vector: np.ndarray, d: int) -> None:
    """Raise ValueError unless ``vector`` has shape (d,)."""
    if vector.shape != (d,):
        raise ValueError(f"{name} must have shape ({d},) to match {d} reward features; got {tuple(vector.shape)}")


def like(result: np.ndarray, template: Any):
    """``result`` as a tensor on ``template``'s device when ``template`` is a tensor, else as is."""
    if not is_torch(template):
        return result
    import torch

    dtype = torch.int64 if np.issubdtype(result.dtype, np.integer) else template.dtype
    return torch.as_tensor(result, dtype=dtype, device=template.device)
