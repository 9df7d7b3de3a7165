"""The exact highway-env speed-ups against stock highway-env: the same simulation, bit for bit."""

import itertools
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from highway_env.envs.common.observation import KinematicObservation
from highway_env.road.lane import CircularLane, SineLane, StraightLane
from highway_env.road.regulation import RegulatedRoad
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle

from rllib_prefvec.envs.highway_speedups import (
    FastIntersectionEnv,
    FastKinematicObservation,
    FastRegulatedRoad,
    FastRoadNetwork,
)
from rllib_prefvec.envs.highway_vehicles import FastIDMVehicle, clip_scalars_like_numpy
from rllib_prefvec.envs.intersection import IntersectionEnv


@pytest.fixture(scope="module")
def scene():
    """A fast Intersection after a few steps: its road, its network and its vehicles."""
    env = IntersectionEnv()
    env.reset(seed=3)
    for action in (2, 2, 1):
        env.step(action)
    yield env.highway_env
    env.close()


def fast_copy(network: RoadNetwork) -> FastRoadNetwork:
    fast = FastRoadNetwork()
    for _from, to_dict in network.graph.items():
        for _to, lanes in to_dict.items():
            for lane in lanes:
                fast.add_lane(_from, _to, lane)
    return fast


def test_the_fast_env_runs_on_the_fast_parts_and_the_stock_env_does_not():
    fast, stock = IntersectionEnv(), IntersectionEnv(fast_simulation=False)
    fast.reset(seed=0), stock.reset(seed=0)
    assert type(fast.highway_env) is FastIntersectionEnv
    assert type(fast.highway_env.road) is FastRegulatedRoad and type(fast.highway_env.road.network) is FastRoadNetwork
    assert type(fast.highway_env.observation_type) is FastKinematicObservation
    others = [v for v in fast.highway_env.road.vehicles if v is not fast.highway_env.vehicle]
    assert others and all(type(v) is FastIDMVehicle for v in others)
    assert all(type(v) is IDMVehicle for v in stock.highway_env.road.vehicles if v is not stock.highway_env.vehicle)
    assert type(stock.highway_env.road) is RegulatedRoad and type(stock.highway_env.road.network) is RoadNetwork
    assert type(stock.highway_env.observation_type) is KinematicObservation


def test_closest_lane_matches_stock_everywhere_on_the_intersection(scene):
    network = scene.road.network
    rng = np.random.default_rng(0)
    positions = rng.uniform(-120, 120, size=(3000, 2))
    headings = rng.uniform(-4 * np.pi, 4 * np.pi, size=3000)  # vehicles' headings are not wrapped
    for position, heading in zip(positions, headings):
        for h in (float(heading), None):
            assert network.get_closest_lane_index(position, h) == RoadNetwork.get_closest_lane_index(network, position, h)


def test_closest_lane_at_the_exact_ties_where_lanes_meet_matches_stock(scene):
    network = scene.road.network
    lanes = [(index, network.get_lane(index)) for index in network._lane_table.indexes]
    # Where one lane ends the next begins: both are at distance 0, stock picks the first.
    for _, lane in lanes:
        for position in (lane.position(0.0, 0.0), lane.position(lane.length, 0.0)):
            heading = lane.heading_at(0.0)
            assert network.get_closest_lane_index(position, heading) == RoadNetwork.get_closest_lane_index(
                network, position, heading)


def test_closest_lane_across_a_circular_lanes_cut_matches_stock():
    # Opposite its start phase a 3/4-circle's longitudinal coordinate jumps from on the arc to a half
    # turn before it, so the closest lane flips between the arc and a straight lane just outside.
    for start_phase in np.linspace(0.1, 3.0, 8):
        opposite = start_phase + np.pi
        radial, tangent = np.array([np.cos(opposite), np.sin(opposite)]), np.array([-np.sin(opposite), np.cos(opposite)])
        stock = RoadNetwork()
        stock.add_lane("a", "b", CircularLane([0.0, 0.0], 10.0, start_phase, start_phase + 1.5 * np.pi))
        stock.add_lane("c", "d", StraightLane(11 * radial - 5 * tangent, 11 * radial + 5 * tangent))
        fast = fast_copy(stock)
        closest = set()
        for angle in opposite + np.arange(-100, 101) * 4e-16 * opposite:
            position = 10.0 * np.array([np.cos(angle), np.sin(angle)])
            expected = RoadNetwork.get_closest_lane_index(stock, position, None)
            assert fast.get_closest_lane_index(position, None) == expected
            closest.add(expected)
        assert closest == {("a", "b", 0), ("c", "d", 0)}


