"""rllib_prefvec: PrefVeC (successor-feature preference-vector curriculum) on Ray RLlib.

Importing the package registers its gymnasium environments; it does not import Ray, so the pure
maths modules stay fast to import and test.
"""

import logging

from rllib_prefvec import envs  # noqa: F401  (registers the gymnasium envs)
from rllib_prefvec.harness.library_evaluation import evaluate

__version__ = "0.2.0"


class _WithoutRLModuleConfigNotice(logging.Filter):
    """Drops RLlib 2.61's ``RLModule(config=...)`` deprecation notice.

    RLlib builds its own deprecated ``RLModuleConfig`` inside every ``RLModule.__init__`` and logs
    the notice once per process, for its own modules too: nothing a user passes causes it or can
    avoid it, so it only buries the lines that matter.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        return "RLModule(config=[RLModuleConfig object])" not in record.getMessage()


logging.getLogger("ray._common.deprecation").addFilter(_WithoutRLModuleConfigNotice())

__all__ = ["PrefVeC", "PrefVeCConfig", "evaluate"]


def __getattr__(name: str):
    # PrefVeC and PrefVeCConfig import Ray; load them on first use so that `import rllib_prefvec`
    # (and the pure maths modules under it) stay light.
    if name in ("PrefVeC", "PrefVeCConfig"):
        from rllib_prefvec.algorithm import prefvec

        return getattr(prefvec, name)
    raise AttributeError(f"module 'rllib_prefvec' has no attribute {name!r}")
