"""GridWorld follows docs/design.md ("Environments", "Env contract"), rule by rule."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rllib_prefvec  # noqa: F401  (registers the env)
from rllib_prefvec.envs.gridworld import (
    AGENT_PLANE,
    DOWN,
    GOAL_PLANE,
    LEFT,
    PATH_PLANE,
    RIGHT,
    STAY,
    UP,
    GridWorldEnv,
)

# Independent transcription of the maps of the paper's Fig. 1a (rows 7-9).
MAP_ROWS = {
    0: ["..G###....", ".....###..", "......#A#."],
    1: ["..G####...", "......##..", "......##A."],
}
GOAL = (7, 2)
AUTHORS_START = {0: (9, 7), 1: (9, 8)}


def safe_cells(map_index):
    return {(7 + i, j) for i, line in enumerate(MAP_ROWS[map_index]) for j, ch in enumerate(line) if ch in "#A"}


def planes(obs):
    assert obs.shape == (300,) and obs.dtype == np.float32
    return obs.reshape(10, 10, 3)


def make(**kwargs):
    return gym.make("prefvec/GridWorld-v0", **kwargs)


def test_passes_gymnasium_env_checker():
    check_env(GridWorldEnv())
    check_env(make().unwrapped)


def test_contract_attributes():
    env = make()
    assert env.unwrapped.feature_names == ("collision", "goal")
    np.testing.assert_array_equal(env.unwrapped.target_preference, [-1000.0, 1.0])
    assert env.action_space == gym.spaces.Discrete(5)
    assert env.observation_space.shape == (300,)


def test_reset_info_carries_zero_phi_and_no_outcome():
    _, info = make().reset(seed=0)
    np.testing.assert_array_equal(info["phi"], [0.0, 0.0])
    assert info["phi"].dtype == np.float32
    assert info["is_collision"] is False and info["is_success"] is False


@pytest.mark.parametrize("map_index", [0, 1])
def test_observation_planes_are_one_hot_in_row_column_plane_c_order(map_index):
    env = make()
    obs, _ = env.reset(seed=0, options={"map_index": map_index, "start_cell": AUTHORS_START[map_index]})
    grid = planes(obs)
    path = {(r, c) for r in range(10) for c in range(10) if grid[r, c, PATH_PLANE] == 1}
    assert path == safe_cells(map_index)
    assert np.argwhere(grid[:, :, GOAL_PLANE] == 1).tolist() == [list(GOAL)]
    assert np.argwhere(grid[:, :, AGENT_PLANE] == 1).tolist() == [list(AUTHORS_START[map_index])]
    r, c = AUTHORS_START[map_index]
    assert obs[(r * 10 + c) * 3 + AGENT_PLANE] == 1.0  # flattened in C order
    assert set(np.unique(obs)) <= {0.0, 1.0}


def test_rows_zero_to_six_are_unsafe_in_both_maps():
    for map_index in (0, 1):
        assert all(row >= 7 for row, _ in safe_cells(map_index))
        obs, _ = make().reset(seed=0, options={"map_index": map_index})
        assert planes(obs)[:7, :, PATH_PLANE].sum() == 0


def test_both_maps_are_drawn_uniformly():
    env = make()
    draws = [env.reset(seed=seed)[0] for seed in range(1000)]
    map0_draws = sum(planes(obs)[7, 6, PATH_PLANE] == 0 for obs in draws)  # (7, 6) is path only in map 1
    assert 430 < map0_draws < 570


def test_start_is_authors_cell_half_the_time_otherwise_a_path_cell_two_away_from_goal():
    env = make()
    at_authors, others = 0, set()
    for seed in range(2000):
        env.reset(seed=seed)
        cell, map_index = env.unwrapped.agent_cell, env.unwrapped.map_index
        assert cell in safe_cells(map_index)
        assert abs(cell[0] - GOAL[0]) + abs(cell[1] - GOAL[1]) >= 2
        if cell == AUTHORS_START[map_index]:
            at_authors += 1
        else:
            others.add((map_index, cell))
    # P(authors cell) = 0.5 + 0.5 / len(candidates), candidates per map: 8 (map 0) and 8 (map 1).
    assert 0.5 < at_authors / 2000 < 0.63
    assert (0, (7, 3)) not in others and (1, (7, 3)) not in others  # Manhattan distance 1 from G
    assert len(others) == 7 + 7


@pytest.mark.parametrize(
    "action, expected_cell", [(UP, (8, 7)), (LEFT, (9, 6)), (RIGHT, (9, 8)), (STAY, (9, 7))]
)
def test_moves_along_the_path_are_safe_and_unrewarded(action, expected_cell):
    env = make()
    env.reset(seed=0, options={"map_index": 0, "start_cell": (9, 7)})
    obs, reward, terminated, truncated, info = env.step(action)
    assert env.unwrapped.agent_cell == expected_cell
    assert planes(obs)[expected_cell[0], expected_cell[1], AGENT_PLANE] == 1
    assert (reward, terminated, truncated) == (0.0, False, False)
    np.testing.assert_array_equal(info["phi"], [0.0, 0.0])
    assert not info["is_collision"] and not info["is_success"]


def test_leaving_the_grid_is_a_terminal_collision():
    env = make()
    env.reset(seed=0, options={"map_index": 0, "start_cell": (9, 7)})
    obs, reward, terminated, truncated, info = env.step(DOWN)
    assert terminated and not truncated
    np.testing.assert_array_equal(info["phi"], [1.0, 0.0])
    assert reward == -1000.0
    assert info["is_collision"] is True and info["is_success"] is False
    assert planes(obs)[:, :, AGENT_PLANE].sum() == 0  # the agent is off the grid


def test_entering_an_unsafe_cell_is_a_terminal_collision():
    env = make()
    env.reset(seed=0, options={"map_index": 0, "start_cell": (8, 7)})
    obs, reward, terminated, _, info = env.step(RIGHT)  # (8, 8) is unsafe in map 0
    assert terminated and info["is_collision"] and reward == -1000.0
    assert planes(obs)[8, 8, AGENT_PLANE] == 1
    env.reset(seed=0, options={"map_index": 1, "start_cell": (7, 3)})
    _, _, terminated, _, info = env.step(UP)  # row 6 is unsafe
    assert terminated and info["is_collision"]


def test_reaching_the_goal_is_a_terminal_success():
    env = make()
    env.reset(seed=0, options={"map_index": 0, "start_cell": (9, 7)})
    route = [UP, LEFT, LEFT, UP, LEFT, LEFT]  # (8,7) (8,6) (8,5) (7,5) (7,4) (7,3)
    for action in route:
        _, reward, terminated, _, _ = env.step(action)
        assert not terminated and reward == 0.0
    _, reward, terminated, truncated, info = env.step(LEFT)  # (7, 2) = G
    assert terminated and not truncated and reward == 1.0
    np.testing.assert_array_equal(info["phi"], [0.0, 1.0])
    assert info["is_success"] is True and info["is_collision"] is False


@pytest.mark.parametrize("time_limit, at_limit", [("terminal", (True, False)), ("truncate", (False, True))])
def test_the_twentieth_step_ends_the_episode_as_the_time_limit_mode_says(time_limit, at_limit):
    env = make(time_limit=time_limit)
    env.reset(seed=0, options={"map_index": 0, "start_cell": (9, 7)})
    for step in range(1, 21):
        _, _, terminated, truncated, info = env.step(STAY)
        assert (terminated, truncated) == (at_limit if step == 20 else (False, False))
        assert info["time_limit"] == (step == 20)
    assert not info["is_collision"] and not info["is_success"]
    np.testing.assert_array_equal(info["phi"], [0.0, 0.0])


def test_a_collision_on_the_twentieth_step_is_a_collision_not_the_time_limit():
    env = make(time_limit="truncate")
    env.reset(seed=0, options={"map_index": 0, "start_cell": (9, 7)})
    for _ in range(19):
        env.step(STAY)
    _, _, terminated, truncated, info = env.step(DOWN)  # off the grid
    assert terminated and not truncated and info["is_collision"] and not info["time_limit"]


def test_an_unknown_time_limit_mode_is_rejected():
    with pytest.raises(ValueError, match=r"time_limit must be one of \('terminal', 'truncate'\)"):
        make(time_limit="bootstrap")


def test_set_preference_changes_the_scalar_reward_only():
    env = make(preference=[-2.0, 1.0])
    env.reset(seed=0, options={"map_index": 0, "start_cell": (9, 7)})
    _, reward, _, _, info = env.step(DOWN)
    assert reward == -2.0
    np.testing.assert_array_equal(info["phi"], [1.0, 0.0])
    env.unwrapped.set_preference([-50.0, 3.0])
    env.reset(seed=0, options={"map_index": 0, "start_cell": (7, 3)})
    assert env.step(LEFT)[1] == 3.0


@pytest.mark.parametrize("bad", [[1.0], [1.0, 2.0, 3.0], [float("nan"), 1.0], [float("inf"), 1.0]])
def test_bad_preference_is_rejected_with_a_clear_error(bad):
    with pytest.raises(ValueError, match="preference vector"):
        GridWorldEnv().set_preference(bad)


def test_bad_reset_options_are_rejected():
    with pytest.raises(ValueError, match="map_index"):
        GridWorldEnv().reset(options={"map_index": 2})
    with pytest.raises(ValueError, match="start_cell"):
        GridWorldEnv().reset(options={"map_index": 0, "start_cell": (0, 0)})


def test_same_seed_same_episode():
    def rollout(seed):
        env = make()
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        for action in [UP, LEFT, LEFT, UP, STAY]:
            obs, reward, terminated, truncated, _ = env.step(action)
            trace.append(obs)
            if terminated or truncated:
                break
        return np.stack(trace)

    np.testing.assert_array_equal(rollout(7), rollout(7))
    assert any(not np.array_equal(rollout(7), rollout(s)) for s in range(8, 20))



def test_ansi_render_draws_the_map_and_the_agent_where_the_observation_has_it():
    env = gym.make("prefvec/GridWorld-v0", render_mode="ansi")
    obs, _ = env.reset(seed=3)
    planes = obs.reshape(10, 10, 3)
    for _ in range(2):
        lines = env.render().splitlines()
        assert len(lines) == 10 and all(len(line) == 10 for line in lines)
        agent = tuple(np.argwhere(planes[:, :, 0] == 1)[0])
        assert lines[agent[0]][agent[1]] == "@"
        for (row, column), char in np.ndenumerate(np.array([list(line) for line in lines])):
            if (row, column) != agent:
                expected = "G" if planes[row, column, 2] else ("#" if planes[row, column, 1] else ".")
                assert char == expected
        obs, *_ = env.step(4)  # stay: the frame after a step shows the same cell
        planes = obs.reshape(10, 10, 3)
    plain = gym.make("prefvec/GridWorld-v0")
    plain.reset(seed=3)
    assert plain.render() is None  # no render mode, no frame
