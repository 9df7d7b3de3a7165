"""Exact speed-ups of highway-env 1.12's intersection simulation: the same trajectories, faster.

A profile of random Intersection steps (docs/performance.md, "Intersection", has the shares) spends
most of its time in ``RoadNetwork.get_closest_lane_index`` (every vehicle, every sub-step, every
lane, one Python call each), in predicting the same trajectories again for every vehicle pair in
``RegulatedRoad.enforce_road_rules``, in collision pre-checks through ``np.linalg.norm``, in
building pandas frames in ``KinematicObservation.observe``, in ``Road.neighbour_vehicles`` and in
scalar ``np.clip`` calls of the vehicle models. The classes below remove that work without changing
one bit of what highway-env computes:

- ``FastRoadNetwork`` (``rllib_prefvec.envs.highway_lanes``) computes every lane's distance, for
  all the vehicles of a sub-step at once, in a few numpy operations; near a tie or a circular
  lane's cut the stock method decides. Its straight and circular lanes remember the
  ``local_coordinates`` of the last positions asked about (a pure function of the position's
  values, which are the key): most calls within a sub-step repeat one.
- ``FastRegulatedRoad`` predicts each vehicle's trajectory once per ``enforce_road_rules`` (the
  prediction depends only on the vehicle's state, which enforcing the rules does not change),
  screens all pairs and time steps in one array operation, and runs highway-env's own exact
  checks only on the pairs the screen cannot rule out. Its
  ``Road.step`` skips, with a margin, only the vehicle pairs highway-env's own pre-check skips.
- ``FastKinematicObservation`` builds the same float64 table with numpy instead of pandas, applies
  highway-env's own ``lmap`` and clip to the same columns, and shuffles with the same generator.
- ``FastRegulatedRoad.neighbour_vehicles`` hands highway-env's own method only the vehicles a
  float-arithmetic screen cannot rule off the lane (``_LaneScreen``).
- ``FastIDMVehicle`` (``rllib_prefvec.envs.highway_vehicles``) runs highway-env's own ``act``,
  ``acceleration`` and ``steering_control`` with ``np.clip`` answering scalars in Python, numpy's
  value and type.

Everything else is highway-env as it is. ``tests/test_highway_speedups.py`` replays seeded
episodes through the stock and the fast env and asserts bit-equal observations, rewards, φ,
terminations and vehicle states. The patch points belong upstream; they stay in this module.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from highway_env import utils
from highway_env.envs.common.observation import KinematicObservation
from highway_env.envs.intersection_env import IntersectionEnv as HighwayIntersectionEnv
from highway_env.road.regulation import RegulatedRoad
from highway_env.road.road import LaneIndex, Road

# _LaneTable: where checkpoints pickled before highway_lanes.py existed look it up.
from rllib_prefvec.envs.highway_lanes import (  # noqa: F401
    CIRCULAR, STRAIGHT, TIE_TOLERANCE, FastRoadNetwork, _LaneTable, remember_local_coordinates)
from rllib_prefvec.envs.highway_vehicles import FastIDMVehicle

__all__ = ["FastIntersectionEnv", "FastKinematicObservation", "FastRegulatedRoad", "FastRoadNetwork"]


class _PreScreenedCollisionsRoad(Road):
    """``Road.step`` that skips the vehicle pairs highway-env's own spherical pre-check would skip.

    ``RoadObject.handle_collisions`` does nothing for a pair farther apart than
    ``(diagonal_1 + diagonal_2) / 2 + speed_1 * dt``. ``math.hypot`` on floats tells those pairs
    apart at a fraction of the cost of ``np.linalg.norm``; every other pair goes through
    highway-env's check, in highway-env's order.
    """

    def step(self, dt: float) -> None:
        # Each vehicle's step ends in on_state_update, which looks its lane up; no vehicle's step
        # reads another's lane, so the lookups are answered together once all have moved. With
        # history recorded, on_state_update copies the vehicle (its lane too) at once: not batched.
        batched = isinstance(self.network, FastRoadNetwork) and not self.record_history
        if batched:
            self.network.collect_lookups()
        try:
            for vehicle in self.vehicles:
                vehicle.step(dt)
        except BaseException:
            if batched:
                self.network.drop_collected()
            raise
        if batched:
            self.network.answer_collected(self.vehicles)
        vehicles = self.vehicles
        states = [(float(v.position[0]), float(v.position[1]), v.diagonal / 2, v.speed * dt) for v in vehicles]
        for i, vehicle in enumerate(vehicles):
            x, y, half_diagonal, travel = states[i]
            for j in range(i + 1, len(vehicles)):
                other_x, other_y, other_half_diagonal, _ = states[j]
                reach = half_diagonal + other_half_diagonal + travel
                # "not farther" rather than "nearer", so a NaN position still reaches highway-env's check.
                if not math.hypot(other_x - x, other_y - y) > reach + TIE_TOLERANCE * (1.0 + abs(reach)):
                    vehicle.handle_collisions(vehicles[j], dt)
            for other in self.objects:
                vehicle.handle_collisions(other, dt)


class _LaneScreen:
    """Whether ``lane.on_lane(position, margin=margin)`` may accept a position, in float arithmetic.

    ``on_lane`` accepts longitudinal s in [-VEHICLE_LENGTH, length + VEHICLE_LENGTH) and lateral
    |l| <= width / 2 + margin. On a straight lane the screen computes (s, l) as
    ``local_coordinates`` does, up to rounding; on a circular lane it keeps the ring of those radii
    and, inside it, the disc around the lane point at s = length / 2 whose radius is the arc to
    either end (length / 2 + VEHICLE_LENGTH) plus |l|. Both bounds keep a margin far above rounding.
    Python floats, not numpy: for the ~10 vehicles of a scene, numpy's per-call cost dominates.
    """

    def __init__(self, lane: Any, margin: float) -> None:
        self.lane = lane  # held, so the id it is cached under stays this lane's
        self.straight = type(lane) in STRAIGHT
        along, across = lane.length / 2 + lane.VEHICLE_LENGTH, lane.width / 2 + margin
        self.across = _with_margin(across)
        if self.straight:
            self.x0, self.y0 = np.asarray(lane.start, dtype=np.float64).tolist()
            (self.dx, self.dy), (self.lx, self.ly) = np.asarray(lane.direction).tolist(), np.asarray(
                lane.direction_lateral).tolist()
            self.middle, self.along = lane.length / 2, _with_margin(along)
        else:
            self.x0, self.y0 = np.asarray(lane.center, dtype=np.float64).tolist()
            self.radius = float(lane.radius)
            self.mx, self.my = np.asarray(lane.position(lane.length / 2, 0), dtype=np.float64).tolist()
            self.reach = _with_margin(along + across)

    def may_accept(self, x: float, y: float) -> bool:
        """False only where ``on_lane`` certainly rejects; a NaN position may be accepted."""
        dx, dy = x - self.x0, y - self.y0
        if self.straight:
            outside = (abs(dx * self.dx + dy * self.dy - self.middle) > self.along
                       or abs(dx * self.lx + dy * self.ly) > self.across)
        else:
            outside = (abs(math.hypot(dx, dy) - self.radius) > self.across
                       or math.hypot(x - self.mx, y - self.my) > self.reach)
        return not outside


def _with_margin(bound: float) -> float:
    return bound + TIE_TOLERANCE * (1.0 + abs(bound))


class _PreScreenedNeighboursRoad(Road):
    """``Road.neighbour_vehicles`` that only looks at the vehicles and objects that may be on the lane.

    highway-env computes every other vehicle's lane coordinates (one Python call each) to keep those
    ``on_lane`` accepts. A float-arithmetic screen (``_LaneScreen``) drops those it
    certainly rejects; highway-env's own method then runs on the rest, in their order, so it picks
    the same front and rear vehicles. With ``neighbour_vehicles_connected_lanes`` it also searches
    the connected lanes, and runs unscreened, as it does on lanes other than straight and circular.
    """

    _screens: dict[int, _LaneScreen] | None = None

    def neighbour_vehicles(self, vehicle: Any, lane_index: LaneIndex = None) -> tuple[Any, Any]:
        lane_index = lane_index or vehicle.lane_index
        others = self.vehicles + self.objects
        if not lane_index or self.neighbour_vehicles_connected_lanes or not others:
            return super().neighbour_vehicles(vehicle, lane_index)
        lane = self.network.get_lane(lane_index)
        if type(lane) not in STRAIGHT + CIRCULAR or lane.length < 0:
            return super().neighbour_vehicles(vehicle, lane_index)
        if self._screens is None:
            self._screens = {}
        screen = self._screens.get(id(lane))
        if screen is None or screen.lane is not lane:
            screen = self._screens[id(lane)] = _LaneScreen(lane, margin=1)
        vehicles, objects = self.vehicles, self.objects
        # highway-env's loop runs over self.vehicles + self.objects: hand it those that may be on the lane.
        self.vehicles = [other for other in others if screen.may_accept(*other.position.tolist())]
        self.objects = []
        try:
            return super().neighbour_vehicles(vehicle, lane_index)
        finally:
            self.vehicles, self.objects = vehicles, objects


class FastRegulatedRoad(RegulatedRoad, _PreScreenedCollisionsRoad, _PreScreenedNeighboursRoad):
    """``RegulatedRoad`` that predicts each vehicle's trajectory once per ``enforce_road_rules``.

    Its ``step`` is ``RegulatedRoad.step``, whose ``super().step`` is the pre-screened ``Road.step``;
    its ``neighbour_vehicles`` is the pre-screened one.
    """

    _trajectories: dict[tuple[int, int, float], tuple[np.ndarray, tuple[Any, ...], tuple[Any, ...]]] | None = None
    _may_meet: dict[tuple[int, float], tuple[dict[int, int], list[list[bool]]]] | None = None

    def enforce_road_rules(self) -> None:
        self._trajectories, self._may_meet = {}, {}
        try:
            super().enforce_road_rules()
        finally:
            self._trajectories, self._may_meet = None, None

    def _trajectory(self, vehicle: Any, horizon: int, step: float) -> tuple[np.ndarray, tuple[Any, ...], tuple[Any, ...]]:
        key = (id(vehicle), horizon, step)
        if key not in self._trajectories:
            positions, headings = vehicle.predict_trajectory_constant_speed(np.arange(step, horizon, step))
            self._trajectories[key] = (np.array(positions, dtype=np.float64).reshape(-1, 2), positions, headings)
        return self._trajectories[key]

    def _pairs_that_may_meet(self, horizon: int, step: float) -> tuple[dict[int, int], list[list[bool]]]:
        """Per pair of this road's vehicles, whether any predicted time step brings them within
        ``v1.LENGTH`` (with a margin): every pair of one ``enforce_road_rules`` in one array operation.
        enforce_road_rules checks every pair, so every vehicle's trajectory is predicted anyway."""
        key = (horizon, step)
        if key not in self._may_meet:
            trajectories = [self._trajectory(vehicle, horizon, step)[0] for vehicle in self.vehicles]
            rows = {id(vehicle): row for row, vehicle in enumerate(self.vehicles)}
            if len({len(trajectory) for trajectory in trajectories}) != 1:  # unequal lengths: pair by pair
                self._may_meet[key] = ({}, [])
            else:
                stacked = np.stack(trajectories)  # (vehicles, times, 2)
                gaps = np.sqrt(np.sum((stacked[None, :] - stacked[:, None]) ** 2, axis=-1))
                reach = np.array([vehicle.LENGTH for vehicle in self.vehicles], dtype=np.float64) + TIE_TOLERANCE
                # a NaN gap may meet too
                self._may_meet[key] = (rows, (~(gaps > reach[:, None, None])).any(axis=-1).tolist())
        return self._may_meet[key]

    def is_conflict_possible(self, v1: Any, v2: Any, horizon: int = 3, step: float = 0.25) -> bool:
        if self._trajectories is None:  # called from outside enforce_road_rules: nothing cached
            return RegulatedRoad.is_conflict_possible(v1, v2, horizon, step)
        rows, may_meet = self._pairs_that_may_meet(horizon, step)
        if id(v1) in rows and id(v2) in rows and not may_meet[rows[id(v1)]][rows[id(v2)]]:
            return False
        stacked_1, positions_1, headings_1 = self._trajectory(v1, horizon, step)
        stacked_2, positions_2, headings_2 = self._trajectory(v2, horizon, step)
        steps = min(len(positions_1), len(positions_2))
        gaps = np.sqrt(np.sum((stacked_2[:steps] - stacked_1[:steps]) ** 2, axis=1))
        # The screen keeps a margin; highway-env's own pre-check and rectangle test then decide.
        for t in np.flatnonzero(~(gaps > v1.LENGTH + TIE_TOLERANCE)):  # a NaN gap is checked too
            if np.linalg.norm(positions_2[t] - positions_1[t]) > v1.LENGTH:
                continue
            if utils.rotated_rectangles_intersect(
                (positions_1[t], 1.5 * v1.LENGTH, 0.9 * v1.WIDTH, headings_1[t]),
                (positions_2[t], 1.5 * v2.LENGTH, 0.9 * v2.WIDTH, headings_2[t]),
            ):
                return True
        return False


