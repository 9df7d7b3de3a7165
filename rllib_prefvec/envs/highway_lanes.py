"""The closest-lane search of highway-env 1.12's road network on arrays: the same lane, faster.

highway-env's ``RoadNetwork.get_closest_lane_index`` computes every lane's distance in one Python
call each, for every vehicle at every 15 Hz sub-step. ``FastRoadNetwork`` computes all of them for
many positions in a few numpy operations. Vectorised arithmetic may round differently from
highway-env's scalar code in the last bits, so whenever the two closest lanes are within
``TIE_TOLERANCE`` of each other, or a circular lane's angle is within it of the ±π cut where its
local coordinate jumps, the stock method decides; outside those cases the vectorised argmin
provably equals the stock one. Part of the exact speed-ups of ``highway_speedups``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from highway_env.road.lane import CircularLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

# Far above the ~1e-12 by which vectorised and scalar rounding can differ, far below any real gap.
TIE_TOLERANCE = 1e-6
_FLOAT64 = np.dtype(np.float64)
# Positions remembered per lane; a sub-step asks about at most a few dozen.
_MEMO_SIZE = 64


class _RemembersLocalCoordinates:
    """A lane that remembers ``local_coordinates`` of the positions it was last asked about.

    Within an Intersection sub-step highway-env asks the same lane about the same vehicle position
    several times (the neighbour search, ``after_end``, the steering controller, lane distances):
    about three in four StraightLane calls repeat one. The answer is a pure function of the lane and
    the position's float64 values, which are the key, so a remembered answer is the one highway-env
    would compute; any other position type goes to highway-env's method.
    """

    _memo: dict[bytes, tuple[float, float]] | None = None

    def local_coordinates(self, position: np.ndarray) -> tuple[float, float]:
        if type(position) is not np.ndarray or position.dtype is not _FLOAT64 or position.shape != (2,):
            return super().local_coordinates(position)
        key = position.tobytes()
        memo = self._memo
        if memo is None:
            memo = self._memo = {}
        coordinates = memo.get(key)
        if coordinates is None:
            if len(memo) >= _MEMO_SIZE:
                memo.clear()
            coordinates = memo[key] = super().local_coordinates(position)
        return coordinates

    # Checkpoints pickle the env; the memo is not part of the lane.
    def __getstate__(self) -> dict[str, Any]:
        return {key: value for key, value in self.__dict__.items() if key != "_memo"}


class RememberingStraightLane(_RemembersLocalCoordinates, StraightLane):
    """highway-env's ``StraightLane``, remembering its last ``local_coordinates`` answers."""


class RememberingCircularLane(_RemembersLocalCoordinates, CircularLane):
    """highway-env's ``CircularLane``, remembering its last ``local_coordinates`` answers."""


_REMEMBERING = {StraightLane: RememberingStraightLane, CircularLane: RememberingCircularLane}
STRAIGHT = (StraightLane, RememberingStraightLane)
CIRCULAR = (CircularLane, RememberingCircularLane)


def remember_local_coordinates(graph: dict) -> None:
    """Turn every plain StraightLane and CircularLane of a road graph into its remembering subclass, in place."""
    for to_dict in graph.values():
        for road_lanes in to_dict.values():
            for position, lane in enumerate(road_lanes):
                remembering = _REMEMBERING.get(type(lane))
                if remembering is not None:
                    copy = remembering.__new__(remembering)
                    copy.__dict__.update(lane.__dict__)
                    road_lanes[position] = copy


def _wrap_to_pi(x: np.ndarray) -> np.ndarray:
    return ((x + np.pi) % (2 * np.pi)) - np.pi


