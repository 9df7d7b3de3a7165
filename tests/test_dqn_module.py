"""The harness's DQN module acts exactly as RLlib's ``DefaultDQNTorchRLModule`` does.

The truth is RLlib's own module: built from the same seed, both hold the same weights, and both
must return the same actions from the same random state, greedy and ε-greedy, and leave the
random state where RLlib's leaves it; an env runner must then sample the same episodes.
"""

import gymnasium as gym
import numpy as np
import pytest
import torch
from ray.rllib.algorithms.dqn.torch.default_dqn_torch_rl_module import DefaultDQNTorchRLModule
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

from baselines.dqn_module import DQNTorchModule
from baselines.ego_attention_dqn import EgoAttentionDQNTorchModule
from baselines.rllib_baselines import dqn_config
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings

GRIDWORLD = TrialSettings(env=get_env("gridworld"), episodes=1000)
INTERSECTION = TrialSettings(env=get_env("intersection"), episodes=1000)


def module_pair(settings, stock_class=DefaultDQNTorchRLModule):
    """RLlib's module (or the given stock class) and the harness's, both built from seed 0."""
    ours_spec = dqn_config(settings).get_rl_module_spec()
    observation_space, action_space = spaces_of(settings)
    modules = []
    for module_class in (stock_class, ours_spec.module_class):
        torch.manual_seed(0)
        spec = RLModuleSpec(module_class=module_class, observation_space=observation_space,
                            action_space=action_space, model_config=ours_spec.model_config,
                            catalog_class=ours_spec.catalog_class, inference_only=True)
        modules.append(spec.build())
    return modules


def spaces_of(settings):
    env = gym.make(settings.env.gym_id)
    spaces = env.observation_space, env.action_space
    env.close()
    return spaces


def test_the_harness_gives_dqn_this_module_and_the_ego_attention_dqn_inherits_it():
    assert dqn_config(GRIDWORLD).get_rl_module_spec().module_class is DQNTorchModule
    assert dqn_config(INTERSECTION).get_rl_module_spec().module_class is EgoAttentionDQNTorchModule
    assert issubclass(EgoAttentionDQNTorchModule, DQNTorchModule)


@pytest.mark.parametrize("settings, stock_class", [(GRIDWORLD, DefaultDQNTorchRLModule),
                                                    (INTERSECTION, None)], ids=["mlp", "ego_attention"])
def test_actions_and_random_state_equal_rllibs_module(settings, stock_class):
    if stock_class is None:
        # The stock behaviour of the attention module: its acting as RLlib's base class defines it.
        class StockActingEgoAttention(EgoAttentionDQNTorchModule):
            forward_inference = DefaultDQNTorchRLModule.forward_inference
            forward_exploration = DefaultDQNTorchRLModule.forward_exploration
            _forward_inference = DefaultDQNTorchRLModule._forward_inference
            _forward_exploration = DefaultDQNTorchRLModule._forward_exploration
        stock_class = StockActingEgoAttention
    stock, ours = module_pair(settings, stock_class)
    observation_space, _ = spaces_of(settings)
    rng = np.random.default_rng(0)
    obs = torch.from_numpy(rng.uniform(-1, 1, (64,) + observation_space.shape).astype(np.float32))
    batch = {Columns.OBS: obs}
    np.testing.assert_array_equal(ours.forward_inference(batch)[Columns.ACTIONS],
                                  stock.forward_inference(batch)[Columns.ACTIONS])
    greedy = stock.forward_inference(batch)[Columns.ACTIONS]
    # t through RLlib's default ε schedule (1.0 at 0, 0.05 from 10,000 on): every mix of random
    # and greedy actions, and the schedule's own state advanced alike.
    mixed = 0
    for t in (0, 3_000, 7_000, 10_000, 50_000):
        torch.manual_seed(t)
        expected = stock.forward_exploration(batch, t=t)[Columns.ACTIONS]
        after_stock = torch.rand(4)
        torch.manual_seed(t)
        actions = ours.forward_exploration(batch, t=t)[Columns.ACTIONS]
        assert torch.equal(torch.rand(4), after_stock)  # the same number of draws
        assert actions.dtype == expected.dtype
        np.testing.assert_array_equal(actions, expected)
        assert ours.epsilon_schedule.get_current_value() == stock.epsilon_schedule.get_current_value()
        mixed += bool(0 < (expected == greedy).float().mean() < 1)
    assert mixed >= 3  # random and greedy rows side by side, not only one kind
    assert ours.training == stock.training  # no mode change left behind
    assert not actions.requires_grad


def test_an_env_runner_samples_rllibs_episodes_with_it():
    episodes = {}
    for module_class in (DefaultDQNTorchRLModule, DQNTorchModule):
        torch.manual_seed(0)
        config = (dqn_config(GRIDWORLD).environment("prefvec/GridWorld-v0").debugging(seed=0)
                  .rl_module(rl_module_spec=RLModuleSpec(module_class=module_class)))
        runner = SingleAgentEnvRunner(config=config)
        assert type(runner.module) is module_class
        episodes[module_class] = runner.sample(num_timesteps=300, explore=True) + runner.sample(
            num_timesteps=100, explore=False)
        runner.stop()
    stock, ours = episodes.values()
    assert len(stock) == len(ours) > 10
    for mine, theirs in zip(ours, stock):
        for get in ("get_observations", "get_actions", "get_rewards"):
            np.testing.assert_array_equal(getattr(mine, get)(), getattr(theirs, get)())
