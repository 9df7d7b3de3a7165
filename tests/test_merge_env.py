"""The SUMO Merge env against the env contract and the rules of docs/design.md, with the real SUMO."""

import os
import signal

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rllib_prefvec  # noqa: F401  (registers the envs)
from rllib_prefvec.envs import merge_network
from rllib_prefvec.envs.merge import (EGO_ID, MAX_EPISODE_STEPS, OBSERVATION_NAMES, MergeEnv,
                                      SumoSimulationError)
from rllib_prefvec.envs.merge_network import MAIN_IN, MAIN_OUT, RAMP, build_merge_network


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("sumo_cache")


@pytest.fixture
def env(cache_dir):
    environment = MergeEnv(network_cache_dir=cache_dir)
    yield environment
    environment.close()


def rollout(env, seed, actions):
    observations = [env.reset(seed=seed)[0]]
    for action in actions:
        observation, _, terminated, truncated, _ = env.step(action)
        observations.append(observation)
        if terminated or truncated:
            break
    return np.array(observations)


def test_passes_gymnasiums_env_checker(env):
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (len(OBSERVATION_NAMES),)


def test_gymnasium_make_after_importing_the_package(cache_dir):
    environment = gym.make("prefvec/Merge-v0", network_cache_dir=cache_dir)
    try:
        observation, info = environment.reset(seed=0)
        assert environment.observation_space.contains(observation)
        np.testing.assert_array_equal(info["phi"], [0.0, 0.0])
        assert environment.unwrapped.feature_names == ("collision", "distance_km")
        np.testing.assert_array_equal(environment.unwrapped.target_preference, [-1e6, 1.0])
    finally:
        environment.close()


def test_the_road_has_the_published_lane_lengths(env):
    # The published merge.net.xml (GitHub szkLaszlo/PrefVec, sumo_simulations/): main road 227.17 m
    # before the junction and 148.26 m after it, ramp 179.17 m, both junction lanes 24.57 m.
    env.reset(seed=0)
    lane = env._sumo.lane
    lengths = {edge: lane.getLength(f"{edge}_0") for edge in (MAIN_IN, RAMP, MAIN_OUT)}
    assert lengths == pytest.approx({MAIN_IN: 227.17, RAMP: 179.17, MAIN_OUT: 148.26}, abs=0.005)
    internal = [lane.getLength(name) for name in lane.getIDList() if name.startswith(":")]
    assert internal == pytest.approx([24.57, 24.57], abs=0.005)


def test_the_ego_enters_after_ten_seconds_of_uncooperative_highway_traffic(env):
    types, speeds, positions, ramp = set(), [], [], None
    for seed in range(20):
        env.reset(seed=seed)
        sumo = env._sumo
        ramp = env._edge_lengths[RAMP]
        assert 10.0 <= sumo.simulation.getTime() <= 10.25  # entered at 10 s, then its speed set one step on
        ego_xy = np.array(sumo.vehicle.getPosition(EGO_ID))
        others = [v for v in sumo.vehicle.getIDList() if v != EGO_ID]
        for other in others:
            types.add(sumo.vehicle.getTypeID(other))
            # The published cars: they brake at most 0.5 m/s², even in an emergency, and keep no gap.
            assert sumo.vehicle.getDecel(other) == sumo.vehicle.getEmergencyDecel(other) == 0.5
            assert sumo.vehicle.getMinGap(other) == 0.0
            assert np.linalg.norm(np.array(sumo.vehicle.getPosition(other)) - ego_xy) >= 10.0 - 0.5  # one step on
        assert others, "10 s of arrivals at 0.5 per second left the road empty"
        speeds.append(env._ego["speed"])
        positions.append(env._depart_pos)
        # The paper: a speed from which the ego can stop before the ramp's end at 0.5 m/s per 0.1 s.
        assert env._ego["speed"] ** 2 <= 2 * 5.0 * (ramp - env._depart_pos) + 1e-6 and env._ego["speed"] <= 35.0
    assert types == {"car1", "car2", "car3"}
    assert max(positions) > 0.75 * ramp and min(positions) < 0.25 * ramp  # anywhere on the ramp


def test_a_crash_into_highway_traffic_sets_the_collision_feature_and_terminates(env):
    env.reset(seed=0)
    main_in, ramp = env._edge_lengths[MAIN_IN], env._edge_lengths[RAMP]
    # Ego 20 m before the merge at 15 m/s; a highway car 34 m before it at 20 m/s: they meet in the junction.
    env.reset(seed=0, options={"traffic": [(main_in - 34.0, 20.0)], "ego_position_m": ramp - 20.0,
                               "ego_speed_ms": 15.0})
    for _ in range(50):
        observation, reward, terminated, truncated, info = env.step(1)
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["is_collision"] and not info["is_success"]
    assert info["phi"][0] == 1.0 and 0.0 < info["phi"][1] < 0.005
    assert reward == pytest.approx(float(np.dot(info["phi"], [-1e6, 1.0])))
    assert env.observation_space.contains(observation)


