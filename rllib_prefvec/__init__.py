"""rllib_prefvec: PrefVeC (successor-feature preference-vector curriculum) on Ray RLlib.

Importing the package registers its gymnasium environments; it does not import Ray, so the pure
maths modules stay fast to import and test.
"""

from rllib_prefvec import envs  # noqa: F401  (registers the gymnasium envs)
from rllib_prefvec.harness.library_evaluation import evaluate

__version__ = "0.2.0"

__all__ = ["PrefVeC", "PrefVeCConfig", "evaluate"]


def __getattr__(name: str):
    # PrefVeC and PrefVeCConfig import Ray; load them on first use so that `import rllib_prefvec`
    # (and the pure maths modules under it) stay light.
    if name in ("PrefVeC", "PrefVeCConfig"):
        from rllib_prefvec.algorithm import prefvec

        return getattr(prefvec, name)
    raise AttributeError(f"module 'rllib_prefvec' has no attribute {name!r}")
