"""Finding the experiment ``prefvec compare --resume`` continues, and what it was started with.

An experiment is a Tune run folder ``compare_<env>_<time>`` with one ``<algo>_seed<N>`` folder per
trial; its settings are read back from the trials' ``params.json``, so a resumed comparison is
checked against the one it continues before Ray starts.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Sequence

from ray import tune

from rllib_prefvec.harness.registry import folder_name, get_algorithm
from rllib_prefvec.harness.results import last_episodes_total, recorded_stop_at

EXPERIMENT_PREFIX = "compare_"

# What a resumed comparison must have been started with, beside its algorithms and seeds.
RESUME_KEYS = ("episodes", "stop_at_episodes", "baselines", "env_options", "time_limit", "prefvec_training",
               "prefvec_curriculum", "omnisafe_settings", "rllib_settings")


TRIAL_FOLDER = re.compile(r"^(?P<algo>.+)_seed(?P<seed>\d+)$")  # what compare._trial_name makes


def experiment_settings(experiment: Path) -> dict[str, Any] | None:
    """The algorithms, seeds and ``RESUME_KEYS`` an experiment was started with.

    Algorithms and seeds come from the trial folders, which Tune makes for every trial when the
    run starts, so trials that never started count too; the other settings from the params.json
    of those that did (the same in each: one run has one param space).
    """
    folders = [TRIAL_FOLDER.match(path.name) for path in experiment.iterdir() if path.is_dir()]
    folders = [match for match in folders if match]
    trials = [json.loads(path.read_text()) for path in sorted(experiment.glob("*/params.json"))]
    trials = [params for params in trials if "algo" in params]
    if not trials:
        return None
    first = trials[0]
    if recorded_stop_at(experiment) is not None:  # continued past the --stop-at it was started with
        first = {**first, "stop_at_episodes": recorded_stop_at(experiment)}
    # Experiments from before a key existed ran its default.
    defaults = {"stop_at_episodes": first.get("episodes"), "baselines": "matched", "env_options": {},
                "time_limit": "terminal", "prefvec_training": {}, "prefvec_curriculum": {},
                "omnisafe_settings": {}, "rllib_settings": {}}
    return {"algos": sorted({match["algo"] for match in folders}),
            "seeds": sorted({int(match["seed"]) for match in folders}),
            **{key: first.get(key, defaults.get(key)) for key in RESUME_KEYS}}


def stops_earlier(settings: dict[str, Any] | None, wanted: dict[str, Any]) -> bool:
    """Whether ``settings`` are ``wanted`` but for an earlier ``stop_at_episodes``."""
    if settings is None or settings["stop_at_episodes"] >= wanted["stop_at_episodes"]:
        return False
    return {**settings, "stop_at_episodes": None} == {**wanted, "stop_at_episodes": None}


def latest_experiment(storage: str | Path, env: str, wanted: dict[str, Any] | None = None,
                      stopping_earlier: bool = False) -> Path | None:
    """The newest restorable ``compare_<env>_*`` experiment in ``storage`` (what ``--resume``
    continues); with ``wanted``, the newest whose trials were started with those settings, or with
    ``stopping_earlier`` the newest with those settings but an earlier ``--stop-at``."""
    candidates = sorted(Path(storage).expanduser().resolve().glob(f"{EXPERIMENT_PREFIX}{folder_name(env)}_*"))
    candidates = [path for path in candidates if tune.Tuner.can_restore(str(path))]
    if wanted is not None:
        matches = stops_earlier if stopping_earlier else (lambda settings, wanted: settings == wanted)
        candidates = [path for path in candidates if matches(experiment_settings(path), wanted)]
    return candidates[-1] if candidates else None


def finished_short_of(experiment: Path, stop_at: int) -> bool:
    """Whether a trial of ``experiment`` reached the --stop-at it was started with but not ``stop_at``.

    Tune resumes only unfinished trials unless told to resume finished ones too; those that are
    already at ``stop_at`` then return at once (``comparison_trainable``).
    """
    trials = [path for path in experiment.iterdir() if TRIAL_FOLDER.match(path.name)]
    started = [json.loads(Path(path, "params.json").read_text()) for path in trials
               if Path(path, "params.json").is_file()]
    if not started or any(get_algorithm(params["algo"]).kind == "omnisafe" for params in started):
        return False  # OmniSafe trials are never continued past their stop (check_continuable)
    first_stop = started[0].get("stop_at_episodes", started[0]["episodes"])
    return any(first_stop <= last_episodes_total(path) < stop_at for path in trials)


def check_continuable(experiment: Path, algos: Sequence[str]) -> None:
    """ValueError if ``experiment`` cannot be taken past the --stop-at it was started with."""
    omnisafe = sorted(algo for algo in algos if get_algorithm(algo).kind == "omnisafe")
    if omnisafe:
        raise ValueError(f"--resume cannot take {experiment.name} past the --stop-at it was started with: OmniSafe "
                         f"trials ({', '.join(omnisafe)}) keep no checkpoint to continue from; resume it with its "
                         "own --stop-at")