class FastKinematicObservation(KinematicObservation):
    """``KinematicObservation`` built with numpy instead of pandas: the same values, bit for bit."""

    def observe(self) -> np.ndarray:
        if not self.env.road:
            return np.zeros(self.space().shape)
        records = [self.observer_vehicle.to_dict()]
        close_vehicles = self.env.road.close_objects_to(
            self.observer_vehicle,
            self.env.PERCEPTION_DISTANCE,
            count=self.vehicles_count - 1,
            see_behind=self.see_behind,
            sort=self.order == "sorted",
            vehicles_only=not self.include_obstacles,
        )
        if close_vehicles:
            origin = self.observer_vehicle if not self.absolute else None
            records += [
                v.to_dict(origin, observe_intentions=self.observe_intentions)
                for v in close_vehicles[-self.vehicles_count + 1 :]
            ]
        # pandas fills a feature missing from a record with NaN; so does this table.
        table = np.array([[record.get(f, np.nan) for f in self.features] for record in records], dtype=np.float64)
        if self.normalize:
            self._normalize_columns(table)
        obs = np.zeros((max(self.vehicles_count, len(records)), len(self.features)))
        obs[: len(records)] = table
        if self.order == "shuffled":
            self.env.np_random.shuffle(obs[1:])
        return obs.astype(self.space().dtype)

    def _normalize_columns(self, table: np.ndarray) -> None:
        """``normalize_obs`` on the array's columns (it fills ``features_range`` the same way first)."""
        if not self.features_range:
            super().normalize_obs({})  # fills the default ranges from the road, as highway-env does
        for feature, f_range in self.features_range.items():
            if feature in self.features:
                column = self.features.index(feature)
                table[:, column] = utils.lmap(table[:, column], [f_range[0], f_range[1]], [-1, 1])
                if self.clip:
                    table[:, column] = np.clip(table[:, column], -1, 1)


