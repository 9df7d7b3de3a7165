"""``prefvec archive``: a small copy of an experiment's finished trials that ``prefvec report`` reads.

A Tune experiment folder holds checkpoints, TensorBoard events and every metric of every iteration
(tens of MB for a 20,000-episode GridWorld comparison). A report needs a dozen columns of it. The
archive keeps, per finished trial, its ``params.json``, a ``progress.csv`` of those columns and the
experiment's ``runs.jsonl`` (what started and continued it: ``provenance.py``), so
the numbers behind a published table can live in a repository (this one keeps its own under
``docs/data/``) and be tabulated and plotted again after the experiment folder is gone.

Several experiments go into one archive, and an archive can be added to later, e.g. when more seeds
of an experiment have finished: trials archived before from the same folder are skipped, and the
report's own checks refuse a seed archived from elsewhere and seeds of one algorithm that ran with
other settings.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from rllib_prefvec.harness.provenance import RUNS_FILE, read_runs
from rllib_prefvec.harness.report import Trial, check_reported_together, load_trials

# What `prefvec report` reads (report.py, results.py); everything else stays behind.
ARCHIVED_COLUMNS = ("training_iteration", "episodes_total", "env_steps_total", "time_total_s", "success_rate",
                    "collision_rate", "omnisafe/finished")
ARCHIVED_PREFIXES = ("eval/", "curriculum/", "replay/")
# Six significant digits: rates are multiples of 1/100 or 1/50, and the report prints three decimals.
FLOAT_FORMAT = "%.6g"
SOURCE_KEY = "archived_from"  # in an archived params.json: the trial folder it was copied from


def archived_name(trial: Trial) -> str:
    """The trial's folder name in an archive: env, algorithm label and seed (``gridworld-ppo-paper-seed0``)."""
    label = re.sub(r"[^a-z0-9]+", "-", trial.algo.lower()).strip("-")
    return f"{trial.env}-{label}-seed{trial.seed}"


def archive_experiments(experiment_dirs: list[str | Path], out_dir: str | Path) -> tuple[list[Path], list[Trial]]:
    """Copy the finished trials of ``experiment_dirs`` into the archive ``out_dir`` (new or existing).

    Returns (the trial folders written, the unfinished trials left behind). Raises ValueError, before
    writing anything, if a trial is in two of the experiments or archived from another folder, or if
    seeds of one algorithm ran with other settings than those archived.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file: pass a folder (new, or an archive to add to)")
    has_trials = out.is_dir() and any((d / "params.json").is_file() for d in out.iterdir())
    archived = load_trials(out) if has_trials else []
    sources = {json.loads((t.folder / "params.json").read_text()).get(SOURCE_KEY) for t in archived}
    new = [(trial, d) for d in experiment_dirs for trial in load_trials(d)
           if str(trial.folder.resolve()) not in sources]
    check_reported_together([(trial, out) for trial in archived] + new)
    written, unfinished = [], []
    for trial, _ in new:
        if not trial.finished:
            unfinished.append(trial)
            continue
        folder = out / archived_name(trial)
        folder.mkdir(parents=True)
        params = json.loads((trial.folder / "params.json").read_text())
        # An experiment continued with a later --stop-at records it beside its trials, not in them.
        params["stop_at_episodes"] = trial.settings["stop_at_episodes"]
        params[SOURCE_KEY] = str(trial.folder.resolve())
        (folder / "params.json").write_text(json.dumps(params, indent=1, sort_keys=True) + "\n")
        columns = [c for c in trial.progress.columns if c in ARCHIVED_COLUMNS or c.startswith(ARCHIVED_PREFIXES)]
        trial.progress[columns].to_csv(folder / "progress.csv", index=False, float_format=FLOAT_FORMAT)
        # What started and continued the experiment (none for one started before runs.jsonl was written).
        runs = read_runs(trial.folder.parent)
        if runs:
            (folder / RUNS_FILE).write_text("".join(json.dumps(run, sort_keys=True) + "\n" for run in runs))
        written.append(folder)
    return written, unfinished