def test_an_empty_road_is_driven_to_the_end_and_the_distance_feature_sums_to_the_route(env):
    env.reset(seed=0, options={"traffic": [], "ego_position_m": 10.0, "ego_speed_ms": 0.0})
    start_progress = env._ego["travelled"]
    distance_km = 0.0
    for step in range(MAX_EPISODE_STEPS):
        observation, reward, terminated, truncated, info = env.step(2)
        assert reward == pytest.approx(info["phi"][1])  # no collision: reward = distance
        distance_km += info["phi"][1]
        if terminated or truncated:
            break
    assert terminated and info["is_success"] and not info["is_collision"]
    assert distance_km * 1000 == pytest.approx(env._route_length - 10.0 - start_progress, abs=0.01)
    assert observation[OBSERVATION_NAMES.index("route_progress")] == 1.0


@pytest.mark.parametrize("time_limit, at_limit", [("terminal", (True, False)), ("truncate", (False, True))])
def test_keeping_still_ends_after_250_steps_as_the_time_limit_mode_says(cache_dir, time_limit, at_limit):
    env = MergeEnv(network_cache_dir=cache_dir, time_limit=time_limit)
    try:
        env.reset(seed=1, options={"traffic": [], "ego_position_m": 10.0, "ego_speed_ms": 0.0})
        for step in range(1, MAX_EPISODE_STEPS + 1):
            _, _, terminated, truncated, info = env.step(0)
            if terminated or truncated:
                break
        assert (terminated, truncated) == at_limit and step == MAX_EPISODE_STEPS and info["time_limit"]
        assert not info["is_success"] and not info["is_collision"]
    finally:
        env.close()


def test_observations_stay_in_their_bounds_under_random_driving(env):
    rng = np.random.default_rng(0)
    for seed in range(3):
        observations = rollout(env, seed, rng.integers(3, size=MAX_EPISODE_STEPS))
        assert np.all(observations >= env.observation_space.low)
        assert np.all(observations <= env.observation_space.high)


def test_same_seed_and_actions_give_the_same_observations(env):
    actions = np.random.default_rng(1).integers(3, size=120)
    first, second = rollout(env, 7, actions), rollout(env, 7, actions)
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first[:5], rollout(env, 8, actions)[:5])


def test_a_second_libsumo_env_in_one_process_is_refused_with_the_alternative(env, cache_dir):
    with pytest.raises(RuntimeError, match="backend='traci'"):
        MergeEnv(network_cache_dir=cache_dir)
    env.close()
    MergeEnv(network_cache_dir=cache_dir).close()  # free again once the first is closed


def test_traci_backend_runs_several_per_process_and_matches_libsumo(env, cache_dir):
    actions = np.random.default_rng(2).integers(3, size=80)
    libsumo_run = rollout(env, 3, actions)
    first, second = MergeEnv(backend="traci", network_cache_dir=cache_dir), MergeEnv(backend="traci",
                                                                                     network_cache_dir=cache_dir)
    try:
        np.testing.assert_array_equal(rollout(first, 3, actions), libsumo_run)
        np.testing.assert_array_equal(rollout(second, 3, actions), libsumo_run)
    finally:
        first.close()
        second.close()


def test_a_dead_sumo_raises_an_error_that_says_so(cache_dir):
    environment = MergeEnv(backend="traci", network_cache_dir=cache_dir)
    try:
        environment.reset(seed=0)
        environment._sumo._process.send_signal(signal.SIGKILL)
        environment._sumo._process.wait()
        with pytest.raises(SumoSimulationError, match=r"SUMO \(traci\) failed during step"):
            environment.step(1)
        environment.reset(seed=0)  # a new SUMO starts
        environment.step(1)
    finally:
        environment.close()


def test_the_network_is_built_once_then_reused_and_rebuilt_when_its_inputs_change(tmp_path, monkeypatch):
    first = build_merge_network(tmp_path)
    assert first.built_now and first.net_file.is_file()
    built_at = first.net_file.stat().st_mtime_ns
    again = build_merge_network(tmp_path)
    assert not again.built_now and again.net_file == first.net_file
    assert again.net_file.stat().st_mtime_ns == built_at
    monkeypatch.setattr(merge_network, "MAIN_AFTER_M", merge_network.MAIN_AFTER_M + 10.0)
    changed = build_merge_network(tmp_path)
    assert changed.built_now and changed.net_file != first.net_file


def test_missing_sumo_binaries_give_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="netconvert.*eclipse-sumo"):
        MergeEnv(network_cache_dir=tmp_path / "empty", sumo_home=tmp_path / "no_sumo")
    with pytest.raises(FileNotFoundError, match="'sumo'.*eclipse-sumo"):
        MergeEnv(backend="traci", network_cache_dir=tmp_path / "empty2",
                 sumo_home=_netconvert_only_home(tmp_path))


