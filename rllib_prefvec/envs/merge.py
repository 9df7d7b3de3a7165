"""The paper's Merge (§VII-A): an on-ramp merge simulated by SUMO through libsumo (or traci).

The ego drives up a single-lane ramp onto a single-lane highway whose traffic does not yield to
it. SUMO's safety checks are off for the ego (speed mode 0), so it can crash; collisions are
SUMO's own, with physical contact (no minimum gap). The agent changes the ego's speed by
-0.5 / 0 / +0.3 m/s every 0.1 s step.
"""

from __future__ import annotations

import ctypes
import math
import os
import signal
import subprocess
import sys
import weakref
from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from rllib_prefvec.envs.merge_network import (
    EGO_LENGTH_M,
    EGO_MAX_SPEED_MS,
    EGO_ROUTE,
    EGO_TYPE,
    HIGHWAY_ROUTE,
    HIGHWAY_TYPE,
    MAIN_IN,
    MAIN_OUT,
    RAMP,
    build_merge_network,
    sumo_binary,
)
from rllib_prefvec.envs.preference import PreferenceMixin
from rllib_prefvec.envs.time_limit import check_time_limit_mode, end_of_episode

STEP_LENGTH_S = 0.1
SPEED_CHANGES_MS = (-0.5, 0.0, 0.3)
MAX_EPISODE_STEPS = 250
EGO_ID = "ego"
BACKENDS = ("libsumo", "traci")
# Observation scales (docs/design.md, "Environments") and what an absent neighbour reads as.
DX_SCALE_M, DY_SCALE_M, SPEED_SCALE_MS = 100.0, 50.0, 50.0
# The published scenario (docs/design.md, "Environments"): highway cars enter
# from the simulation's start; the ego enters the ramp 10 s later, and any car within 10 m of it is removed.
EGO_DEPART_S = 10.0
EGO_CLEARANCE_M = 10.0

