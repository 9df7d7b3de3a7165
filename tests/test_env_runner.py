"""PrefVeC's env runner against RLlib's own: the same episodes, without per-step connector telemetry."""

import numpy as np
import torch
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

from rllib_prefvec import PrefVeCConfig
from rllib_prefvec.algorithm.resumable_env_runner import (
    ResumableEnvRunner,
    _UntimedEnvToModulePipeline,
    _UntimedModuleToEnvPipeline,
)


def metric_keys(metrics: dict, prefix=()) -> set:
    keys = set()
    for key, value in metrics.items():
        keys |= metric_keys(value, prefix + (key,)) if isinstance(value, dict) else {prefix + (key,)}
    return keys


def sampled(runner_class):
    torch.manual_seed(0)  # module weights and ε-greedy draws
    config = PrefVeCConfig().environment("prefvec/GridWorld-v0").debugging(seed=0)
    runner = runner_class(config=config)
    episodes = runner.sample(num_timesteps=300)
    return runner, episodes


def test_same_episodes_as_rllibs_runner_with_the_same_connector_pieces_and_no_connector_timers():
    stock, stock_episodes = sampled(SingleAgentEnvRunner)
    ours, our_episodes = sampled(ResumableEnvRunner)
    assert type(ours._env_to_module) is _UntimedEnvToModulePipeline
    assert type(ours._module_to_env) is _UntimedModuleToEnvPipeline
    for mine, theirs in ((ours._env_to_module, stock._env_to_module), (ours._module_to_env, stock._module_to_env)):
        assert [type(c) for c in mine.connectors] == [type(c) for c in theirs.connectors]
    assert len(our_episodes) == len(stock_episodes) > 10
    for mine, theirs in zip(our_episodes, stock_episodes):
        np.testing.assert_array_equal(mine.get_observations(), theirs.get_observations())
        np.testing.assert_array_equal(mine.get_actions(), theirs.get_actions())
        np.testing.assert_array_equal(mine.get_rewards(), theirs.get_rewards())
    stock_keys, our_keys = metric_keys(stock.get_metrics()), metric_keys(ours.get_metrics())
    assert {key for key in stock_keys if "connectors" in key} and not {key for key in our_keys if "connectors" in key}
    assert {("env_step_timer",), ("rlmodule_inference_timer",), ("num_env_steps_sampled",)} <= our_keys
    stock.stop(), ours.stop()