def _netconvert_only_home(tmp_path):
    """A SUMO home whose bin/ has the real netconvert but no sumo."""
    home = tmp_path / "partial_sumo"
    (home / "bin").mkdir(parents=True)
    (home / "bin" / "netconvert").symlink_to(merge_network.sumo_binary("netconvert"))
    return home


@pytest.mark.parametrize("kwargs, message", [
    ({"backend": "sumo-gui"}, "backend must be one of"),
    ({"traffic_rate_per_s": -1.0}, "traffic_rate_per_s is a probability per second"),
    ({"traffic_rate_per_s": 1.5}, "traffic_rate_per_s is a probability per second"),
    ({"preference": [1.0]}, "one weight per reward feature"),
    ({"target_preference": [-100.0]}, "one weight per reward feature"),
    ({"initial_ego_speed_ms": -1.0}, "initial_ego_speed_ms must be None or in"),
])
def test_bad_arguments_are_rejected(kwargs, message, cache_dir):
    with pytest.raises(ValueError, match=message):
        MergeEnv(network_cache_dir=cache_dir, **kwargs)


def test_an_env_dropped_without_close_frees_libsumo_for_the_next(cache_dir):
    import gc

    dropped = MergeEnv(network_cache_dir=cache_dir)
    dropped.reset(seed=0)
    del dropped
    gc.collect()
    environment = MergeEnv(network_cache_dir=cache_dir)
    try:
        observation, _ = environment.reset(seed=0)
        assert environment.observation_space.contains(observation)
    finally:
        environment.close()


def test_a_traci_sumo_dies_with_an_env_process_that_crashed(cache_dir):
    import subprocess
    import sys
    import time

    # The env process dies after starting SUMO and before connecting: SUMO would wait for its client forever.
    probe = (
        "import os, traci; from rllib_prefvec.envs.merge import MergeEnv\n"
        "def crash(port, proc, **kwargs):\n"
        "    print(proc.pid, flush=True); os._exit(1)\n"
        "traci.connect = crash\n"
        f"MergeEnv(backend='traci', network_cache_dir={str(cache_dir)!r}).reset(seed=0)\n"
    )
    completed = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    sumo_pid = int(completed.stdout.split()[-1])
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and _alive(sumo_pid):
        time.sleep(0.1)
    alive = _alive(sumo_pid)
    if alive:
        os.kill(sumo_pid, signal.SIGKILL)
    assert not alive, f"SUMO {sumo_pid} outlived its env process"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as handle:  # a zombie is dead, only not yet reaped
        return handle.read().split()[2] != "Z"


def test_a_merge_env_refuses_to_be_pickled_so_a_checkpoint_resumes_it_with_fresh_episodes():
    import pickle

    from rllib_prefvec.algorithm.resumable_env_runner import _dumps

    env = MergeEnv()
    try:
        with pytest.raises(TypeError, match="running SUMO simulation"):
            _dumps(env)  # what ResumableEnvRunner tries at every checkpoint
        with pytest.raises(TypeError):
            pickle.dumps(env)
    finally:
        env.close()


def test_a_runs_own_w_T_weights_the_reward_and_a_fixed_initial_speed_starts_every_episode(cache_dir):
    # The paper's Fig. 2c: collision weights -100 / -1000 / -1e6; its auxiliary run starts the ego standing.
    env = MergeEnv(network_cache_dir=cache_dir, target_preference=[-100.0, 1.0], initial_ego_speed_ms=0.0)
    try:
        assert env.target_preference.tolist() == [-100.0, 1.0] and env.preference.tolist() == [-100.0, 1.0]
        assert MergeEnv.target_preference.tolist() == [-1e6, 1.0]  # the class's w_T is untouched
        ego_speed = OBSERVATION_NAMES.index("ego_speed")
        for seed in range(3):
            observation, _ = env.reset(seed=seed)
            assert observation[ego_speed] == 0.0
            _, reward, _, _, info = env.step(1)  # keep speed: standing still, no distance
            assert reward == pytest.approx(float(np.dot(info["phi"], [-100.0, 1.0])))
        observation, _ = env.reset(seed=0, options={"ego_speed_ms": 5.0})  # a reset's option still wins
        assert observation[ego_speed] == pytest.approx(5.0 / 50.0)
    finally:
        env.close()
    # The default draws the speed, so standing at every reset would be a coincidence.
    env = MergeEnv(network_cache_dir=cache_dir)
    try:
        speeds = [env.reset(seed=seed)[0][OBSERVATION_NAMES.index("ego_speed")] for seed in range(3)]
        assert max(speeds) > 0.0
    finally:
        env.close()
