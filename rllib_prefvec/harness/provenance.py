"""What ran an experiment: one line per start and per ``--resume`` in ``<experiment>/runs.jsonl``.

A results page needs the command, the commit, the machine and the date of every number, and an
experiment that runs over several sittings is continued by several commands, possibly at several
commits and on a replaced machine. ``prefvec compare`` appends one JSON line here each time it
starts or continues an experiment, before Tune runs; ``prefvec archive`` copies the lines beside
each archived trial.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any, Sequence

RUNS_FILE = "runs.jsonl"
SOURCE_TREE = Path(__file__).resolve().parents[2]  # the checkout that holds rllib_prefvec/, if it is one


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(SOURCE_TREE), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def code_version() -> dict[str, Any]:
    """The commit of the source tree this package runs from (None unless it runs from a git
    checkout, e.g. installed with ``pip install -e``), whether tracked files differ from it, and the
    versions of the libraries that decide the numbers."""
    # An installed copy inside some other checkout (a .venv in a work tree) is not that checkout's code.
    in_checkout = _git("rev-parse", "--show-toplevel") == str(SOURCE_TREE)
    commit = _git("rev-parse", "HEAD") if in_checkout else None
    changed = _git("status", "--porcelain", "--untracked-files=no") if commit else None
    versions = {}
    for package in ("rllib_prefvec", "ray", "torch", "gymnasium", "highway-env", "omnisafe"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {"commit": commit, "uncommitted_changes": bool(changed) if commit else None,
            "python": platform.python_version(), "versions": versions}


def machine() -> dict[str, Any]:
    """This machine in the words a results page uses: host, CPU model, logical CPUs, memory."""
    cpu = platform.processor() or None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        memory_gib = round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30, 1)
    except (ValueError, OSError, AttributeError):
        memory_gib = None
    return {"host": platform.node(), "cpu": cpu, "logical_cpus": os.cpu_count(), "memory_gib": memory_gib,
            "system": platform.platform()}


def record_run(experiment: str | Path, *, resumed: bool, argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Append this start (or continuation) of ``experiment`` to its ``runs.jsonl`` and return the line."""
    line = {"started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "resumed": resumed,
            "command": list(sys.argv if argv is None else argv), **code_version(), "machine": machine()}
    Path(experiment).mkdir(parents=True, exist_ok=True)
    with open(Path(experiment) / RUNS_FILE, "a", encoding="utf-8") as runs:
        runs.write(json.dumps(line, sort_keys=True) + "\n")
    return line


def read_runs(experiment: str | Path) -> list[dict[str, Any]]:
    """The lines ``record_run`` wrote for ``experiment``, oldest first ([] for an experiment from before them)."""
    path = Path(experiment) / RUNS_FILE
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
