"""The time-limit rule, the same for every env: terminal by default, a truncation on request."""

import gymnasium as gym
import pytest

import rllib_prefvec  # noqa: F401  (registers the envs)
from rllib_prefvec.envs.time_limit import TerminalTimeLimit, end_of_episode, make_with_time_limit
from rllib_prefvec.envs.tune_registration import make_env


def test_end_of_episode_keeps_real_terminations_and_maps_the_limit():
    assert end_of_episode(True, True, "truncate") == (True, False)  # a collision on the last step
    assert end_of_episode(False, True, "terminal") == (True, False)
    assert end_of_episode(False, True, "truncate") == (False, True)
    assert end_of_episode(False, False, "terminal") == (False, False)


def limit_step(env):
    env.reset(seed=0)
    for step in range(1, 100):
        _, _, terminated, truncated, _ = env.step(step % 2)
        if terminated or truncated:
            return step, terminated, truncated


def test_an_env_without_the_keyword_gets_a_wrapper_for_terminal_and_nothing_for_truncate():
    gym.register("prefvec-test/ShortCartPole-v0", entry_point="gymnasium.envs.classic_control:CartPoleEnv",
                 max_episode_steps=3)
    terminal = make_with_time_limit("prefvec-test/ShortCartPole-v0", time_limit="terminal")
    assert isinstance(terminal, TerminalTimeLimit) and limit_step(terminal) == (3, True, False)
    truncate = make_with_time_limit("prefvec-test/ShortCartPole-v0", time_limit="truncate")
    assert not isinstance(truncate, TerminalTimeLimit) and limit_step(truncate) == (3, False, True)


def test_the_projects_envs_take_the_keyword_themselves_also_through_ray_workers_make_env():
    env = make_with_time_limit("prefvec/GridWorld-v0", time_limit="truncate")
    assert not isinstance(env, TerminalTimeLimit) and env.unwrapped.time_limit == "truncate"
    broken = make_env("tests.broken_env:prefvec-test/Broken-v0", {"time_limit": "terminal"})
    assert isinstance(broken, TerminalTimeLimit)  # a "module:id" env without the keyword
    with pytest.raises(ValueError, match="time_limit must be one of"):
        make_with_time_limit("prefvec/GridWorld-v0", time_limit="sometimes")
