"""Reading finished (or partial) trials back from Tune's ``result.json`` (or ``progress.csv``) files.

Every trial reports the keys of docs/design.md, "Result keys". The evaluation columns repeat the latest round
between rounds; ``eval/at_episodes`` says when each round was measured, so the evaluation curve
is the rows where it changes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

SUCCESS_THRESHOLD = 0.9
COLLISION_THRESHOLD = 0.02
# Where `prefvec compare --resume --stop-at N` records that it continued an experiment past the
# --stop-at its trials were started with (their params.json keep the first value).
STOP_AT_FILE = "stop_at.json"


def recorded_stop_at(experiment_dir: str | Path) -> int | None:
    """The --stop-at an experiment was last continued to, or None if it never was."""
    path = Path(experiment_dir) / STOP_AT_FILE
    return int(json.loads(path.read_text())["stop_at_episodes"]) if path.is_file() else None


def last_episodes_total(trial_dir: str | Path) -> int:
    """The episodes a trial had reported when it last reported (0 before its first report)."""
    result_file = Path(trial_dir) / "result.json"
    if not result_file.is_file():
        return 0
    lines = [line for line in result_file.read_text().splitlines() if line.strip()]
    return int(json.loads(lines[-1]).get("episodes_total", 0)) if lines else 0


def load_progress(trial_dir: str | Path) -> pd.DataFrame:
    """A trial's results as a DataFrame, one row per training iteration, columns ``eval/success_rate`` etc.

    Read from ``result.json`` (one JSON result per line, every value under its name) where it
    exists. Tune appends a resumed trial's rows to ``progress.csv`` in the key order of its first
    new result, under the header of the first run, so a result whose keys come back in another
    order after a restore lands in the wrong columns there (seen: a curriculum's w, whose restored
    metrics come back sorted by name).

    A resumed trial also keeps the rows it reported after its last checkpoint and before the stop;
    it reports those iterations again from the checkpoint, and they come out otherwise (its envs
    restart). Only the rows of the run that went on are returned (``without_abandoned_rows``).
    """
    result_file = Path(trial_dir) / "result.json"
    if result_file.is_file() and result_file.stat().st_size > 0:
        rows = [json.loads(line) for line in result_file.read_text().splitlines() if line.strip()]
        for row in rows:
            row.pop("config", None)
        return without_abandoned_rows(pd.json_normalize(rows, sep="/"))
    return without_abandoned_rows(pd.read_csv(Path(trial_dir) / "progress.csv"))


def without_abandoned_rows(progress: pd.DataFrame) -> pd.DataFrame:
    """``progress`` less the rows a restore went back over: a row whose ``training_iteration`` a
    later row reports again (or an earlier one) belongs to the run the stop abandoned."""
    if "training_iteration" not in progress or progress.empty:
        return progress
    iterations = progress["training_iteration"].to_numpy(dtype=float)
    # the smallest iteration reported after each row; a row stays if every later one is past it
    later = np.append(np.minimum.accumulate(iterations[::-1])[::-1][1:], np.inf)
    return progress[iterations < later].reset_index(drop=True)


def evaluation_rounds(progress: pd.DataFrame) -> pd.DataFrame:
    """One row per evaluation round: ``at_episodes``, ``success_rate``, ``collision_rate``."""
    rounds = progress[progress["eval/at_episodes"] >= 0].drop_duplicates("eval/at_episodes")
    return pd.DataFrame(
        {
            "at_episodes": rounds["eval/at_episodes"].astype(int).to_numpy(),
            "success_rate": rounds["eval/success_rate"].to_numpy(dtype=float),
            "collision_rate": rounds["eval/collision_rate"].to_numpy(dtype=float),
        }
    )


def episodes_to_threshold(
    rounds: pd.DataFrame, success: float = SUCCESS_THRESHOLD, collision: float = COLLISION_THRESHOLD
) -> float:
    """Training episodes at the first evaluation with success >= ``success`` and collisions <= ``collision``; NaN if never."""
    reached = rounds[(rounds["success_rate"] >= success) & (rounds["collision_rate"] <= collision)]
    return float(reached["at_episodes"].iloc[0]) if len(reached) else float("nan")


def mean_std(values, decimals: int = 3) -> str:
    """``mean ± std`` over seeds (population std) with ``decimals`` digits, or ``n/a``."""
    array = np.asarray([v for v in values if v == v], dtype=float)
    if array.size == 0:
        return "n/a"
    return f"{array.mean():.{decimals}f} ± {array.std():.{decimals}f}"
