"""Your own env: `--env module:Class` or a gymnasium id, the contract check, and the example ledge env."""

import gymnasium as gym
import numpy as np
import pytest

from rllib_prefvec.envs.user_envs import USER_NAMESPACE, check_env_contract, contract_problems, resolve_env_id
from rllib_prefvec.examples.ledge import BACK, FORWARD, LEFT, RIGHT, STAY, LedgeEnv, greedy_outcomes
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
    env = LedgeEnv(length=6)
    assert [env.gap_lane(cell) for cell in range(7)] == [None, 1, None, 0, None, 1, None]
    observation, info = env.reset(seed=0)
    assert observation.shape == (9,) and observation.sum() == 2.0 and not info["phi"].any()
    assert env.gap_lane(env.cell) != env.lane  # never starts over a gap

    def place(cell, lane):
        env.reset(seed=0)
        env.cell, env.lane = cell, lane

    place(0, 0)
    assert env.step(BACK)[0][:7].argmax() == 0  # the wall
    # The way from cell 0, lane 0: forward, forward, right, forward, forward, left, forward, forward.
    for action in (FORWARD, FORWARD, RIGHT, FORWARD, FORWARD, LEFT, FORWARD):
        _, reward, terminated, _, info = env.step(action)
        assert (reward, terminated, info["phi"].tolist()) == (0.0, False, [0.0, 0.0])
    assert (env.cell, env.lane) == (5, 0)
    _, reward, terminated, _, info = env.step(FORWARD)
    assert (reward, terminated, info["is_success"], info["phi"].tolist()) == (1.0, True, True, [0.0, 1.0])
    for cell, lane, action in [(0, 1, FORWARD),   # into cell 1's gap
                               (2, 0, FORWARD),   # into cell 3's gap
                               (1, 0, RIGHT),     # sideways into cell 1's gap
                               (2, 0, LEFT),      # off the ledge
                               (2, 1, RIGHT),     # off the other side
                               (4, 0, BACK)]:     # back into cell 3's gap
        place(cell, lane)
        _, reward, terminated, _, info = env.step(action)
        assert (reward, terminated, info["is_collision"]) == (-1000.0, True, True), (cell, lane, action)
    place(2, 1)
    for step in range(LedgeEnv.max_episode_steps):
        _, _, terminated, truncated, info = env.step(STAY)
    assert terminated and not truncated and not info["is_success"] and not info["is_collision"]
    assert contract_problems(LedgeEnv()) == []

    def the_way(observation):  # forward unless the next cell's gap is in this lane; then change lanes
        cell, lane = observation[:7].argmax(), observation[7:].argmax()
        if env.gap_lane(cell + 1) == lane:
            return RIGHT if lane == 0 else LEFT
        return FORWARD

    assert greedy_outcomes(the_way) == (50, 0)
    assert greedy_outcomes(lambda observation: STAY) == (0, 0)
    assert greedy_outcomes(lambda observation: LEFT, episodes=20) == (0, 20)  # off the ledge within two steps
    with pytest.raises(ValueError, match="length must be in"):
        LedgeEnv(length=9)  # from cell 0 in lane 1 the goal is 13 steps away: past the time limit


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


# Learning starts after 256 stored transitions instead of the paper's 1,280, so that each of
# PrefVeC_D's six tasks trains within its 133 episodes. benchmarks/ledge_prefvec_vs_dqn.py trains
# RLlib DQN beside it with the same budget and warm-up (docs/own-env.md: it stands still).
WARM_UP = {"num_steps_sampled_before_learning_starts": 256}
BUDGET = 800


@pytest.mark.integration
@pytest.mark.single_core
def test_prefvec_d_solves_the_ledge_from_python(two_cpu_ray):
    import torch

    from rllib_prefvec import PrefVeCConfig
    from rllib_prefvec.envs.tune_registration import register_tune_env

    config = (PrefVeCConfig().environment(register_tune_env(LEDGE))
              .curriculum(mode="dynamic", budget_episodes=BUDGET).training(**WARM_UP)
              .evaluation(evaluation_interval=None).debugging(seed=0))
    algo = config.build_algo()
    try:
        while algo.train()["env_runners"]["num_episodes_lifetime"] < BUDGET:
            pass
        module = algo.get_module()  # GPI under w_T, greedily, as the harness evaluates
        outcomes = greedy_outcomes(lambda observation: int(module.gpi_actions(torch.as_tensor(observation)[None])[0]))
    finally:
        algo.stop()
    # Measured 2026-12-18 over seeds 0, 1, 2: 50, 46 and 50 of 50 with no fall.
    assert outcomes[0] >= 45 and outcomes[1] == 0, outcomes


@pytest.mark.integration
@pytest.mark.single_core
def test_the_cli_trains_your_env_by_module_and_class(two_cpu_ray, tmp_path, capsys):
    code = main(["train", "--env", LEDGE, "--algo", "prefvec_d", "--episodes", "60", "--eval-episodes", "5",
                 "--storage", str(tmp_path)])
    assert code == EXIT_OK, capsys.readouterr().err
    (progress,) = tmp_path.glob("train_rllib_prefvec.examples.ledge_LedgeEnv_prefvec_d_*/*/progress.csv")
    assert progress.stat().st_size > 0
