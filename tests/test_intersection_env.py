"""The highway-env Intersection against the env contract and the rules of docs/design.md.

highway-env runs at ~20 steps/s here, so each test drives only a few short episodes.
"""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rllib_prefvec  # noqa: F401  (registers the envs)
from rllib_prefvec.envs.intersection import AUTHORS_CONFIG, MAX_EPISODE_STEPS, IntersectionEnv, merge_config

FASTER, IDLE = 2, 1


@pytest.fixture
def env():
    environment = IntersectionEnv()
    yield environment
    environment.close()


def only_the_ego(env, seed):
    """Reset, then remove every other vehicle and stop new ones from spawning."""
    env.reset(seed=seed)
    road = env.highway_env.road
    road.vehicles = [env.highway_env.vehicle]
    env.highway_env.config["spawn_probability"] = 0.0
    return env.highway_env.vehicle


def test_passes_gymnasiums_env_checker(env):
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (15 * 7,)


def test_gymnasium_make_after_importing_the_package():
    environment = gym.make("prefvec/Intersection-v0")
    observation, info = environment.reset(seed=0)
    assert environment.observation_space.contains(observation)
    np.testing.assert_array_equal(info["phi"], [0.0, 0.0, 0.0])
    assert environment.unwrapped.feature_names == ("collision", "high_speed", "arrived")
    np.testing.assert_array_equal(environment.unwrapped.target_preference, [-1000.0, 1.0, 1.0])
    environment.close()


def test_the_authors_configuration_reaches_highway_env(env):
    config = env.highway_env.config
    assert config["observation"]["order"] == "shuffled" and config["observation"]["see_behind"] is True
    assert config["action"]["target_speeds"] == [0, 4.5, 9] and config["action"]["lateral"] is False
    assert (config["duration"], config["policy_frequency"], config["simulation_frequency"]) == (13, 1, 15)
    assert (config["initial_vehicle_count"], config["spawn_probability"]) == (10, 0.6)


def test_user_overrides_merge_into_the_nested_defaults():
    environment = IntersectionEnv(config={"observation": {"vehicles_count": 5}, "duration": 8})
    observation, _ = environment.reset(seed=0)
    observation_config = environment.highway_env.config["observation"]
    assert observation.shape == (5 * 7,) and environment.observation_space.shape == (35,)
    assert observation_config["absolute"] is True and observation_config["order"] == "shuffled"
    assert environment.highway_env.config["duration"] == 8
    environment.close()
    assert AUTHORS_CONFIG["observation"]["vehicles_count"] == 15  # the defaults were not mutated


def test_merge_config_is_recursive_and_copies():
    defaults = {"a": {"b": 1, "c": [1, 2]}, "d": 3}
    merged = merge_config(defaults, {"a": {"b": 5}})
    assert merged == {"a": {"b": 5, "c": [1, 2]}, "d": 3}
    merged["a"]["c"].append(3)
    assert defaults["a"]["c"] == [1, 2]


def test_driving_into_a_standing_car_is_a_collision(env):
    from highway_env.vehicle.behavior import IDMVehicle

    ego = only_the_ego(env, seed=0)
    longitudinal, _ = ego.lane.local_coordinates(ego.position)
    blocker = IDMVehicle.make_on_lane(env.highway_env.road, ego.lane_index, longitudinal + 12.0, speed=0.0)
    blocker.target_speed = 0.0  # stands in the ego's lane
    env.highway_env.road.vehicles.append(blocker)
    for _ in range(5):
        _, reward, terminated, truncated, info = env.step(FASTER)
        if terminated or truncated:
            break
    assert terminated and info["is_collision"] and not info["is_success"]
    assert info["phi"][0] == 1.0 and info["phi"][2] == 0.0
    assert reward == pytest.approx(float(np.dot(info["phi"], [-1000.0, 1.0, 1.0])))


def test_an_empty_intersection_is_crossed_to_arrival(env):
    only_the_ego(env, seed=0)
    speed_features = []
    for _ in range(MAX_EPISODE_STEPS):
        observation, reward, terminated, truncated, info = env.step(FASTER)
        speed_features.append(info["phi"][1])
        if terminated or truncated:
            break
    assert terminated and info["is_success"] and not info["is_collision"]
    assert info["phi"][0] == 0.0 and info["phi"][2] == 1.0
    # The speed feature is clip((speed - 7) / 2, 0, 1): at the 9 m/s top speed it is 1.
    assert speed_features[-1] == pytest.approx(np.clip((info["speed"] - 7.0) / 2.0, 0.0, 1.0))
    assert max(speed_features) == pytest.approx(1.0, abs=1e-3)
    assert env.observation_space.contains(observation)


@pytest.mark.parametrize("time_limit, at_limit", [("terminal", (True, False)), ("truncate", (False, True))])
def test_waiting_ends_after_13_decisions_as_the_time_limit_mode_says(time_limit, at_limit):
    env = IntersectionEnv(time_limit=time_limit)
    only_the_ego(env, seed=1)
    for step in range(1, MAX_EPISODE_STEPS + 1):
        _, _, terminated, truncated, info = env.step(0)
        if terminated or truncated:
            break
    assert (terminated, truncated) == at_limit and step == MAX_EPISODE_STEPS and info["time_limit"]
    assert not info["is_success"] and not info["is_collision"]
    env.close()


def test_same_seed_and_actions_give_the_same_observations():
    def run(seed):
        environment = IntersectionEnv()
        observations = [environment.reset(seed=seed)[0]]
        for action in (2, 2, 1, 0, 2):
            observation, _, terminated, truncated, _ = environment.step(action)
            observations.append(observation)
            if terminated or truncated:
                break
        environment.close()
        return np.array(observations)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3)[0], run(4)[0])


def test_rgb_array_render_shows_the_scene_and_changes_as_it_moves():
    env = gym.make("prefvec/Intersection-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3 and first.std() > 0
    env.step(2)
    assert not np.array_equal(env.render(), first)
    env.close()
