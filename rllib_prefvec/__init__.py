"""rllib_prefvec: PrefVeC (successor-feature preference-vector curriculum) on Ray RLlib.

Importing the package registers its gymnasium environments; it does not import Ray, so the pure
maths modules stay fast to import and test.
"""

from rllib_prefvec import envs  # noqa: F401  (registers the gymnasium envs)

__version__ = "0.1.0"
