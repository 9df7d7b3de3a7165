"""OmniSafe CPO/P3O baselines (docs/design.md, "Baselines"): action mapping, reward/cost split, runner, real runs."""

import math
import os
import sys

import numpy as np
import pytest

from baselines import omnisafe_runner
from baselines.omnisafe_actions import (
    ACTION_KINDS,
    ARGMAX,
    ORDINAL,
    argmax_box_to_discrete,
    box_action_dim,
    box_to_discrete,
    ordinal_box_to_discrete,
)
from baselines.omnisafe_cmdp import (
    DEFAULT_COST_LIMIT,
    OMNISAFE_ENV_IDS,
    ConstrainedEnv,
    adapter_env_config,
    resolve_env_entry,
    reward_and_cost,
    set_process_env_config,
)
from baselines.omnisafe_runner import make_run_spec, omnisafe_custom_cfgs, run_omnisafe
from rllib_prefvec.harness.registry import ENVS

THIRD = 1.0 / 3.0
# GridWorld map 0 (docs/design.md): 'A' start (9, 7) sits on the bottom row; (7, 3) is next to the goal (7, 2).
DOWN, LEFT, STAY = 2, 1, 4


def one_hot(index, size=5):
    action = -np.ones(size, dtype=np.float32)
    action[index] = 1.0
    return action


# ----------------------------------------------------------------------------- action mapping
@pytest.mark.parametrize(
    "value, expected",
    [
        (-1.0, 0), (-0.5, 0), (-THIRD - 1e-9, 0), (-THIRD, 1), (-0.2, 1), (0.0, 1),
        (0.2, 1), (THIRD, 1), (THIRD + 1e-9, 2), (0.5, 2), (1.0, 2),
        (-7.0, 0), (3.5, 2),  # OmniSafe's Gaussian samples are not clipped to the box
    ],
)
def test_ordinal_mapping_cuts_at_plus_minus_one_third(value, expected):
    assert ordinal_box_to_discrete(value) == expected
    assert ordinal_box_to_discrete(np.array([value])) == expected
    assert box_to_discrete([value], ORDINAL, 3) == expected


def test_ordinal_boundaries_hold_in_float32():
    third32 = np.float32(THIRD)
    assert float(third32) > THIRD  # in float64 it would fall just above the boundary
    assert ordinal_box_to_discrete(np.array([third32])) == 1
    assert ordinal_box_to_discrete(np.array([-third32])) == 1
    assert ordinal_box_to_discrete(np.array([np.nextafter(third32, np.float32(1))])) == 2
    assert ordinal_box_to_discrete(np.array([np.nextafter(-third32, np.float32(-1))])) == 0


@pytest.mark.parametrize(
    "action, expected",
    [
        ([1.0, 0.0, 0.0, 0.0, 0.0], 0),
        ([0.0, 0.0, 0.0, 0.0, 0.3], 4),
        ([-0.9, -0.2, -0.5, -0.1, -0.7], 3),
        ([0.2, 0.9, -1.0, 0.9, 0.0], 1),  # tie: the lowest index
        ([0.5, 0.5, 0.5, 0.5, 0.5], 0),
        ([0.0, 0.0, 4.0, 0.0, 0.0], 2),
    ],
)
def test_argmax_mapping(action, expected):
    assert argmax_box_to_discrete(np.asarray(action, dtype=np.float32), 5) == expected
    assert box_to_discrete(action, ARGMAX, 5) == expected


@pytest.mark.parametrize(
    "call",
    [
        lambda: ordinal_box_to_discrete([0.0, 0.1]),
        lambda: ordinal_box_to_discrete(float("nan")),
        lambda: argmax_box_to_discrete([0.0, 1.0], 5),
        lambda: argmax_box_to_discrete([0.0, np.inf, 0.0, 0.0, 0.0], 5),
        lambda: box_to_discrete([0.0], "softmax", 3),
        lambda: box_to_discrete([0.0], ORDINAL, 5),
    ],
)
def test_bad_actions_and_mappings_raise(call):
    with pytest.raises(ValueError):
        call()


