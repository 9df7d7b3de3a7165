"""Import OmniSafe 0.5.0 beside ray[rllib] and highway-env (docs/design.md, "Other libraries' pitfalls").

OmniSafe is installed with ``pip install --no-deps omnisafe==0.5.0`` because its pins
(safety-gymnasium → gymnasium 0.28.1, pygame 2.1.0, pandas 2.0.3) do not install on Python 3.11.
``import omnisafe`` still imports ``safety_gymnasium`` unconditionally, though it only uses it
inside its own Safety-Gymnasium env classes, which we never build. When the real package is
absent, ``import_omnisafe`` puts a stand-in module in its place whose ``make`` functions raise.
"""

from __future__ import annotations

import importlib.util
import sys
import types

STAND_IN_MESSAGE = (
    "safety-gymnasium is not installed: rllib_prefvec runs OmniSafe only on its own CMDP adapters "
    "(see baselines/omnisafe_compat.py); Safety-Gymnasium tasks are not available here"
)


def _unavailable(*args, **kwargs):
    raise ModuleNotFoundError(STAND_IN_MESSAGE)


def install_safety_gymnasium_stand_in() -> bool:
    """Put a stand-in ``safety_gymnasium`` in ``sys.modules`` unless the real one is importable.

    Returns True when the stand-in was installed (now or earlier), False when the real package is used.
    """
    existing = sys.modules.get("safety_gymnasium")
    if existing is not None:
        return getattr(existing, "__rllib_prefvec_stand_in__", False)
    if importlib.util.find_spec("safety_gymnasium") is not None:
        return False
    package = types.ModuleType("safety_gymnasium", doc=STAND_IN_MESSAGE)
    vector = types.ModuleType("safety_gymnasium.vector", doc=STAND_IN_MESSAGE)
    package.__rllib_prefvec_stand_in__ = True
    package.make = _unavailable
    vector.make = _unavailable
    package.vector = vector
    sys.modules["safety_gymnasium"] = package
    sys.modules["safety_gymnasium.vector"] = vector
    return True


def import_omnisafe() -> types.ModuleType:
    """Import and return ``omnisafe``, with the stand-in in place where needed.

    Raises:
        ModuleNotFoundError: with the install command, when OmniSafe is not installed.
    """
    if importlib.util.find_spec("omnisafe") is None:
        raise ModuleNotFoundError(
            "OmniSafe is not installed; run `make install` (it installs omnisafe==0.5.0 with --no-deps "
            "and its runtime needs from the `omnisafe` extra)"
        )
    install_safety_gymnasium_stand_in()
    import omnisafe

    return omnisafe