def test_two_identical_lanes_give_the_first_as_stock_does():
    stock = RoadNetwork()
    for end in ("b", "c"):
        stock.add_lane("a", end, StraightLane([0, 0], [50, 0]))
    fast = fast_copy(stock)
    assert fast.get_closest_lane_index(np.array([10.0, 1.0]), 0.0) == ("a", "b", 0)
    assert RoadNetwork.get_closest_lane_index(stock, np.array([10.0, 1.0]), 0.0) == ("a", "b", 0)


def test_other_lane_types_use_their_own_geometry():
    stock = RoadNetwork()
    stock.add_lane("a", "b", StraightLane([0, 0], [100, 0]))
    stock.add_lane("b", "c", SineLane([0, 6], [100, 6], amplitude=5, pulsation=0.1, phase=0))
    stock.add_lane("c", "d", CircularLane([50, 40], 20, 0, np.pi))
    fast = fast_copy(stock)
    rng = np.random.default_rng(1)
    for position in rng.uniform(-20, 120, size=(500, 2)):
        assert fast.get_closest_lane_index(position, 0.2) == RoadNetwork.get_closest_lane_index(stock, position, 0.2)
    fast.add_lane("d", "e", StraightLane([0, 300], [100, 300]))  # a new lane invalidates the table
    assert fast.get_closest_lane_index(np.array([50.0, 299.0]), 0.0) == ("d", "e", 0)


def test_a_pairs_conflict_matches_stock_with_trajectories_predicted_once(scene):
    road = scene.road
    vehicles = road.vehicles
    assert len(vehicles) >= 4
    predictions = []
    for vehicle in vehicles:
        original = vehicle.predict_trajectory_constant_speed
        vehicle.predict_trajectory_constant_speed = lambda times, original=original: (
            predictions.append(1), original(times))[1]
    try:
        road._trajectories, road._may_meet = {}, {}  # as in enforce_road_rules
        fast = [road.is_conflict_possible(a, b) for i, a in enumerate(vehicles) for b in vehicles[i + 1:]]
        rows, may_meet = road._may_meet[(3, 0.25)]
        screened_out = [not may_meet[rows[id(a)]][rows[id(b)]] for i, a in enumerate(vehicles) for b in vehicles[i + 1:]]
        assert any(screened_out) and not all(screened_out)  # both paths ran
        assert len(predictions) == len(vehicles)
        # Another horizon is another prediction, not the cached one.
        longer = [road.is_conflict_possible(a, b, horizon=6) for i, a in enumerate(vehicles) for b in vehicles[i + 1:]]
        assert len(predictions) == 2 * len(vehicles)
        road._trajectories, road._may_meet = None, None
        assert longer == [bool(RegulatedRoad.is_conflict_possible(a, b, horizon=6))
                          for i, a in enumerate(vehicles) for b in vehicles[i + 1:]]
        # highway-env returns None for "no conflict"; enforce_road_rules only tests the truth value.
        stock = [bool(RegulatedRoad.is_conflict_possible(a, b)) for i, a in enumerate(vehicles) for b in vehicles[i + 1:]]
    finally:
        for vehicle in vehicles:
            del vehicle.predict_trajectory_constant_speed
    assert fast == stock


