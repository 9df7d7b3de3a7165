"""highway-env's IDM vehicles with ``np.clip`` answering scalars in Python: the same decisions, faster.

highway-env's vehicle models call ``np.clip`` ~950 times per Intersection step on Python and numpy
scalars, at a few µs each. ``FastIDMVehicle`` runs highway-env's own functions (their code
objects, not a copy of their source) with ``np`` resolving to numpy's namespace in which ``clip``
handles those scalars in Python, with numpy's value and type. ``rllib_prefvec.envs.highway_speedups``
uses it for the fast Intersection's other vehicles; ``tests/test_highway_speedups.py`` checks the
clip against ``np.clip`` on every special value and the whole env against stock highway-env.
"""

from __future__ import annotations

import types
from typing import Any, Callable

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle

_INTEGERS = (int, np.int64)
_SCALARS = frozenset({float, np.float64, int, np.int64})
_NUMPY_CLIP = np.clip


def clip_scalars_like_numpy(a: Any, a_min: Any, a_max: Any, out: Any = None, **kwargs: Any) -> Any:
    """``np.clip``, with Python/numpy float and int scalars clipped in Python: numpy's value and type.

    highway-env's vehicle models call ``np.clip`` ~950 times per Intersection step on scalars, at a
    few µs each. numpy keeps a NaN ``a``, takes a NaN bound, and keeps ``a`` when it equals a bound
    (``np.clip(-0.0, 0.0, 1.0)`` is ``-0.0``); the comparisons below do the same, and the result
    is ``np.int64`` for integers, else ``np.float64``, as numpy returns (NEP 50).
    ``tests/test_highway_speedups.py`` checks every combination of special values against numpy.
    Arrays, other dtypes and ``out=`` go to numpy.
    """
    if out is None and not kwargs and type(a) in _SCALARS and type(a_min) in _SCALARS and type(a_max) in _SCALARS:
        value = a if (a != a or a >= a_min) else a_min
        value = value if (value != value or value <= a_max) else a_max
        integral = type(a) in _INTEGERS and type(a_min) in _INTEGERS and type(a_max) in _INTEGERS
        return np.int64(value) if integral else np.float64(value)
    return _NUMPY_CLIP(a, a_min, a_max, out=out, **kwargs)


# numpy as the vehicle models see it: numpy's own namespace with the scalar clip.
_NUMPY_WITH_SCALAR_CLIP = types.ModuleType("numpy")
_NUMPY_WITH_SCALAR_CLIP.__dict__.update(np.__dict__)
_NUMPY_WITH_SCALAR_CLIP.clip = clip_scalars_like_numpy
_REBOUND_GLOBALS: dict[str, dict[str, Any]] = {}


def _with_scalar_clip(function: Callable) -> Callable:
    """highway-env's own ``function`` (its code object, not a copy of its source), resolving ``np``
    to ``_NUMPY_WITH_SCALAR_CLIP``. Its other globals are a snapshot of its module's at import."""
    namespace = _REBOUND_GLOBALS.setdefault(
        function.__module__, {**function.__globals__, "np": _NUMPY_WITH_SCALAR_CLIP})
    rebound = types.FunctionType(function.__code__, namespace, function.__name__, function.__defaults__,
                                 function.__closure__)
    rebound.__kwdefaults__, rebound.__qualname__ = function.__kwdefaults__, function.__qualname__
    rebound.__doc__, rebound.__wrapped__ = function.__doc__, function
    return rebound


class FastIDMVehicle(IDMVehicle):
    """highway-env's ``IDMVehicle`` whose three methods with scalar ``np.clip`` calls clip in Python.

    ``act`` and ``acceleration`` (``IDMVehicle``'s) and ``steering_control`` (``ControlledVehicle``'s)
    are highway-env's functions rebound by ``_with_scalar_clip``; they call each other through
    ``self``, so an IDM vehicle's whole decision runs on them. They make ~97 % of a step's clips.
    """

    act = _with_scalar_clip(IDMVehicle.act)
    acceleration = _with_scalar_clip(IDMVehicle.acceleration)
    steering_control = _with_scalar_clip(ControlledVehicle.steering_control)
