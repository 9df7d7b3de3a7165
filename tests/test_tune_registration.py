"""Envs made for Ray workers: the plain ids resolve, and an env's traceback survives a dead runner."""

import numpy as np
import pytest

from rllib_prefvec.envs.tune_registration import EnvErrorReporter, make_env, read_env_errors


def test_env_error_reporter_writes_the_traceback_and_reraises(tmp_path):
    env = make_env("tests.broken_env:prefvec-test/Broken-v0", {}, error_dir=str(tmp_path))
    env.reset(seed=0)
    env.step(0)
    env.step(0)
    with pytest.raises(RuntimeError, match="deliberately broken"):
        env.step(0)
    (report,) = read_env_errors(tmp_path)
    assert "prefvec-test/Broken-v0.step() raised" in report
    assert "RuntimeError: deliberately broken env: step 3 raises" in report
    assert read_env_errors(tmp_path / "nothing-here") == []


def test_make_env_builds_prefvec_ids_with_kwargs_and_no_wrapper_by_default():
    env = make_env("prefvec/GridWorld-v0", {"preference": [-2.0, 1.0]})
    assert not isinstance(env, EnvErrorReporter)
    np.testing.assert_array_equal(env.unwrapped.preference, [-2.0, 1.0])
    assert env.unwrapped.time_limit == "terminal"
    assert make_env("prefvec/GridWorld-v0", {"time_limit": "truncate"}).unwrapped.time_limit == "truncate"
