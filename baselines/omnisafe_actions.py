"""How OmniSafe's actions become the envs' discrete ones (docs/design.md, "Baselines").

OmniSafe 0.5.0's own actors are Gaussian, over a ``Box(-1, 1)``: ``"ordinal"`` envs (Intersection,
Merge: slower / keep / faster) get a 1-D action cut at ±1/3, ``"argmax"`` envs (GridWorld's five
moves) an n-D action read by argmax. The categorical actor of ``baselines.omnisafe_categorical``
(the "paper" preset) samples the discrete action itself. Pure functions: no OmniSafe import.
"""

from __future__ import annotations

from typing import Any

import numpy as np

ORDINAL_THRESHOLD = 1.0 / 3.0
ORDINAL, ARGMAX = "ordinal", "argmax"
# How each env's Discrete actions are read from OmniSafe's Box action.
ACTION_KINDS: dict[str, str] = {"gridworld": ARGMAX, "intersection": ORDINAL, "merge": ORDINAL}


def box_action_dim(kind: str, num_actions: int) -> int:
    """Size of the Box action that encodes ``num_actions`` discrete actions of mapping ``kind``."""
    if kind == ORDINAL:
        if num_actions != 3:
            raise ValueError(f"the ordinal mapping cuts [-1, 1] at ±1/3 into 3 actions; got num_actions={num_actions}")
        return 1
    if kind == ARGMAX:
        if num_actions < 1:
            raise ValueError(f"num_actions must be >= 1; got {num_actions}")
        return num_actions
    raise ValueError(f"unknown action mapping {kind!r}; choose {ORDINAL!r} or {ARGMAX!r}")


def _finite_array(action: Any, size: int) -> np.ndarray:
    array = np.asarray(action)
    if not np.issubdtype(array.dtype, np.floating):
        array = array.astype(np.float64)
    array = array.reshape(-1)
    if array.shape != (size,):
        raise ValueError(f"expected a Box action of {size} value(s); got shape {np.shape(action)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"Box action must be finite; got {array.tolist()}")
    return array


def ordinal_box_to_discrete(action: Any) -> int:
    """Ordinal action of a 1-D Box action: ``a < -1/3`` → 0, ``|a| <= 1/3`` → 1, ``a > 1/3`` → 2.

    Values outside [-1, 1] are allowed (OmniSafe's Gaussian actor does not clip its samples); the
    boundaries ±1/3 belong to the middle action, compared in the action's own float precision so
    that a float32 ``1/3`` is on the boundary too.

    :param action: a scalar or an array holding one value.
    """
    value = _finite_array(action, 1)[0]
    threshold = value.dtype.type(ORDINAL_THRESHOLD)
    if value < -threshold:
        return 0
    if value > threshold:
        return 2
    return 1


def argmax_box_to_discrete(action: Any, num_actions: int) -> int:
    """Discrete action of an n-D Box action: the index of its largest value (ties: the lowest index).

    :param action: an array of ``num_actions`` values.
    :param num_actions: number of discrete actions.
    """
    return int(np.argmax(_finite_array(action, num_actions)))


def box_to_discrete(action: Any, kind: str, num_actions: int) -> int:
    """Discrete action encoded by a Box ``action`` under mapping ``kind``.

    :param action: the Box action (numpy array, list or scalar).
    :param kind: ``"ordinal"`` (1-D, cut at ±1/3) or ``"argmax"`` (n-D, argmax).
    :param num_actions: number of discrete actions of the env.
    """
    box_action_dim(kind, num_actions)
    if kind == ORDINAL:
        return ordinal_box_to_discrete(action)
    return argmax_box_to_discrete(action, num_actions)


def categorical_to_discrete(action: Any, num_actions: int) -> int:
    """Discrete action of a categorical actor ("paper"): one integral value in [0, num_actions).

    :param action: an integer, or an array / tensor holding one (OmniSafe passes the actor's sample
        as a one-element tensor; integral floats are accepted, as its buffers store float32).
    :param num_actions: number of discrete actions of the env.
    """
    array = np.asarray(action).reshape(-1)
    if array.shape != (1,) or array.dtype == np.bool_ or not np.issubdtype(array.dtype, np.number):
        raise ValueError(f"expected one integer action; got {action!r}")
    value = array[0]
    if not np.isfinite(value) or value != np.floor(value) or not 0 <= value < num_actions:
        raise ValueError(f"a categorical action must be an integer in [0, {num_actions}); got {value!r}")
    return int(value)
