"""The preference-vector part of the env contract (docs/design.md, "Env contract"), shared by every env.

Every env emits the reward features of a transition in ``info["phi"]`` and a scalar reward
``phi · w``, where ``w`` is the env's current preference vector (``target_preference`` unless
``set_preference`` changed it).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np


def as_preference(w: Sequence[float] | np.ndarray, feature_names: Sequence[str]) -> np.ndarray:
    """Return ``w`` as a float64 vector after checking it fits ``feature_names``.

    Args:
        w: the preference vector, one weight per reward feature.
        feature_names: names of the env's reward features, in order.

    Raises:
        ValueError: if ``w`` has the wrong length or holds NaN/inf.
    """
    vector = np.asarray(w, dtype=np.float64)
    if vector.shape != (len(feature_names),):
        raise ValueError(
            f"preference vector must have one weight per reward feature {tuple(feature_names)}, "
            f"i.e. shape ({len(feature_names)},); got shape {vector.shape}"
        )
    if not np.all(np.isfinite(vector)):
        raise ValueError(f"preference vector must be finite; got {vector.tolist()}")
    return vector


class PreferenceMixin:
    """Holds the env's preference vector and turns reward features into the scalar reward.

    Subclasses set ``feature_names`` and ``target_preference`` and call
    ``_init_preference(preference, target_preference)`` in ``__init__``.
    """

    feature_names: tuple[str, ...]
    target_preference: np.ndarray

    def _init_preference(self, preference: Sequence[float] | None,
                         target_preference: Sequence[float] | None = None) -> None:
        """Check and set ``w`` (default ``w_T``) and, if given, this env's own ``w_T``.

        A run's ``w_T`` (e.g. Merge's collision weight −100, −1000 or −1e6, the paper's Fig. 2c) is
        what PrefVeC's curriculum ends at and what the baselines' scalar reward uses.
        """
        target = self.target_preference if target_preference is None else target_preference
        self.target_preference = as_preference(target, self.feature_names)
        self.preference = self.target_preference.copy()
        if preference is not None:
            self.set_preference(preference)

    def set_preference(self, w: Sequence[float] | np.ndarray) -> None:
        """Set the preference vector ``w`` used for the scalar reward ``phi · w``."""
        self.preference = as_preference(w, self.feature_names)

    def scalar_reward(self, phi: np.ndarray) -> float:
        """The scalar reward of a transition with reward features ``phi``."""
        return float(np.dot(phi, self.preference))