STOCK_IDM_PATH = "highway_env.vehicle.behavior.IDMVehicle"
FAST_IDM_PATH = f"{FastIDMVehicle.__module__}.FastIDMVehicle"


class FastIntersectionEnv(HighwayIntersectionEnv):
    """highway-env's ``intersection-v0`` on the exact speed-ups above."""

    def configure(self, config: dict | None) -> None:
        super().configure(config)
        # The other vehicles are highway-env's IDM vehicles on the scalar clip (a config that names
        # another class keeps it).
        if self.config.get("other_vehicles_type") == STOCK_IDM_PATH:
            self.config["other_vehicles_type"] = FAST_IDM_PATH

    def define_spaces(self) -> None:
        super().define_spaces()
        if type(self.observation_type) is KinematicObservation:
            self.observation_type = FastKinematicObservation(self, **self.config["observation"])

    def _make_road(self) -> None:
        super()._make_road()
        stock = self.road
        network = FastRoadNetwork()
        network.graph = stock.network.graph
        remember_local_coordinates(network.graph)
        self.road = FastRegulatedRoad(
            network=network,
            vehicles=stock.vehicles,
            obstacles=stock.objects,
            np_random=stock.np_random,
            record_history=stock.record_history,
            neighbour_vehicles_connected_lanes=stock.neighbour_vehicles_connected_lanes,
        )
