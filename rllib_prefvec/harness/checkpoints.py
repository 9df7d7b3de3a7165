"""A comparison trial's checkpoints: what they hold beside RLlib's state, and how a resume tells a
whole one from one cut off mid-write.

Tune keeps the newest ``CHECKPOINTS_KEPT`` per trial, so a kill while one is written loses at most
one checkpoint interval: the resume falls back to the one before.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

from rllib_prefvec.harness.metrics_callback import EpisodeOutcomeMetrics

CHECKPOINTS_KEPT = 2
OUTCOME_METRICS_FILE = "outcome_metrics.json"
MANIFEST_FILE = "checkpoint_manifest.json"
EPISODES_FILE = "episodes_total.json"


def _outcome_metrics(algorithm) -> list[EpisodeOutcomeMetrics]:
    callbacks = algorithm.callbacks if isinstance(algorithm.callbacks, list) else [algorithm.callbacks]
    return [callback for callback in callbacks if isinstance(callback, EpisodeOutcomeMetrics)]


def save_trial(algorithm, directory: str, episodes_total: int | None = None) -> None:
    """The algorithm's checkpoint, the metrics callback's window and evaluation schedule, the
    episodes trained so far, and last a manifest of every file's size, by which a restore tells a
    whole checkpoint from a cut-off one."""
    algorithm.save_to_path(directory)
    states = [callback.get_state() for callback in _outcome_metrics(algorithm)]
    Path(directory, OUTCOME_METRICS_FILE).write_text(json.dumps(states))
    if episodes_total is not None:
        Path(directory, EPISODES_FILE).write_text(json.dumps({"episodes_total": int(episodes_total)}))
    files = {str(path.relative_to(directory)): path.stat().st_size
             for path in sorted(Path(directory).rglob("*")) if path.is_file()}
    Path(directory, MANIFEST_FILE).write_text(json.dumps(files))


def checkpoint_is_complete(directory: str | Path) -> bool:
    """Whether every file ``save_trial``'s manifest lists is in ``directory`` at its size.

    A run killed while Tune copies a checkpoint into the trial folder leaves files missing or
    short; RLlib would restore what it finds of such a folder without a word.
    """
    manifest = Path(directory, MANIFEST_FILE)
    try:
        files = json.loads(manifest.read_text())
    except (OSError, ValueError):
        return False
    return all(Path(directory, name).is_file() and Path(directory, name).stat().st_size == size
               for name, size in files.items())


def restore_trial(algorithm, directory: str) -> None:
    """Undo ``save_trial``: the algorithm's state and, if saved, the metrics callback's."""
    algorithm.restore_from_path(directory)
    saved = Path(directory, OUTCOME_METRICS_FILE)
    if saved.exists():
        for callback, state in zip(_outcome_metrics(algorithm), json.loads(saved.read_text())):
            callback.set_state(state)


def restore_newest_complete(algorithm, latest: str | Path) -> Path:
    """Restore the newest complete checkpoint: ``latest`` (Tune's), else the one kept before it.

    Tune keeps ``CHECKPOINTS_KEPT`` checkpoints per trial as ``checkpoint_<index>`` folders side by
    side, so when the run was killed while writing ``latest`` the previous one is still there.
    Raises RuntimeError when none is complete. Returns the folder restored.
    """
    latest = Path(latest)
    siblings = sorted(latest.parent.glob("checkpoint_*"), reverse=True)
    candidates = [latest, *[path for path in siblings if path != latest]]
    if not any(Path(candidate, MANIFEST_FILE).exists() for candidate in candidates):
        restore_trial(algorithm, str(latest))  # written before manifests existed: nothing to check
        return latest
    for candidate in candidates:
        if checkpoint_is_complete(candidate):
            if candidate != latest:
                warnings.warn(f"checkpoint {latest} is incomplete (the run stopped while writing it); "
                              f"resuming from {candidate}", stacklevel=2)
            restore_trial(algorithm, str(candidate))
            return candidate
    raise RuntimeError(f"no complete checkpoint to resume from in {latest.parent}")