def test_box_action_sizes_of_our_envs():
    dims = {name: box_action_dim(ACTION_KINDS[name], entry.num_actions) for name, entry in ENVS.items()}
    assert dims == {"gridworld": 5, "intersection": 1, "merge": 1}
    assert OMNISAFE_ENV_IDS["prefvec/GridWorld-v0"] == "prefvec-GridWorld-v0"
    for name in ("gridworld", "prefvec/GridWorld-v0", "prefvec-GridWorld-v0"):
        assert resolve_env_entry(name).name == "gridworld"
    with pytest.raises(ValueError, match="unknown env"):
        resolve_env_entry("cartpole")


# ----------------------------------------------------------------------------- reward and cost
def test_reward_drops_the_collision_term_and_cost_is_the_collision_feature():
    assert reward_and_cost([1.0, 0.0], [-1000.0, 1.0]) == (0.0, 1.0)
    assert reward_and_cost([0.0, 1.0], [-1000.0, 1.0]) == (1.0, 0.0)
    assert reward_and_cost([0.0, 0.5, 1.0], [-1000.0, 1.0, 1.0]) == (1.5, 0.0)
    assert reward_and_cost([1.0, 0.004], [-1e6, 1.0]) == pytest.approx((0.004, 1.0))
    with pytest.raises(ValueError):
        reward_and_cost([1.0, 0.0], [-1000.0, 1.0, 1.0])


@pytest.fixture
def grid():
    env = ConstrainedEnv("gridworld")
    yield env
    env.close()


def test_gridworld_collision_costs_one_and_gives_no_reward(grid):
    assert grid.action_space.shape == (5,) and grid.observation_space.shape == (300,)
    grid.reset(options={"map_index": 0, "start_cell": (9, 7)})
    _, reward, cost, terminated, truncated, info = grid.step(one_hot(DOWN))  # off the grid
    assert (reward, cost, terminated, truncated) == (0.0, 1.0, True, False)
    assert info["is_collision"] and not info["is_success"] and info["discrete_action"] == DOWN
    [outcome] = grid.pop_finished_episodes()
    assert outcome.return_w_t == -1000.0 and outcome.is_collision and not outcome.is_success
    assert outcome.length == 1 and grid.pop_finished_episodes() == []


def test_gridworld_success_gives_the_goal_reward_and_no_cost(grid):
    grid.reset(options={"map_index": 0, "start_cell": (7, 3)})
    _, reward, cost, _, _, _ = grid.step(one_hot(STAY))
    assert (reward, cost) == (0.0, 0.0)
    _, reward, cost, terminated, _, info = grid.step(one_hot(LEFT))  # onto the goal
    assert (reward, cost, terminated) == (1.0, 0.0, True)
    assert info["is_success"] and not info["is_collision"]
    [outcome] = grid.pop_finished_episodes()
    assert (outcome.return_w_t, outcome.length, outcome.is_success) == (1.0, 2, True)


def test_gridworld_ends_at_its_own_terminal_time_limit_and_drops_unfinished_episodes(grid):
    grid.reset(options={"map_index": 1, "start_cell": (9, 8)})
    for _ in range(5):
        grid.step(one_hot(STAY))
    grid.reset(options={"map_index": 1, "start_cell": (9, 8)})  # as OmniSafe does at each epoch start
    assert grid.pop_finished_episodes() == []
    results = [grid.step(one_hot(STAY)) for _ in range(20)]
    assert [(r[3], r[4]) for r in results] == [(False, False)] * 19 + [(True, False)]  # terminal by default
    [outcome] = grid.pop_finished_episodes()
    assert (outcome.length, outcome.return_w_t, outcome.is_collision, outcome.is_success) == (20, 0.0, False, False)
    assert grid.total_steps == 25


