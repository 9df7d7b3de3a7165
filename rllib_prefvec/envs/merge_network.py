"""The Merge scenario's SUMO network, built from plain XML by SUMO's own ``netconvert``.

The inputs (nodes, edges, connections, vehicle types and routes) are generated here in code; the
compiled ``.net.xml`` is cached under a directory named by the hash of those inputs, so it is
built once per machine and rebuilt whenever the inputs change.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

# The published scenario's node positions relative to the merge junction (their merge.net.xml):
# netconvert 1.28.0 compiles them to the published lane lengths, main road 227.17 m before the
# junction and 148.26 m after, ramp 179.17 m (8.5 degrees), junction lanes 24.57 m (tested).
MAIN_BEFORE_M = 250.0
RAMP_START_XY_M = (-200.0, -30.0)
MAIN_AFTER_M = 150.0
SPEED_LIMIT_MS = 35.0

MAIN_IN, RAMP, MAIN_OUT = "main_in", "ramp", "main_out"
HIGHWAY_ROUTE, EGO_ROUTE = "highway", "ego_route"
HIGHWAY_TYPE, EGO_TYPE = "highway", "ego"  # HIGHWAY_TYPE: a distribution over HIGHWAY_CAR_TYPES
EGO_LENGTH_M = 5.0
EGO_MAX_SPEED_MS = 50.0

CACHE_ENV_VAR = "PREFVEC_SUMO_CACHE"


# The published route file's highway cars (merge_demand.rou.xml: car1, car2, car3), drawn with
# these probabilities: they accelerate hard, dawdle (sigma 1), keep no gap and brake at most
# 0.5 m/s², even in an emergency, so they do not make room for a merging ego; none yields to it.
HIGHWAY_CAR_TYPES = (
    # id, probability, length (m), accel (m/s²), speedFactor distribution
    ("car1", 0.4, 5.2, 4.0, "normc(1,0.5,0.7,1.3)"),
    ("car2", 0.3, 5.2, 5.0, "normc(1,0.3,0.7,1.4)"),
    ("car3", 0.3, 5.0, 5.0, "normc(1,0.2,0.7,1.1)"),
)
HIGHWAY_DECEL_MS2 = 0.5


def plain_xml() -> dict[str, str]:
    """The plain-XML inputs of netconvert and the SUMO route file, by file name."""
    ramp_x, ramp_y = RAMP_START_XY_M
    nodes = f"""<nodes>
    <node id="main_start" x="{-MAIN_BEFORE_M:.2f}" y="0.00" type="dead_end"/>
    <node id="ramp_start" x="{ramp_x:.2f}" y="{ramp_y:.2f}" type="dead_end"/>
    <node id="merge" x="0.00" y="0.00" type="priority"/>
    <node id="main_end" x="{MAIN_AFTER_M:.2f}" y="0.00" type="dead_end"/>
</nodes>
"""
    edges = f"""<edges>
    <edge id="{MAIN_IN}" from="main_start" to="merge" priority="2" numLanes="1" speed="{SPEED_LIMIT_MS}"/>
    <edge id="{RAMP}" from="ramp_start" to="merge" priority="-1" numLanes="1" speed="{SPEED_LIMIT_MS}"/>
    <edge id="{MAIN_OUT}" from="merge" to="main_end" priority="1" numLanes="1" speed="{SPEED_LIMIT_MS}"/>
</edges>
"""
    connections = f"""<connections>
    <connection from="{MAIN_IN}" to="{MAIN_OUT}" fromLane="0" toLane="0"/>
    <connection from="{RAMP}" to="{MAIN_OUT}" fromLane="0" toLane="0"/>
</connections>
"""
    # SUMO draws each car's type from the distribution and its speedFactor with the simulation's --seed.
    cars = "".join(
        f'''    <vType id="{name}" probability="{probability}" length="{length}" accel="{accel}"
           decel="{HIGHWAY_DECEL_MS2}" emergencyDecel="{HIGHWAY_DECEL_MS2}" sigma="1" minGap="0"
           collisionMinGapFactor="0" speedFactor="{speed_factor}" jmIgnoreFoeProb="1"/>
''' for name, probability, length, accel, speed_factor in HIGHWAY_CAR_TYPES)
    routes = f"""<routes>
{cars}    <vTypeDistribution id="{HIGHWAY_TYPE}" vTypes="{' '.join(car[0] for car in HIGHWAY_CAR_TYPES)}"/>
    <vType id="{EGO_TYPE}" length="{EGO_LENGTH_M}" minGap="0" accel="3" decel="5" emergencyDecel="5"
           sigma="0" maxSpeed="{EGO_MAX_SPEED_MS}" color="1,0,0"/>
    <route id="{HIGHWAY_ROUTE}" edges="{MAIN_IN} {MAIN_OUT}"/>
    <route id="{EGO_ROUTE}" edges="{RAMP} {MAIN_OUT}"/>