def test_neighbours_match_stock_for_vehicles_anywhere_and_at_the_corners_of_each_lane(scene):
    road = scene.road
    lanes = [(_from, _to, _id) for _from, to_dict in road.network.graph.items()
             for _to, lanes in to_dict.items() for _id in range(len(lanes))]
    saved = [vehicle.position.copy() for vehicle in road.vehicles]
    rng = np.random.default_rng(1)
    try:
        for trial in range(60):
            for vehicle in road.vehicles:
                vehicle.position = rng.uniform(-60, 60, size=2)
            if trial % 2:  # the extreme corners on_lane(margin=1) still accepts, for one lane each time
                lane = road.network.get_lane(lanes[trial % len(lanes)])
                inside = 1e-9  # the corner itself is lost to rounding either way
                along, across = lane.VEHICLE_LENGTH - inside, lane.width / 2 + 1 - inside
                corners = [(-along, across), (lane.length + along, -across)]
                for vehicle, (s, lateral) in zip(road.vehicles[1:], corners):
                    vehicle.position = np.asarray(lane.position(s, lateral), dtype=np.float64)
                    assert lane.on_lane(vehicle.position, margin=1)
            for vehicle in road.vehicles:
                for lane_index in lanes:
                    assert road.neighbour_vehicles(vehicle, lane_index) == Road.neighbour_vehicles(road, vehicle, lane_index)
        found = [road.neighbour_vehicles(vehicle, lane_index) for vehicle in road.vehicles for lane_index in lanes]
        assert any(front is not None or rear is not None for front, rear in found)  # not an empty comparison
    finally:
        for vehicle, position in zip(road.vehicles, saved):
            vehicle.position = position


def test_the_scalar_clip_returns_numpys_value_and_type_for_every_special_value():
    floats = [np.nan, -0.0, 0.0, 1.0, -1.0, np.inf, -np.inf, 0.5, 2.0, 1e-300, -1e-300]
    kinds = (float, np.float64)
    for x, low, high in itertools.product(floats, repeat=3):
        for kind in kinds:
            expected, got = np.clip(kind(x), low, high), clip_scalars_like_numpy(kind(x), low, high)
            assert type(got) is type(expected)
            assert got.tobytes() == expected.tobytes() or (np.isnan(got) and np.isnan(expected)), (x, low, high)
    for x, low, high in itertools.product([-3, 0, 2, 5], repeat=3):
        for kind in (int, np.int64):
            expected, got = np.clip(kind(x), low, high), clip_scalars_like_numpy(kind(x), low, high)
            assert type(got) is type(expected) and got == expected
    array = np.array([-2.0, 0.5, 3.0])  # anything else is numpy's own clip
    np.testing.assert_array_equal(clip_scalars_like_numpy(array, -1, 1), np.clip(array, -1, 1))


def test_the_fast_idm_vehicle_runs_highway_envs_own_functions():
    for name, owner in (("act", IDMVehicle), ("acceleration", IDMVehicle), ("steering_control", ControlledVehicle)):
        fast, stock = getattr(FastIDMVehicle, name), getattr(owner, name)
        assert fast is not stock and fast.__code__ is stock.__code__  # the same code, not a copy
        assert fast.__globals__["np"].clip is clip_scalars_like_numpy and stock.__globals__["np"] is np


def test_kinematic_observation_matches_pandas_for_each_setting(scene):
    settings = [
        {},  # highway-env's defaults: sorted, relative, default feature ranges from the road
        {"absolute": True, "order": "sorted", "see_behind": True, "vehicles_count": 15},
        {"normalize": False, "vehicles_count": 3, "features": ["presence", "x", "vy", "cos_d", "long_off"]},
        {"clip": False, "features_range": {"x": [-10, 10], "y": [-5, 5]}, "vehicles_count": 20},
    ]
    for setting in settings:
        fast, stock = FastKinematicObservation(scene, **setting), KinematicObservation(scene, **setting)
        np.testing.assert_array_equal(fast.observe(), stock.observe())
        assert fast.features_range == stock.features_range
    # Shuffled: the same rows in the same order from the same generator state.
    state = scene.np_random.bit_generator.state
    stock = KinematicObservation(scene, order="shuffled", vehicles_count=15).observe()
    scene.np_random.bit_generator.state = state
    fast = FastKinematicObservation(scene, order="shuffled", vehicles_count=15).observe()
    assert fast.dtype == stock.dtype == np.float32 and fast.tobytes() == stock.tobytes()


def replay(fast_simulation: bool, episodes: int) -> list:
    """Observations, rewards, φ, ends and every vehicle's state of seeded episodes of fixed actions."""
    env = IntersectionEnv(fast_simulation=fast_simulation)
    trace = []
    for episode in range(episodes):
        actions = np.random.default_rng(episode).integers(env.action_space.n, size=20)
        observation, _ = env.reset(seed=episode)
        trace.append(observation.tobytes())
        for action in actions:
            observation, reward, terminated, truncated, info = env.step(int(action))
            vehicles = [(v.position.tobytes(), float(v.heading), float(v.speed), v.lane_index, v.crashed)
                        for v in env.highway_env.road.vehicles]
            trace.append((observation.tobytes(), reward, info["phi"].tobytes(), terminated, truncated, vehicles))
            if terminated or truncated:
                break
    env.close()
    return trace


