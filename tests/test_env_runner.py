"""The harness's env runner against RLlib's own: the same episodes, without per-step connector telemetry.

PrefVeC and every RLlib baseline sample with it (``harness/training.py``).
"""

import numpy as np
import pytest
import torch
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

from baselines.rllib_baselines import dqn_config, ppo_config, sac_config
from rllib_prefvec import PrefVeCConfig
from rllib_prefvec.algorithm.acting_connectors import (
    DEFAULT_ENV_TO_MODULE_PIECES,
    DEFAULT_MODULE_TO_ENV_PIECES,
    LatestObservationsToTensor,
    ModuleOutputsToNumpy,
)
from rllib_prefvec.algorithm.resumable_env_runner import (
    ResumableEnvRunner,
    _UntimedEnvToModulePipeline,
    _UntimedModuleToEnvPipeline,
)
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config


class PassThrough(ConnectorV2):
    """A user's own env-to-module piece (it changes nothing, so the episodes stay comparable)."""

    def __call__(self, *, rl_module, batch, episodes, explore=None, shared_data=None, **kwargs):
        return batch


def metric_keys(metrics: dict, prefix=()) -> set:
    keys = set()
    for key, value in metrics.items():
        keys |= metric_keys(value, prefix + (key,)) if isinstance(value, dict) else {prefix + (key,)}
    return keys


GRIDWORLD = TrialSettings(env=get_env("gridworld"), episodes=1000)
BASELINES = {"dqn": dqn_config, "ppo": ppo_config, "sac": sac_config}


def sampled(runner_class, explore=True, user_connector=False, algo="prefvec_d"):
    torch.manual_seed(0)  # module weights and ε-greedy (or policy) draws
    config = BASELINES[algo](GRIDWORLD) if algo in BASELINES else PrefVeCConfig()
    config = config.environment("prefvec/GridWorld-v0").debugging(seed=0)
    if user_connector:
        config = config.env_runners(env_to_module_connector=lambda env, spaces, device: [PassThrough()])
    runner = runner_class(config=config)
    episodes = runner.sample(num_timesteps=300, explore=explore)
    return runner, episodes


def assert_same_episodes(ours, theirs):
    assert len(ours) == len(theirs) > 0
    for mine, stock in zip(ours, theirs):
        for get in ("get_observations", "get_actions", "get_rewards"):
            np.testing.assert_array_equal(getattr(mine, get)(), getattr(stock, get)())
            assert getattr(mine, get)().dtype == getattr(stock, get)().dtype
        assert (mine.is_terminated, mine.is_truncated) == (stock.is_terminated, stock.is_truncated)


@pytest.mark.parametrize("explore", [True, False], ids=["exploration", "inference"])
@pytest.mark.parametrize("algo", ["prefvec_d", "dqn"])  # modules that output their actions (GPI, ε-greedy Q)
def test_one_piece_each_way_gives_rllibs_episodes_and_no_connector_timers(algo, explore):
    stock, stock_episodes = sampled(SingleAgentEnvRunner, explore=explore, algo=algo)
    ours, our_episodes = sampled(ResumableEnvRunner, explore=explore, algo=algo)
    assert [type(c) for c in stock._env_to_module.connectors] == list(DEFAULT_ENV_TO_MODULE_PIECES)
    assert [type(c) for c in stock._module_to_env.connectors] == list(DEFAULT_MODULE_TO_ENV_PIECES)
    assert type(ours._env_to_module) is _UntimedEnvToModulePipeline
    assert type(ours._module_to_env) is _UntimedModuleToEnvPipeline
    assert [type(c) for c in ours._env_to_module.connectors] == [LatestObservationsToTensor]
    assert [type(c) for c in ours._module_to_env.connectors] == [ModuleOutputsToNumpy]
    assert ours._env_to_module.observation_space == stock._env_to_module.observation_space
    assert len(stock_episodes) > 10
    assert_same_episodes(our_episodes, stock_episodes)
    stock_keys, our_keys = metric_keys(stock.get_metrics()), metric_keys(ours.get_metrics())
    assert {key for key in stock_keys if "connectors" in key} and not {key for key in our_keys if "connectors" in key}
    assert {("env_step_timer",), ("rlmodule_inference_timer",), ("num_env_steps_sampled",)} <= our_keys
    stock.stop(), ours.stop()


def test_a_users_own_connector_keeps_rllibs_pieces_around_it_untimed():
    stock, stock_episodes = sampled(SingleAgentEnvRunner, user_connector=True)
    ours, our_episodes = sampled(ResumableEnvRunner, user_connector=True)
    pieces = [type(c) for c in ours._env_to_module.connectors]
    assert PassThrough in pieces and pieces == [type(c) for c in stock._env_to_module.connectors]
    assert [type(c) for c in ours._module_to_env.connectors] == list(DEFAULT_MODULE_TO_ENV_PIECES)
    assert type(ours._env_to_module) is _UntimedEnvToModulePipeline
    assert_same_episodes(our_episodes, stock_episodes)
    stock.stop(), ours.stop()


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_ppo_and_sac_keep_rllibs_pieces_untimed_and_sample_the_same_episodes(algo):
    """Their modules output distribution inputs, so RLlib's GetActions must still sample the actions."""
    stock, stock_episodes = sampled(SingleAgentEnvRunner, algo=algo)
    ours, our_episodes = sampled(ResumableEnvRunner, algo=algo)
    assert [type(c) for c in ours._env_to_module.connectors] == list(DEFAULT_ENV_TO_MODULE_PIECES)
    assert [type(c) for c in ours._module_to_env.connectors] == list(DEFAULT_MODULE_TO_ENV_PIECES)
    assert type(ours._module_to_env) is _UntimedModuleToEnvPipeline
    assert len(stock_episodes) > 10
    assert_same_episodes(our_episodes, stock_episodes)
    stock.stop(), ours.stop()


@pytest.mark.parametrize("algo", ["prefvec_d", "dqn", "ppo", "sac"])
def test_every_rllib_algorithm_of_the_harness_samples_with_this_runner(algo):
    assert build_algorithm_config(algo, GRIDWORLD).env_runner_cls is ResumableEnvRunner