class _LaneTable:
    """Every lane of a network as arrays, in the order ``get_closest_lane_index`` scans them."""

    def __init__(self, graph: dict) -> None:
        self.indexes: list[LaneIndex] = []
        lanes = []
        for _from, to_dict in graph.items():
            for _to, road_lanes in to_dict.items():
                for _id, lane in enumerate(road_lanes):
                    self.indexes.append((_from, _to, _id))
                    lanes.append(lane)
        # Exact classes only: another subclass (SineLane is a StraightLane) has its own geometry.
        straight = [lane for lane in lanes if type(lane) in STRAIGHT]
        circular = [lane for lane in lanes if type(lane) in CIRCULAR]
        self.other = [lane for lane in lanes if type(lane) not in STRAIGHT + CIRCULAR]
        # Lane order of the distance vector: straight lanes, then circular ones, then the others.
        self.order = np.argsort(
            [0 if type(lane) in STRAIGHT else 1 if type(lane) in CIRCULAR else 2 for lane in lanes],
            kind="stable",
        )
        self.num_straight, self.num_circular = len(straight), len(circular)
        # Straight lane: (longitudinal, lateral) = position @ [direction, lateral direction] - start's.
        axes = np.array([[lane.direction, lane.direction_lateral] for lane in straight], dtype=np.float64)
        axes = axes.reshape(-1, 2, 2)
        self.s_axes = np.concatenate([axes[:, 0].T, axes[:, 1].T], axis=1)  # (2, 2S)
        starts = np.array([lane.start for lane in straight], dtype=np.float64).reshape(-1, 2)
        self.s_offsets = np.concatenate([np.sum(starts * axes[:, 0], 1), np.sum(starts * axes[:, 1], 1)])
        self.s_length = np.array([lane.length for lane in straight], dtype=np.float64)
        self.s_heading = np.array([lane.heading for lane in straight], dtype=np.float64)
        self.c_center = np.array([lane.center for lane in circular], dtype=np.float64).reshape(-1, 2)
        self.c_radius = np.array([lane.radius for lane in circular], dtype=np.float64)
        self.c_start_phase = np.array([lane.start_phase for lane in circular], dtype=np.float64)
        self.c_direction = np.array([lane.direction for lane in circular], dtype=np.float64)
        self.c_length = np.array([lane.length for lane in circular], dtype=np.float64)
        self.c_heading_offset = self.c_start_phase + np.pi / 2 * self.c_direction
        self.c_direction_radius = self.c_direction * self.c_radius
        self.c_heading_slope = self.c_direction / self.c_radius
        self.length = np.concatenate([self.s_length, self.c_length])

    def distances(self, positions: np.ndarray, headings: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """highway-env's ``distance_with_heading`` of every lane (in ``order``) from each of V positions.

        The same formulas as ``StraightLane``/``CircularLane.local_coordinates`` and
        ``AbstractLane.distance_with_heading``, rearranged for arrays: equal up to rounding.

        Args:
            positions: shape (V, 2).
            headings: shape (V,), or None to leave the heading term out (as ``heading=None`` does).

        Returns:
            The distances, shape (V, lanes), and per position whether it lies next to a circular
            lane's cut, where that lane's longitudinal coordinate jumps by a full turn (V,).
        """
        s, count = self.num_straight, len(positions)
        # Straight lanes first, circular ones after: each quantity is one (V, lanes) array.
        longitudinal, lateral = np.empty((count, len(self.length))), np.empty((count, len(self.length)))
        coordinates = positions @ self.s_axes - self.s_offsets
        longitudinal[:, :s], lateral[:, :s] = coordinates[:, :s], coordinates[:, s:]

        dx, dy = positions[:, :1] - self.c_center[:, 0], positions[:, 1:] - self.c_center[:, 1]
        # arctan2 - start_phase, shifted into [0, 2*pi) as CircularLane's wrap_to_pi does (+ pi).
        shifted = (np.arctan2(dy, dx) - self.c_start_phase + np.pi) % (2 * np.pi)
        near_cut = (np.abs(shifted - np.pi) > np.pi - TIE_TOLERANCE).any(axis=1)
        longitudinal[:, s:] = (shifted - np.pi) * self.c_direction_radius
        lateral[:, s:] = self.c_direction * (self.c_radius - np.hypot(dx, dy))

        distance = np.abs(lateral)
        distance += np.maximum(longitudinal - self.length, 0) + np.maximum(-longitudinal, 0)
        if headings is not None:
            lane_heading = np.empty_like(longitudinal)
            lane_heading[:, :s] = self.s_heading
            lane_heading[:, s:] = longitudinal[:, s:] * self.c_heading_slope + self.c_heading_offset
            distance += np.abs(_wrap_to_pi(headings[:, None] - lane_heading))
        if self.other:
            others = [[lane.distance_with_heading(positions[row], None if headings is None else headings[row])
                       for lane in self.other] for row in range(len(positions))]
            distance = np.concatenate([distance, np.array(others, dtype=np.float64)], axis=1)
        return distance, near_cut


class FastRoadNetwork(RoadNetwork):
    """``RoadNetwork`` whose closest-lane search scans all lanes, for many positions, in one vectorised pass.

    Between ``collect_lookups()`` and ``answer_collected()`` (``Road.step``: every vehicle's
    ``on_state_update`` looks its lane up once), ``get_closest_lane_index`` only records its
    arguments and returns a placeholder; the collected lookups are then answered together.
    """

    def __init__(self) -> None:
        super().__init__()
        self._lane_table: _LaneTable | None = None
        self._collected: list[tuple[np.ndarray, float]] | None = None

    # Checkpoints pickle the env: the lane table is rebuilt from the graph on first use, so a
    # network pickled by an earlier version of this class (another table layout) still loads.
    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_lane_table": None, "_collected": None}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update({**state, "_lane_table": None, "_collected": None})

    def add_lane(self, _from: str, _to: str, lane: Any) -> None:
        super().add_lane(_from, _to, lane)
        self._lane_table = None

    def _table(self) -> _LaneTable:
        if self._lane_table is None:
            self._lane_table = _LaneTable(self.graph)
        return self._lane_table

    def get_closest_lane_index(self, position: np.ndarray, heading: float | None = None) -> LaneIndex:
        if self._collected is not None and heading is not None:
            self._collected.append((position, heading))
            return self._table().indexes[0]  # a valid lane until answer_collected() sets the real one
        (index,) = self.closest_lane_indexes([position], None if heading is None else [heading])
        return index

    def closest_lane_indexes(self, positions: list[np.ndarray], headings: list[float] | None) -> list[LaneIndex]:
        """``RoadNetwork.get_closest_lane_index`` of each position (and heading), bit for bit.

        The vectorised argmin is taken where the two closest lanes are more than ``TIE_TOLERANCE``
        apart and no circular lane's cut is near; everywhere else the stock method decides.
        """
        table = self._table()
        distances, near_cut = table.distances(np.array(positions, dtype=np.float64).reshape(-1, 2),
                                              None if headings is None else np.array(headings, dtype=np.float64))
        closest = distances.argmin(axis=1)
        decided = ~near_cut & np.isfinite(distances).all(axis=1)
        if distances.shape[1] >= 2:
            two_smallest = np.partition(distances, 1, axis=1)
            best, second = two_smallest[:, 0], two_smallest[:, 1]
            decided &= second - best > TIE_TOLERANCE * np.maximum(1.0, np.abs(best))
        else:
            decided[:] = False
        return [table.indexes[table.order[lane]] if ok
                else RoadNetwork.get_closest_lane_index(self, position, None if headings is None else headings[row])
                for row, (lane, ok, position) in enumerate(zip(closest.tolist(), decided.tolist(), positions))]

    def collect_lookups(self) -> None:
        self._collected = []

    def drop_collected(self) -> None:
        self._collected = None

    def answer_collected(self, vehicles: list[Any]) -> None:
        """Give each vehicle whose ``on_state_update`` ran since ``collect_lookups()`` its lane.

        A lookup is matched to its vehicle by the position array it passed (``self.position``).
        """
        collected, self._collected = self._collected, None
        if not collected:
            return
        owners = {id(vehicle.position): vehicle for vehicle in vehicles}
        if any(id(position) not in owners for position, _ in collected):
            raise RuntimeError("a closest-lane lookup during Road.step came from outside the road's vehicles")
        indexes = self.closest_lane_indexes([position for position, _ in collected], [h for _, h in collected])
        for (position, _), index in zip(collected, indexes):
            vehicle = owners[id(position)]
            vehicle.lane_index, vehicle.lane = index, self.get_lane(index)
