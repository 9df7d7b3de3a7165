"""OmniSafe 0.5.0 imports beside ray[rllib] through the compatibility module (docs/design.md, "Other libraries' pitfalls")."""

import subprocess
import sys

import pytest

PROBE = """
import sys
from baselines.omnisafe_compat import import_omnisafe, STAND_IN_MESSAGE
omnisafe = import_omnisafe()
assert omnisafe.__version__ == "0.5.0", omnisafe.__version__
assert hasattr(omnisafe, "Agent")
from omnisafe.envs.core import CMDP, env_register  # what our CMDP adapters will need
import safety_gymnasium
assert safety_gymnasium.__rllib_prefvec_stand_in__
try:
    safety_gymnasium.make("SafetyPointGoal1-v0")
except ModuleNotFoundError as error:
    assert str(error) == STAND_IN_MESSAGE
else:
    raise AssertionError("the stand-in must refuse to build Safety-Gymnasium tasks")
import ray.rllib, highway_env  # the rest of the stack still imports in the same process
print("ok")
"""


def test_omnisafe_imports_with_the_stand_in_next_to_rllib():
    # A fresh interpreter: the stand-in edits sys.modules, which must not leak into other tests.
    completed = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=180)
    assert completed.returncode == 0, completed.stderr[-3000:]
    assert completed.stdout.strip().endswith("ok")


def test_plain_import_fails_without_the_stand_in():
    completed = subprocess.run([sys.executable, "-c", "import omnisafe"], capture_output=True, text=True, timeout=180)
    if completed.returncode == 0:
        pytest.skip("a real safety_gymnasium is installed here")
    assert "safety_gymnasium" in completed.stderr