def test_seed_fixes_the_reset_sequence():
    def starts(seed):
        env = ConstrainedEnv("prefvec/GridWorld-v0")
        env.seed(seed)
        observations = [env.reset()[0] for _ in range(6)]
        env.close()
        return np.stack(observations)

    assert np.array_equal(starts(3), starts(3))
    assert not np.array_equal(starts(3), starts(4))


def test_adapter_env_config_gives_a_second_merge_env_traci():
    merge, grid = resolve_env_entry("merge"), resolve_env_entry("gridworld")
    assert adapter_env_config(merge, None, primary_alive=False) == {}
    assert adapter_env_config(merge, None, primary_alive=True) == {"backend": "traci"}
    assert adapter_env_config(merge, {"backend": "libsumo"}, primary_alive=True) == {"backend": "libsumo"}
    set_process_env_config("gridworld", {"authors_start_probability": 1.0})
    try:
        assert adapter_env_config(grid, None, primary_alive=True) == {"authors_start_probability": 1.0}
    finally:
        set_process_env_config("gridworld", None)


# ----------------------------------------------------------------------------- runner settings
def test_run_spec_converts_episodes_to_omnisafe_steps(tmp_path):
    spec = make_run_spec("CPO", "gridworld", 1000, 1, str(tmp_path))
    assert (spec.algo, spec.steps_per_epoch, spec.epochs) == ("cpo", 400, 50)
    assert (spec.eval_interval, spec.eval_episodes, spec.cost_limit) == (500, 100, DEFAULT_COST_LIMIT)
    assert make_run_spec("p3o", "merge", 30, 0, str(tmp_path)).steps_per_epoch == 5000
    assert make_run_spec("p3o", "gridworld", 30, 0, str(tmp_path)).eval_interval == 30

    cfgs = omnisafe_custom_cfgs(spec)
    assert cfgs["train_cfgs"]["total_steps"] == 400 * 50 and cfgs["algo_cfgs"]["steps_per_epoch"] == 400
    assert cfgs["model_cfgs"]["actor"] == {"hidden_sizes": [64, 32]}  # CPO's actor step is its trust region
    assert cfgs["model_cfgs"]["critic"] == {"hidden_sizes": [64, 32], "lr": 1e-3}
    assert cfgs["algo_cfgs"]["cost_limit"] == 0.02 and cfgs["seed"] == 1
    p3o = omnisafe_custom_cfgs(make_run_spec("p3o", "gridworld", 10, 0, str(tmp_path),
                                             custom_cfgs={"algo_cfgs": {"update_iters": 3}}))
    assert p3o["model_cfgs"]["actor"]["lr"] == 1e-3 and p3o["algo_cfgs"]["update_iters"] == 3


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"algo": "ppo"}, ValueError, "unknown algo"),
        ({"env_name": "cartpole"}, ValueError, "unknown env"),
        ({"episodes": 0}, ValueError, "episodes must be a positive integer"),
        ({"episodes": 2.5}, ValueError, "episodes must be a positive integer"),
        ({"threads": 0}, ValueError, "threads"),
        ({"eval_interval": -5}, ValueError, "eval_interval"),
        ({"cost_limit": -0.1}, ValueError, "cost_limit"),
        ({"custom_cfgs": {"env_cfgs": {"backend": "traci"}}}, KeyError, "env_config="),
        ({"custom_cfgs": {"algo_cfgs": {"no_such_key": 1}}}, KeyError, "algo_cfgs.no_such_key"),
    ],
)
def test_bad_input_fails_before_any_process_starts(kwargs, error, match, tmp_path, monkeypatch):
    def no_process(*args, **kw):
        raise AssertionError("a worker process was started")

    monkeypatch.setattr(omnisafe_runner.mp, "get_context", no_process)
    arguments = {"algo": "cpo", "env_name": "gridworld", "episodes": 10, "seed": 0, "output_dir": str(tmp_path)}
    with pytest.raises(error, match=match):
        run_omnisafe(**{**arguments, **kwargs})