@pytest.mark.integration
def test_fifty_seeded_episodes_are_bit_identical_on_stock_and_fast_highway_env():
    # The stock replay in a second process, so the two use both cores.
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        stock_replay = pool.submit(replay, False, 50)
        fast_trace = replay(True, 50)
        stock_trace = stock_replay.result()
    assert len(stock_trace) > 50 * 5  # whole episodes, not just resets
    assert any(entry[3] for entry in stock_trace[1:] if isinstance(entry, tuple))  # some end on a crash or arrival
    for step, (expected, actual) in enumerate(zip(stock_trace, fast_trace, strict=True)):
        assert actual == expected, f"trace entry {step} differs"


def test_a_pickled_network_rebuilds_its_lane_table_and_old_checkpoints_find_its_classes(scene):
    import pickle

    from rllib_prefvec.envs import highway_lanes, highway_speedups

    network = scene.road.network
    position = np.array([3.0, -20.0])
    expected = RoadNetwork.get_closest_lane_index(network, position, 1.0)
    assert network.get_closest_lane_index(position, 1.0) == expected and network._lane_table is not None
    # Checkpoints pickle the env: the table is left out and rebuilt, so a table of another layout
    # (an earlier version's) never comes back from one.
    network._lane_table.length = None
    clone = pickle.loads(pickle.dumps(network))
    assert clone._lane_table is None and clone._collected is None
    assert clone.get_closest_lane_index(position, 1.0) == expected
    # Checkpoints written before the lane search had a module of its own name it under highway_speedups.
    assert highway_speedups._LaneTable is highway_lanes._LaneTable
    assert highway_speedups.FastRoadNetwork is highway_lanes.FastRoadNetwork
    network._lane_table = None


def test_lanes_remember_local_coordinates_by_the_positions_values():
    import pickle

    from rllib_prefvec.envs.highway_lanes import RememberingCircularLane, RememberingStraightLane

    stock_straight = StraightLane([0.0, 0.0], [30.0, 10.0], width=4.0)
    stock_circular = CircularLane([5.0, -5.0], 20.0, 0.1, 1.4, clockwise=False)
    for stock in (stock_straight, stock_circular):
        remembering = {StraightLane: RememberingStraightLane, CircularLane: RememberingCircularLane}[type(stock)]
        lane = remembering.__new__(remembering)
        lane.__dict__.update(stock.__dict__)
        position = np.array([7.0, 2.0])
        assert lane.local_coordinates(position) == stock.local_coordinates(position)
        # highway-env moves vehicles in place: the same array with new values is a new question.
        position += np.array([0.3, -0.1])
        assert lane.local_coordinates(position) == stock.local_coordinates(position)
        assert lane.local_coordinates(position.copy()) == stock.local_coordinates(position)  # a remembered answer
        # Other position types are highway-env's own computation (a float32 array rounds otherwise).
        single = position.astype(np.float32)
        assert lane.local_coordinates(single) == stock.local_coordinates(single)
        assert lane.local_coordinates([7.0, 2.0]) == stock.local_coordinates(np.array([7.0, 2.0]))
        for k in range(200):  # past the memo's size: it starts again and stays right
            moving = np.array([0.1 * k, 1.0 - 0.05 * k])
            assert lane.local_coordinates(moving) == stock.local_coordinates(moving)
        # Checkpoints pickle the env's lanes; what a lane remembers is not part of it.
        clone = pickle.loads(pickle.dumps(lane))
        assert type(clone) is remembering and "_memo" not in clone.__dict__
        assert clone.local_coordinates(position) == stock.local_coordinates(position)


def test_the_fast_env_remembers_on_its_straight_and_circular_lanes_only():
    from rllib_prefvec.envs.highway_lanes import CIRCULAR, STRAIGHT

    env = IntersectionEnv()
    env.reset(seed=0)
    lanes = [lane for to_dict in env.highway_env.road.network.graph.values() for road in to_dict.values() for lane in road]
    assert lanes and {type(lane) for lane in lanes} == {STRAIGHT[1], CIRCULAR[1]}
    env.close()
