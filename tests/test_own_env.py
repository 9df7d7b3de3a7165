"""Your own env: `--env module:Class` or a gymnasium id, the contract check, and the example ledge env."""

import gymnasium as gym
import numpy as np
import pytest

from rllib_prefvec.envs.user_envs import USER_NAMESPACE, check_env_contract, contract_problems, resolve_env_id
from rllib_prefvec.examples.ledge import BACK, FORWARD, LEFT, STAY, LedgeEnv
from rllib_prefvec.harness.cli import EXIT_BAD_INPUT, EXIT_OK, main
from rllib_prefvec.harness.registry import get_env

LEDGE = "rllib_prefvec.examples.ledge:LedgeEnv"


class NoContractEnv(gym.Env):
    """A plain gymnasium env: a Box action space and none of the contract."""

    observation_space = gym.spaces.Box(0.0, 1.0, shape=(2, 2), dtype=np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros((2, 2), np.float32), {}

    def step(self, action):
        return np.zeros((2, 2), np.float32), 0.0, True, False, {}


class NoFlagsEnv(LedgeEnv):
    """Keeps the contract but for the outcome flags."""

    def step(self, action):
        observation, reward, terminated, truncated, info = super().step(action)
        return observation, reward, terminated, truncated, {"phi": info["phi"]}


def test_the_ledge_follows_its_rules():
    env = LedgeEnv(length=3)
    observation, info = env.reset(seed=0)
    assert observation.shape == (4,) and observation.sum() == 1.0 and not info["phi"].any()
    env.cell = 0
    assert env.step(BACK)[0].argmax() == 0  # the wall
    for _ in range(2):
        _, reward, terminated, _, info = env.step(FORWARD)
        assert (reward, terminated, info["phi"].tolist()) == (0.0, False, [0.0, 0.0])
    _, reward, terminated, _, info = env.step(FORWARD)
    assert (reward, terminated, info["is_success"], info["phi"].tolist()) == (1.0, True, True, [0.0, 1.0])
    env.reset(seed=1)
    _, reward, terminated, _, info = env.step(LEFT)
    assert (reward, terminated, info["is_collision"]) == (-1000.0, True, True)
    env.reset(seed=2)
    for step in range(LedgeEnv.max_episode_steps):
        _, _, terminated, truncated, info = env.step(STAY)
    assert terminated and not truncated and not info["is_success"] and not info["is_collision"]
    assert contract_problems(LedgeEnv()) == []


def test_module_class_and_gymnasium_ids_resolve_and_read_their_contract():
    env_id = resolve_env_id(LEDGE)
    assert env_id == f"{USER_NAMESPACE}/rllib_prefvec.examples.ledge.LedgeEnv"
    assert gym.spec(env_id).max_episode_steps == LedgeEnv.max_episode_steps
    assert resolve_env_id(env_id) == env_id  # a registered id is used as it is
    entry = get_env(LEDGE)
    assert (entry.num_actions, entry.max_episode_steps, entry.psi_output_activation) == (5, 12, "sigmoid")
    assert entry.static_curriculum[-1] == (-1000.0, 1.0)
    # A built-in env named by its gymnasium id is the built-in entry (its network, curriculum, ...).
    assert get_env("prefvec/Intersection-v0") is get_env("intersection")


@pytest.mark.parametrize(
    "env, message",
    [
        ("tests.test_own_env:NoContractEnv", "it needs a Discrete action space (it has Box); a flat (1-D) Box "
                                             "observation space; a feature_names attribute; a target_preference "
                                             "attribute; a set_preference(w) method"),
        ("tests.test_own_env:NoFlagsEnv", 'it needs a bool info["is_collision"] on every step; '
                                          'a bool info["is_success"] on every step'),
        ("no_such_module:Env", "cannot import 'no_such_module'"),
        ("tests.test_own_env:NotThere", "has no gymnasium.Env subclass or registered id 'NotThere'"),
        ("nowhere/Env-v0", "not a gymnasium id registered in this process"),
    ],
)
def test_an_env_that_breaks_the_contract_is_one_line_naming_what_it_lacks(env, message, capsys):
    code = main(["train", "--env", env, "--algo", "prefvec_d", "--episodes", "10", "--storage", "/tmp/unused"])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT
    assert len(err.strip().splitlines()) == 1 and message in err, err


def test_the_contract_check_returns_the_env_reset_when_it_holds():
    env = check_env_contract(resolve_env_id(LEDGE))
    try:
        assert isinstance(env.unwrapped, LedgeEnv)
    finally:
        env.close()


@pytest.fixture(scope="module")
def two_cpu_ray():
    import ray

    ray.init(num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()


# Learning starts after 256 stored transitions instead of the paper's 1,280, so that each of
# PrefVeC_D's six tasks trains within its 100 episodes.
WARM_UP = {"num_steps_sampled_before_learning_starts": 256}


@pytest.mark.integration
def test_prefvec_d_solves_the_ledge_from_python(two_cpu_ray):
    import torch

    from rllib_prefvec import PrefVeCConfig
    from rllib_prefvec.envs.tune_registration import register_tune_env

    config = (PrefVeCConfig().environment(register_tune_env(LEDGE))
              .curriculum(mode="dynamic", budget_episodes=600).training(**WARM_UP)
              .evaluation(evaluation_interval=None).debugging(seed=0))
    algo = config.build_algo()
    try:
        while algo.train()["env_runners"]["num_episodes_lifetime"] < 600:
            pass
        env, successes, collisions = LedgeEnv(), 0, 0
        module = algo.get_module()
        for episode in range(50):  # GPI under w_T, greedily, as the harness evaluates
            observation, _ = env.reset(seed=1000 + episode)
            while True:
                action = int(module.gpi_actions(torch.as_tensor(observation)[None])[0])
                observation, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    successes += info["is_success"]
                    collisions += info["is_collision"]
                    break
    finally:
        algo.stop()
    assert successes >= 49 and collisions == 0, (successes, collisions)


@pytest.mark.integration
def test_the_cli_trains_your_env_by_module_and_class(two_cpu_ray, tmp_path, capsys):
    code = main(["train", "--env", LEDGE, "--algo", "prefvec_d", "--episodes", "60", "--eval-episodes", "5",
                 "--storage", str(tmp_path)])
    assert code == EXIT_OK, capsys.readouterr().err
    (progress,) = tmp_path.glob("train_rllib_prefvec.examples.ledge_LedgeEnv_prefvec_d_*/*/progress.csv")
    assert progress.stat().st_size > 0