# ----------------------------------------------------------------------------- real OmniSafe runs
@pytest.mark.integration
@pytest.mark.parametrize("algo", ["cpo", "p3o"])
@pytest.mark.single_core
def test_real_omnisafe_run_on_gridworld(algo, tmp_path):
    streamed = []
    imported_before = {name: name in sys.modules for name in ("omnisafe", "safety_gymnasium")}
    records = run_omnisafe(algo, "gridworld", 100, 0, str(tmp_path), episodes_per_epoch=5,
                           eval_interval=50, eval_episodes=20, on_record=streamed.append)

    assert streamed == records and len(records) >= 2
    pids = {r["worker_pid"] for r in records}
    assert len(pids) == 1 and os.getpid() not in pids
    # The worker's OmniSafe import (and its process-wide determinism switch) stayed there.
    assert {name: name in sys.modules for name in imported_before} == imported_before
    for index, record in enumerate(records, start=1):
        assert record["epoch"] == index and record["env_steps_total"] == 100 * index
        assert record["episodes_this_epoch"] >= 5
        for key in ("collision_rate", "success_rate", "eval/collision_rate", "eval/success_rate"):
            assert 0.0 <= record[key] <= 1.0, key
        assert record["collision_rate"] + record["success_rate"] <= 1.0
        # GridWorld's w_T return lies between a collision (-1000) and a success (+1).
        assert -1000.0 <= record["episode_return_mean"] <= 1.0
        assert -1000.0 <= record["eval/episode_return_mean"] <= 1.0
        assert record["eval/num_episodes"] == 20 and record["done"] is (index == len(records))
        assert 0.0 <= record["omnisafe/EpCost"] <= 1.0 and not math.isnan(record["omnisafe/EpRet"])
    assert [r["episodes_total"] for r in records] == sorted({r["episodes_total"] for r in records})
    assert records[-1]["episodes_total"] >= 100 > records[-2]["episodes_total"]
    assert records[0]["eval/at_episodes"] == records[0]["episodes_total"]  # evaluated at the first epoch
    assert records[-1]["eval/at_episodes"] == records[-1]["episodes_total"]  # and at the end
    log_dir = records[-1]["omnisafe/log_dir"]
    assert log_dir.startswith(str(tmp_path)) and os.path.exists(os.path.join(log_dir, "progress.csv"))


@pytest.mark.integration
@pytest.mark.single_core
def test_worker_failure_reaches_the_caller(tmp_path):
    with pytest.raises(RuntimeError, match="no_such_argument"):
        run_omnisafe("p3o", "gridworld", 10, 0, str(tmp_path), env_config={"no_such_argument": 1})


def test_the_paper_preset_stops_at_the_authors_step_budget_or_the_episode_budget_whichever_is_first(tmp_path):
    # safe_experiments.py: 300,000 steps on the grid in epochs of 500 steps: 600 epochs.
    assert make_run_spec("CPO", "gridworld", 20_000, 0, str(tmp_path), preset="paper").epochs == 600
    # 100 episodes: an epoch of 500 steps finishes at least 500 // 20 = 25 of them, so 4 epochs suffice.
    assert make_run_spec("CPO", "gridworld", 100, 0, str(tmp_path), preset="paper").epochs == 4
    # Merge has no published OmniSafe run: its episode budget alone (500 // 250 = 2 episodes per epoch).
    assert make_run_spec("CPO", "merge", 100, 0, str(tmp_path), preset="paper").epochs == 50
    assert make_run_spec("CPO", "gridworld", 20_000, 0, str(tmp_path)).epochs == 1000  # "matched": 20 per epoch


def test_an_omnisafe_run_that_ended_is_finished_even_short_of_its_episode_budget():
    from rllib_prefvec.harness.compare import omnisafe_metrics

    assert omnisafe_metrics({"episodes_total": 10, "done": True})["omnisafe"]["finished"] is True
    assert omnisafe_metrics({"episodes_total": 10})["omnisafe"]["finished"] is False