OBSERVATION_NAMES = (
    "front_dx", "front_dy", "front_speed", "behind_dx", "behind_dy", "behind_speed",
    "side_dy", "side_speed", "ego_speed", "speed_limit", "route_progress",
)
_LOW = np.array([-1, -1, 0, -1, -1, 0, -1, 0, 0, 0, 0], dtype=np.float32)
_HIGH = np.ones(len(OBSERVATION_NAMES), dtype=np.float32)
_ABSENT_FRONT, _ABSENT_BEHIND, _ABSENT_SIDE = (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (1.0, 0.0)

# libsumo holds one simulation per process: the open libsumo Merge env of this process, if any.
_libsumo_owner: weakref.ref | None = None
PR_SET_PDEATHSIG = 1  # linux/prctl.h


class SumoSimulationError(RuntimeError):
    """SUMO died or refused a command; the env's simulation is closed (the next reset starts a new one)."""


def _sumo_exceptions() -> tuple[type[BaseException], ...]:
    import libsumo
    import traci.exceptions

    return (libsumo.TraCIException, libsumo.FatalTraCIError,
            traci.exceptions.TraCIException, traci.exceptions.FatalTraCIError)


class MergeEnv(PreferenceMixin, gym.Env):
    """On-ramp merge with ``phi = [collision, metres travelled this step × 0.001]``, ``w_T = [-1e6, 1]``.

    Observation (11, see ``OBSERVATION_NAMES``): dx/100, dy/50 and speed/50 of the nearest vehicle
    in front of and behind the ego along the merge axis (signed distance to the merge point, both
    roads projected on it), dy/50 and speed/50 of the nearest vehicle on the main road beside the
    ego while it is on the ramp, ego speed/50, the lane's speed limit/50 and the fraction of the
    route done. Actions: 0 slow down 0.5 m/s, 1 keep speed, 2 speed up 0.3 m/s. Terminates on a
    collision or at the route's end (success); the 250-step (25 s) time limit ends it as a terminal
    step by default (the paper's runs) or as a truncation (``time_limit="truncate"``).

    Args:
        preference: the preference vector ``w`` of the scalar reward; defaults to ``w_T``.
        target_preference: this env's ``w_T`` instead of the class's (same length); ``preference``
            defaults to it.
        backend: ``"libsumo"`` (fast, one simulation per process) or ``"traci"`` (a SUMO process per
            env, several per process, slower).
        traffic_rate_per_s: the probability that a highway car enters the main road in each second
            (SUMO's flow ``probability``; the published 0.5), besides one car at the start.
        network_cache_dir: where the compiled network is cached (default ``$PREFVEC_SUMO_CACHE`` or
            ``~/.cache/rllib_prefvec/sumo``).
        sumo_home: a SUMO installation to use instead of the eclipse-sumo wheel's.
        time_limit: what the 250-step limit does: ``"terminal"`` (paper) or ``"truncate"``.
        initial_ego_speed_ms: the ego's speed at the start of every episode; None (default) draws
            one from which it can still stop before the ramp's end. 0 is the paper's auxiliary run
            (§VII-C: the ego starts standing). A reset's ``options["ego_speed_ms"]`` overrides it.
    """

    metadata = {"render_modes": [], "render_fps": int(1 / STEP_LENGTH_S)}
    feature_names = ("collision", "distance_km")
    target_preference = np.array([-1e6, 1.0])
    # Collision fires once; distance is at most ~0.005 per step and the route 0.35 km (ramp, junction, main road).
    feature_max_discounted_sum = (1.0, 0.36)

    def __init__(
        self,
        preference: Sequence[float] | None = None,
        target_preference: Sequence[float] | None = None,
        backend: str = "libsumo",
        traffic_rate_per_s: float = 0.5,
        network_cache_dir: str | os.PathLike | None = None,
        sumo_home: str | os.PathLike | None = None,
        time_limit: str = "terminal",
        initial_ego_speed_ms: float | None = None,
    ):
        global _libsumo_owner
        self.time_limit = check_time_limit_mode(time_limit)
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}; got {backend!r}")
        if backend == "traci" and os.environ.get("LIBSUMO_AS_TRACI"):
            raise ValueError("backend='traci' asked for, but LIBSUMO_AS_TRACI is set, which turns traci into "
                             "libsumo; unset it to run several Merge envs in one process")
        if not 0.0 <= traffic_rate_per_s <= 1.0:
            raise ValueError(f"traffic_rate_per_s is a probability per second, in [0, 1]; got {traffic_rate_per_s}")
        if backend == "libsumo" and _libsumo_owner is not None and _libsumo_owner() is not None:
            raise RuntimeError(
                "another Merge env with backend='libsumo' is open in this process, and libsumo runs one SUMO "
                "simulation per process (a second one silently replaces the first). Close the other env first, "
                "create this one with MergeEnv(backend='traci') / gymnasium.make('prefvec/Merge-v0', "
                "backend='traci') (several per process, slower), or give each env its own process "
                "(RLlib: one env per env runner, num_envs_per_env_runner=1)"
            )
        self._init_preference(preference, target_preference)
        self.backend = backend
        self.traffic_rate_per_s = float(traffic_rate_per_s)
        if initial_ego_speed_ms is not None and not 0.0 <= initial_ego_speed_ms <= EGO_MAX_SPEED_MS:
            raise ValueError(f"initial_ego_speed_ms must be None or in [0, {EGO_MAX_SPEED_MS}]; got {initial_ego_speed_ms}")
        self.initial_ego_speed_ms = None if initial_ego_speed_ms is None else float(initial_ego_speed_ms)
        self.network = build_merge_network(network_cache_dir, sumo_home)
        self._binary = str(sumo_binary("sumo", sumo_home)) if backend == "traci" else "sumo"
        self.observation_space = gym.spaces.Box(_LOW, _HIGH, dtype=np.float32)
        self.action_space = gym.spaces.Discrete(len(SPEED_CHANGES_MS))
        self._sumo: Any = None  # the libsumo module or a traci connection, once started
        self._ego: dict[str, float] | None = None
        self._steps = 0
        if backend == "libsumo":
            _libsumo_owner = weakref.ref(self)

    # ---------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode.

        By default highway cars enter from the simulation's start and the ego enters the ramp
        ``EGO_DEPART_S`` later. ``options`` may fix the scene: ``"traffic"``, a list of
        ``(position_m, speed_ms)`` of highway cars (position along the main road from its start;
        replaces the random demand, and the ego enters at once), and ``"ego_position_m"`` /
        ``"ego_speed_ms"`` (position along the ramp from its start).
        """
        super().reset(seed=seed)
        options = options or {}
        try:
            self._load_simulation(sumo_seed=int(self.np_random.integers(2**31)))
            self._highway_count = 0
            if "traffic" in options:
                for position, speed in options["traffic"]:
                    self._add_highway_vehicle(float(position), f"{float(speed):.2f}")
            else:
                self._add_traffic()
                while self._sumo.simulation.getTime() < EGO_DEPART_S - STEP_LENGTH_S / 2:
                    self._sumo.simulationStep()
            self._add_ego(options.get("ego_position_m"), options.get("ego_speed_ms", self.initial_ego_speed_ms))
            observation = self._observe()
        except _sumo_exceptions() as error:
            raise self._failure("reset", error) from error
        self._steps = 0
        return observation, {"phi": np.zeros(2, dtype=np.float32), "is_collision": False, "is_success": False}

    def step(self, action: int):
        if self._sumo is None or self._ego is None:
            raise RuntimeError("MergeEnv.step() called before reset() or after the episode ended")
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}; expected an int in [0, {len(SPEED_CHANGES_MS) - 1}]")
        try:
            speed = min(max(self._ego["speed"] + SPEED_CHANGES_MS[int(action)], 0.0), EGO_MAX_SPEED_MS)
            self._sumo.vehicle.setSpeed(EGO_ID, speed)
            self._sumo.simulationStep()
            self._steps += 1
            arrived = EGO_ID in self._sumo.simulation.getArrivedIDList()
            collided = any(EGO_ID in (c.collider, c.victim) for c in self._sumo.simulation.getCollisions())
            travelled_before = self._ego["travelled"]
            observation = self._observe(arrived=arrived)
        except _sumo_exceptions() as error:
            raise self._failure("step", error) from error
        distance_m = max(self._ego["travelled"] - travelled_before, 0.0)
        phi = np.array([float(collided), distance_m * 0.001], dtype=np.float32)
        hit_limit = not (collided or arrived) and self._steps >= MAX_EPISODE_STEPS
        terminated, truncated = end_of_episode(collided or arrived, hit_limit, self.time_limit)
        info = {"phi": phi, "is_collision": collided, "is_success": arrived and not collided,
                "ego_speed": self._ego["speed"], "time_limit": hit_limit}
        if terminated or truncated:
            self._ego = None
        return observation, self.scalar_reward(phi), terminated, truncated, info

    def __getstate__(self):
        # The simulation lives in SUMO (in-process for libsumo), not in this object: a copy would
        # claim a state it does not have. Checkpoints then resume Merge with fresh episodes.
        raise TypeError("a Merge env holds a running SUMO simulation and cannot be pickled")

    def close(self) -> None:
        global _libsumo_owner
        self._close_simulation()
        if self.backend == "libsumo" and _libsumo_owner is not None and _libsumo_owner() is self:
            _libsumo_owner = None

    # ---------------------------------------------------------------- simulation set-up
    def _sumo_arguments(self, sumo_seed: int) -> list[str]:
        return [
            "-n", str(self.network.net_file), "-r", str(self.network.routes_file),
            "--step-length", str(STEP_LENGTH_S), "--seed", str(sumo_seed),
            # Physical contact is a collision; the colliders stay so the final observation shows them.
            "--collision.action", "warn", "--collision.check-junctions", "true",
            "--collision.mingap-factor", "0", "--time-to-teleport", "-1",
            "--no-step-log", "true", "--no-warnings", "true",
        ]

    def _load_simulation(self, sumo_seed: int) -> None:
        arguments = self._sumo_arguments(sumo_seed)
        if self._sumo is not None:
            self._sumo.load(arguments)  # a new episode in the running SUMO: ~5 ms
        elif self.backend == "libsumo":
            import libsumo

            if libsumo.simulation.isLoaded():
                libsumo.close()  # left by a libsumo env that was garbage-collected without close()
            libsumo.start([self._binary, *arguments])
            self._sumo = libsumo
        else:
            self._sumo = self._start_traci(arguments)
        lane = self._sumo.lane
        self._edge_lengths = {edge: lane.getLength(f"{edge}_0") for edge in (MAIN_IN, RAMP, MAIN_OUT)}
        # Driving distance from the ramp's start to the route's end, through the junction's internal lane.
        self._route_length = self._sumo.simulation.getDistanceRoad(
            RAMP, 0.0, MAIN_OUT, self._edge_lengths[MAIN_OUT], isDriving=True)

    def _start_traci(self, arguments: list[str]) -> Any:
        """A SUMO process of our own and a traci connection to it (not traci's global one)."""
        import traci
        from sumolib.miscutils import getFreeSocketPort

        port = getFreeSocketPort()
        process = subprocess.Popen([self._binary, *arguments, "--remote-port", str(port)],
                                   stdout=subprocess.DEVNULL, preexec_fn=_die_with_parent)
        return traci.connect(port, numRetries=100, proc=process, waitBetweenRetries=0.1)

    def _add_traffic(self) -> None:
        """The published demand: one car at the start, then one each second with probability
        ``traffic_rate_per_s`` (drawn from the env's seed), to the episode's last step. SUMO draws
        each car's type, speedFactor and its random entry speed with its --seed."""
        self._add_highway_vehicle(0.0, "random")
        last_second = int(EGO_DEPART_S + MAX_EPISODE_STEPS * STEP_LENGTH_S)
        enters = self.np_random.random(last_second + 1) < self.traffic_rate_per_s
        for second in np.flatnonzero(enters):
            self._add_highway_vehicle(0.0, "random", depart=f"{second:.1f}")

    def _add_highway_vehicle(self, position: float, speed: str, depart: str = "0") -> None:
        """A highway vehicle ``position`` metres from the main road's start (either side of the merge)."""
        on_in = position < self._edge_lengths[MAIN_IN]
        route = HIGHWAY_ROUTE if on_in else f"{HIGHWAY_ROUTE}_out"
        if not on_in and route not in self._sumo.route.getIDList():
            self._sumo.route.add(route, [MAIN_OUT])  # vehicles already past the merge drive one edge
        depart_pos = position if on_in else position - self._edge_lengths[MAIN_IN]
        self._sumo.vehicle.add(f"highway_{self._highway_count}", route, typeID=HIGHWAY_TYPE, depart=depart,
                               departPos=f"{depart_pos:.2f}", departSpeed=speed)
        self._highway_count += 1

    def _add_ego(self, depart_pos: float | None = None, depart_speed: float | None = None) -> None:
        """The ego anywhere on the ramp, at a random speed from which it can still stop before its
        end (the paper, §VII-A), at most the speed limit; highway cars within 10 m are removed."""
        ramp = self._edge_lengths[RAMP]
        if depart_pos is None:
            depart_pos = float(self.np_random.uniform(EGO_LENGTH_M, ramp))
        if depart_speed is None:
            braking_room = max(ramp - depart_pos, 0.0)  # a reset option may place it at the very end
            deceleration = -SPEED_CHANGES_MS[0] / STEP_LENGTH_S
            max_speed = min(math.sqrt(2.0 * deceleration * braking_room),
                            self._sumo.lane.getMaxSpeed(f"{RAMP}_0"))
            depart_speed = float(self.np_random.uniform(0.0, max_speed))
        # Inserted standing: SUMO refuses to insert a vehicle faster than it deems safe before the
        # junction it must yield at. Its speed is set once SUMO's checks are off, one step later.
        self._sumo.vehicle.add(EGO_ID, EGO_ROUTE, typeID=EGO_TYPE, depart="now",
                               departPos=f"{depart_pos:.2f}", departSpeed="0", departLane="0")
        self._sumo.simulationStep()  # inserts the ego (and the traffic already on the road)
        if EGO_ID not in self._sumo.vehicle.getIDList():
            raise RuntimeError(f"SUMO did not insert the ego vehicle on the ramp at {depart_pos:.1f} m")
        ego_x, ego_y = self._sumo.vehicle.getPosition(EGO_ID)
        for other in self._sumo.vehicle.getIDList():
            x, y = self._sumo.vehicle.getPosition(other)
            if other != EGO_ID and math.hypot(x - ego_x, y - ego_y) < EGO_CLEARANCE_M:
                self._sumo.vehicle.remove(other)
        self._sumo.vehicle.setSpeedMode(EGO_ID, 0)  # no SUMO safety: the agent can crash
        self._sumo.vehicle.setLaneChangeMode(EGO_ID, 0)
        self._sumo.vehicle.setSpeed(EGO_ID, depart_speed)
        self._sumo.simulationStep()
        self._depart_pos = depart_pos
        self._ego = {"speed": depart_speed, "travelled": 0.0}

    # ---------------------------------------------------------------- observation
    def _axis_position(self, vehicle: str) -> tuple[str, float]:
        """The vehicle's road and its signed distance (m) to the merge point along it: < 0 before, > 0 after."""
        road, position = self._sumo.vehicle.getRoadID(vehicle), self._sumo.vehicle.getLanePosition(vehicle)
        if road == MAIN_OUT:
            return road, position
        if road in (MAIN_IN, RAMP):
            return road, position - self._edge_lengths[road]
        return road, position - self._sumo.lane.getLength(self._sumo.vehicle.getLaneID(vehicle))  # inside the junction

    def _observe(self, arrived: bool = False) -> np.ndarray:
        vehicle = self._sumo.vehicle
        if arrived:
            self._ego.update(travelled=self._route_length - self._depart_pos, progress=1.0)
            ego_s, ego_y, ego_road, speed_limit = self._ego["s"], self._ego["y"], MAIN_OUT, self._ego["limit"]
        else:
            (ego_road, ego_s), ego_y = self._axis_position(EGO_ID), vehicle.getPosition(EGO_ID)[1]
            speed_limit = self._sumo.lane.getMaxSpeed(vehicle.getLaneID(EGO_ID))
            travelled = vehicle.getDistance(EGO_ID)
            self._ego.update(speed=vehicle.getSpeed(EGO_ID), s=ego_s, y=ego_y, limit=speed_limit,
                             travelled=travelled, progress=(self._depart_pos + travelled) / self._route_length)

        front, behind, side = _ABSENT_FRONT, _ABSENT_BEHIND, _ABSENT_SIDE
        front_gap, behind_gap, side_gap = math.inf, math.inf, math.inf
        for other in vehicle.getIDList():
            if other == EGO_ID:
                continue
            road, s = self._axis_position(other)
            dx = s - ego_s
            dy, speed = vehicle.getPosition(other)[1] - ego_y, vehicle.getSpeed(other)
            reading = (_clip(dx / DX_SCALE_M), _clip(dy / DY_SCALE_M), min(speed / SPEED_SCALE_MS, 1.0))
            if dx > 0 and dx < front_gap:
                front, front_gap = reading, dx
            elif dx <= 0 and -dx < behind_gap:
                behind, behind_gap = reading, -dx
            if ego_road == RAMP and road == MAIN_IN and abs(dx) < side_gap:
                side, side_gap = reading[1:], abs(dx)
        ego = (min(self._ego["speed"] / SPEED_SCALE_MS, 1.0), min(speed_limit / SPEED_SCALE_MS, 1.0),
               min(max(self._ego["progress"], 0.0), 1.0))
        return np.array([*front, *behind, *side, *ego], dtype=np.float32)

    def _close_simulation(self) -> None:
        if self._sumo is not None:
            try:
                self._sumo.close()
            except _sumo_exceptions():
                pass  # SUMO is gone already; nothing left to close
            self._sumo, self._ego = None, None

    def _failure(self, phase: str, error: BaseException) -> SumoSimulationError:
        self._close_simulation()
        return SumoSimulationError(
            f"SUMO ({self.backend}) failed during {phase}(): {type(error).__name__}: {error}. The simulation "
            "is closed; the next reset() starts a new one"
        )


def _die_with_parent() -> None:
    """Runs in the SUMO child before exec: SUMO dies with the thread that started it.

    Otherwise a traci SUMO outlives an env process that crashed or was killed without close(),
    blocked on its socket for good.
    """
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def _clip(value: float) -> float:
    return float(min(max(value, -1.0), 1.0))