</routes>
"""
    return {"merge.nod.xml": nodes, "merge.edg.xml": edges, "merge.con.xml": connections,
            "merge.rou.xml": routes}


def default_cache_dir() -> Path:
    """``$PREFVEC_SUMO_CACHE``, else ``~/.cache/rllib_prefvec/sumo``."""
    return Path(os.environ.get(CACHE_ENV_VAR) or Path.home() / ".cache" / "rllib_prefvec" / "sumo")


def sumo_home(override: str | os.PathLike | None = None) -> Path:
    """Where SUMO is installed: ``override``, else the eclipse-sumo wheel, else ``$SUMO_HOME``."""
    if override is not None:
        return Path(override)
    try:
        import sumo  # the eclipse-sumo wheel

        return Path(sumo.SUMO_HOME)
    except ImportError:
        if os.environ.get("SUMO_HOME"):
            return Path(os.environ["SUMO_HOME"])
    raise FileNotFoundError(
        "SUMO is not installed: install the eclipse-sumo wheel (`pip install eclipse-sumo==1.28.0`, part of "
        "`make install`) or set SUMO_HOME to a SUMO installation"
    )


def sumo_binary(name: str, home: str | os.PathLike | None = None) -> Path:
    """Path of the SUMO program ``name`` (``"sumo"``, ``"netconvert"``); a clear error if it is missing."""
    path = sumo_home(home) / "bin" / name
    if not path.is_file():
        raise FileNotFoundError(
            f"SUMO's {name!r} was not found at {path}; install the eclipse-sumo wheel "
            "(`pip install eclipse-sumo==1.28.0`, part of `make install`) or point SUMO_HOME / "
            "sumo_home= at a SUMO installation that has bin/" + name
        )
    return path


@dataclass(frozen=True)
class MergeNetwork:
    """The files a Merge simulation loads."""

    net_file: Path
    routes_file: Path
    built_now: bool


def build_merge_network(cache_dir: str | os.PathLike | None = None,
                        sumo_home_dir: str | os.PathLike | None = None) -> MergeNetwork:
    """The compiled merge network in ``cache_dir``, running netconvert only if it is not there yet.

    Safe when several env runners build at once: each writes to a temporary name and renames.
    """
    inputs = plain_xml()
    digest = hashlib.sha256("".join(f"{name}\n{text}" for name, text in sorted(inputs.items())).encode())
    directory = Path(cache_dir or default_cache_dir()) / f"merge-{digest.hexdigest()[:16]}"
    net_file, routes_file = directory / "merge.net.xml", directory / "merge.rou.xml"
    if net_file.is_file() and routes_file.is_file():
        return MergeNetwork(net_file, routes_file, built_now=False)

    netconvert = sumo_binary("netconvert", sumo_home_dir)
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory) as scratch:
        for name, text in inputs.items():
            (Path(scratch) / name).write_text(text)
        scratch_net = Path(scratch) / "merge.net.xml"
        completed = subprocess.run(
            [str(netconvert), "--node-files", "merge.nod.xml", "--edge-files", "merge.edg.xml",
             "--connection-files", "merge.con.xml", "--output-file", scratch_net.name,
             "--no-turnarounds", "true", "--no-warnings", "true"],
            cwd=scratch, capture_output=True, text=True,
        )
        if completed.returncode != 0:
            raise RuntimeError(f"netconvert failed ({completed.returncode}) building the merge network:\n"
                               f"{completed.stderr.strip()}")
        for name, text in inputs.items():
            os.replace(Path(scratch) / name, directory / name)
        os.replace(scratch_net, net_file)
    return MergeNetwork(net_file, routes_file, built_now=True)
