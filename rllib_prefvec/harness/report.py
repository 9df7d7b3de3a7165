"""``prefvec report``: a comparison experiment's table (markdown, CSV) and Fig. 2-style plots.

Works on a finished or a partial experiment: every trial folder with a ``progress.csv`` counts. A
trial short of its episode budget is left out of its algorithm's row and curves while other seeds
of it have finished (the report names it); an algorithm none of whose seeds has finished gets a row
over the unfinished ones, marked as such.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from rllib_prefvec.harness.results import (episodes_to_threshold, evaluation_rounds, load_progress, mean_std,
                                           recorded_stop_at)
from rllib_prefvec.harness.registry import algorithm_label
from rllib_prefvec.harness.report_plots import CurriculumLine, plot_comparison, plot_curricula, plot_replay_share

TABLE_COLUMNS = ("algorithm", "seeds", "final eval success", "final eval collisions", "best eval success",
                 "best eval collisions", "episodes to success ≥ 90% & collisions ≤ 2%",
                 "final training success", "final training collisions", "wall time per run")
# Seeds of one row must have run alike: experiments reported together must agree on these params.
SAME_SETTINGS = ("episodes", "stop_at_episodes", "env_options", "time_limit", "prefvec_training", "prefvec_curriculum",
                 "omnisafe_settings", "rllib_settings", "eval_interval_episodes", "eval_episodes")
# Settings that are a dict of overrides: an experiment from before the key existed ran none ({}).
OVERRIDE_SETTINGS = ("env_options", "prefvec_training", "prefvec_curriculum", "omnisafe_settings", "rllib_settings")


@dataclass
class Trial:
    """One trial of an experiment, read back from its folder."""

    env: str
    algo: str
    seed: int
    progress: pd.DataFrame
    rounds: pd.DataFrame
    settings: dict = field(default_factory=dict)  # the params of SAME_SETTINGS the trial was started with
    episodes_reached: int = 0
    finished: bool = True  # reached its budget (or OmniSafe ended it on its step budget); True if unknown
    folder: Path | None = None  # where it was read from


def load_trials(experiment_dir: str | Path) -> list[Trial]:
    """Every trial of ``experiment_dir`` that has reported at least once, in a stable order."""
    if not Path(experiment_dir).is_dir():
        raise ValueError(f"{experiment_dir} is not a folder: pass the experiment folder `prefvec compare` "
                         "printed (<storage>/compare_<env>_<time>)")
    trials = []
    for trial_dir in sorted(Path(experiment_dir).iterdir()):
        params_file, progress_file = trial_dir / "params.json", trial_dir / "progress.csv"
        if not (params_file.is_file() and progress_file.is_file() and progress_file.stat().st_size > 0):
            continue
        params = json.loads(params_file.read_text())
        if "algo" not in params:
            continue  # not a comparison trial
        progress = load_progress(trial_dir)
        # Each preset of a baseline is its own row: "ppo (paper)" beside "ppo (matched)".
        algo = algorithm_label(params["algo"], params.get("baselines", "matched"))
        settings = {key: params.get(key) for key in SAME_SETTINGS}
        settings.update({key: settings[key] or {} for key in OVERRIDE_SETTINGS})
        settings["stop_at_episodes"] = recorded_stop_at(experiment_dir) or settings["stop_at_episodes"]
        reached = int(progress["episodes_total"].iloc[-1]) if "episodes_total" in progress else 0
        target = settings["stop_at_episodes"] or params.get("episodes")
        ended_by_omnisafe = bool(progress["omnisafe/finished"].iloc[-1]) if "omnisafe/finished" in progress else False
        finished = target is None or reached >= int(target) or ended_by_omnisafe
        trials.append(Trial(params["env"], algo, int(params["seed"]), progress, evaluation_rounds(progress),
                            settings, reached, finished, trial_dir))
    if not trials:
        raise ValueError(f"{experiment_dir} holds no comparison trials with results "
                         "(expected the folder `prefvec compare` printed)")
    return trials


def summary_table(trials: list[Trial]) -> pd.DataFrame:
    """One row per (env, algorithm): final and best evaluation rates (mean ± std over seeds) and more."""
    rows = []
    for (env, algo), group in _groups(trials).items():
        final_success = [t.rounds["success_rate"].iloc[-1] if len(t.rounds) else np.nan for t in group]
        final_collision = [t.rounds["collision_rate"].iloc[-1] if len(t.rounds) else np.nan for t in group]
        best_success = [t.rounds["success_rate"].max() if len(t.rounds) else np.nan for t in group]
        best_collision = [t.rounds["collision_rate"].min() if len(t.rounds) else np.nan for t in group]
        reached = [episodes_to_threshold(t.rounds) for t in group]
        never = sum(1 for value in reached if value != value)
        to_threshold = "never" if never == len(group) else mean_std(reached, decimals=0)  # episode counts
        if 0 < never < len(group):
            to_threshold += f" ({never} of {len(group)} never)"
        wall = [float(t.progress["time_total_s"].iloc[-1]) for t in group if "time_total_s" in t.progress]
        # The training episodes' own rates (the last 100 episodes of the exploring policy; for CPO and
        # P3O the stochastic policy, which is what the paper plotted for them), beside the greedy ones.
        training = {key: [float(t.progress[key].iloc[-1]) if key in t.progress else np.nan for t in group]
                    for key in ("success_rate", "collision_rate")}
        rows.append({
            "env": env,
            "algorithm": algo,
            "seeds": len(group),
            "final eval success": mean_std(final_success),
            "final eval collisions": mean_std(final_collision),
            "best eval success": mean_std(best_success),
            "best eval collisions": mean_std(best_collision),
            "episodes to success ≥ 90% & collisions ≤ 2%": to_threshold,
            "final training success": mean_std(training["success_rate"]),
            "final training collisions": mean_std(training["collision_rate"]),
            "wall time per run": f"{np.mean(wall) / 60:.1f} min" if wall else "n/a",
        })
    return pd.DataFrame(rows)


def rounds_table(trials: list[Trial], env: str) -> pd.DataFrame:
    """Every evaluation round of every trial on ``env``: the curves behind the summary, one row per round.

    Columns: algorithm, seed, whether the trial reached its budget, training episodes at the round, evaluation success and collisions,
    the training episodes' own rates at that iteration and, for PrefVeC, the task and its w.
    """
    rows = []
    for (group_env, algo), group in _groups(trials).items():
        if group_env != env:
            continue
        for trial in group:
            progress = trial.progress
            at = progress[progress["eval/at_episodes"] >= 0].drop_duplicates("eval/at_episodes")
            weights = sorted(c for c in progress.columns if c.startswith("curriculum/w/"))
            for _, row in at.iterrows():
                record = {"algorithm": algo, "seed": trial.seed, "finished": trial.finished,
                          "training episodes": int(row["eval/at_episodes"]),
                          "eval success": float(row["eval/success_rate"]),
                          "eval collisions": float(row["eval/collision_rate"])}
                for key, name in (("success_rate", "training success"), ("collision_rate", "training collisions")):
                    record[name] = float(row[key]) if key in progress else np.nan
                if "curriculum/task" in progress:
                    record["task"] = int(row["curriculum/task"])
                    record.update({f"w {c.removeprefix('curriculum/w/')}": float(row[c]) for c in weights})
                rows.append(record)
    return pd.DataFrame(rows)


def markdown_table(table: pd.DataFrame, columns: tuple[str, ...] = TABLE_COLUMNS) -> str:
    """``columns`` of a table (by default the summary table of one env) as markdown."""
    lines = ["| " + " | ".join(columns) + " |", "| " + " | ".join("---" for _ in columns) + " |"]
    for _, row in table.iterrows():
        lines.append("| " + " | ".join(str(row[column]) for column in columns) + " |")
    return "\n".join(lines) + "\n"


def curriculum_lines(trials: list[Trial], env: str) -> dict[str, list[CurriculumLine]]:
    """Per PrefVeC algorithm on ``env``, each seed's moving preference components (all if none moves)."""
    lines: dict[str, list[CurriculumLine]] = {}
    for (group_env, algo), group in _groups(trials).items():
        if group_env != env or "curriculum/task" not in group[0].progress:
            continue
        for trial in group:
            progress = trial.progress
            episodes = progress["episodes_total"].to_numpy()
            tasks = progress["curriculum/task"].to_numpy()
            switches = episodes[1:][np.diff(tasks) != 0]
            weights = [c for c in progress.columns if c.startswith("curriculum/w/")]
            moving = [c for c in weights if np.ptp(progress[c].to_numpy(dtype=float)) > 0]
            for column in moving or weights:
                lines.setdefault(algo, []).append(CurriculumLine(
                    trial.seed, column.removeprefix("curriculum/w/"), episodes,
                    progress[column].to_numpy(dtype=float), switches))
    return lines


def replay_share_table(trials: list[Trial], env: str, feature: str = "collision") -> pd.DataFrame:
    """Per PrefVeC algorithm and task: the share of replayed transitions with ``feature`` non-zero.

    Each seed's share of a task is the mean of ``replay/<feature>_fraction`` over the iterations
    it trained on that task (NaN iterations, before learning starts, left out); the table gives
    mean ± std over seeds (the paper's Fig. 3: wPER replays more collisions than PER).
    """
    column = f"replay/{feature}_fraction"
    rows = []
    for (group_env, algo), group in _groups(trials).items():
        if group_env != env or column not in group[0].progress or "curriculum/task" not in group[0].progress:
            continue
        per_task: dict[int, list[float]] = {}
        for trial in group:
            shares = trial.progress.groupby("curriculum/task")[column].mean()
            for task, share in shares.dropna().items():
                per_task.setdefault(int(task), []).append(float(share))
        for task in sorted(per_task):
            rows.append({"algorithm": algo, "task": task, "seeds": len(per_task[task]),
                         f"replayed {feature} share": mean_std(per_task[task]),
                         "mean": float(np.mean(per_task[task])), "std": float(np.std(per_task[task]))})
    return pd.DataFrame(rows, columns=["algorithm", "task", "seeds", f"replayed {feature} share", "mean", "std"])


def load_experiments(experiment_dirs: list[str | Path], label_by: tuple[str, ...] = ()) -> list[Trial]:
    """The trials of several experiments as one set, e.g. seed 0 from one and seeds 1-2 from another.

    With ``label_by`` (setting names, e.g. ``("target_preference",)``) each trial's row label also
    says its values of them, so runs that differ in them are rows side by side (the paper's Fig. 2c:
    DQN at three collision penalties). Checked as ``check_reported_together`` says.
    """
    trials = [(trial, d) for d in experiment_dirs for trial in load_trials(d)]
    for name in label_by:
        if not any(setting_value(trial, name) is not None for trial, _ in trials):
            raise ValueError(f"--label-by {name}: no trial sets {name} (an env option, a PrefVeC or "
                             f"baseline override, or one of {', '.join(SAME_SETTINGS)})")
    trials = [(replace(trial, algo=trial.algo + "".join(f", {name}={_label_value(setting_value(trial, name))}"
                                                       for name in label_by)), d) for trial, d in trials]
    return check_reported_together(trials)


def setting_value(trial: Trial, name: str):
    """What ``trial`` ran with for the setting ``name``: an override it was given (env option first,
    then PrefVeC's and the baselines'), else a top-level setting (``episodes`` ...); None if unset."""
    for overrides in OVERRIDE_SETTINGS:
        if name in trial.settings.get(overrides, {}):
            return trial.settings[overrides][name]
    return trial.settings.get(name)


def _label_value(value) -> str:
    """A setting's value as a row label shows it: ``[-1e6, 1]``, ``0``, ``default`` when unset."""
    if value is None:
        return "default"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_label_value(v) for v in value) + "]"
    if isinstance(value, (int, float)) and not isinstance(value, bool) and float(value).is_integer():
        digits = str(abs(int(value)))
        if len(digits) > 5 and digits.rstrip("0") == "1":  # -1000000 as -1e6
            return f"{'-' if value < 0 else ''}1e{len(digits) - 1}"
        return str(int(value))
    return str(value)


def check_reported_together(trials_and_origins: list[tuple[Trial, str | Path]]) -> list[Trial]:
    """The trials, if they can be one report; each comes with the experiment folder it was read from.

    A trial (env, algorithm, seed) found in two experiments is refused: averaging it twice would weigh
    it double; so are seeds of one algorithm run with different ``SAME_SETTINGS`` (budget, env options, ...).
    """
    trials, origin, row_settings = [], {}, {}
    for trial, experiment_dir in trials_and_origins:
        first = row_settings.setdefault((trial.env, trial.algo), (trial.settings, experiment_dir))
        differing = sorted(name for name in SAME_SETTINGS if trial.settings.get(name) != first[0].get(name))
        key = (trial.env, trial.algo, trial.seed)
        if key in origin and not differing:
            raise ValueError(f"{trial.algo} seed {trial.seed} on {trial.env} is in both {origin[key]} and "
                             f"{experiment_dir}: report each trial once")
        origin[key] = experiment_dir
        if differing:
            raise ValueError(f"{trial.algo} on {trial.env} ran with other {', '.join(differing)} in "
                             f"{experiment_dir} than in {first[1]}: one row averages seeds that ran alike "
                             "(rows side by side: --label-by the setting that differs)")
        trials.append(trial)
    return trials


def reported_trials(trials: list[Trial]) -> tuple[list[Trial], list[Trial]]:
    """(the trials the table and plots average, the unfinished trials they leave out).

    Per algorithm: its finished seeds if it has any (an unfinished seed would mix an earlier
    episode count into "final"); else its unfinished seeds, relabelled "<algorithm>, unfinished".
    """
    kept, left_out = [], []
    for group in _groups(trials).values():
        done = [t for t in group if t.finished]
        if done:
            kept += done
            left_out += [t for t in group if not t.finished]
        else:
            kept += [replace(t, algo=f"{t.algo}, unfinished") for t in group]
    return kept, left_out


def left_out_note(left_out: list[Trial]) -> str:
    """One markdown line naming the unfinished trials a table leaves out, or ''."""
    if not left_out:
        return ""
    names = ", ".join(f"{t.algo} seed {t.seed} (at {t.episodes_reached:,} episodes)" for t in left_out)
    return f"\nLeft out, short of their episode budget while other seeds have finished: {names}.\n"


def write_report(experiment_dirs: str | Path | list[str | Path], out_dir: str | Path | None = None,
                 label_by: tuple[str, ...] = ()) -> list[Path]:
    """Write ``<env>.md``, ``<env>.csv``, ``<env>_rounds.csv``, ``<env>_comparison.png``,
    ``<env>_curricula.png`` and, where PrefVeC logged its replay composition, ``<env>_replay.png``;
    return them.

    ``experiment_dirs`` is one experiment folder or several reported as one (then ``out_dir`` is needed);
    ``label_by`` as ``load_experiments`` says.
    """
    if isinstance(experiment_dirs, (str, Path)):
        experiment_dirs = [experiment_dirs]
    if out_dir is None and len(experiment_dirs) > 1:
        raise ValueError("several experiments are reported as one: say where with --out")
    every_trial = load_experiments(experiment_dirs, tuple(label_by))
    trials, left_out = reported_trials(every_trial)
    out = Path(out_dir) if out_dir is not None else Path(experiment_dirs[0]) / "report"
    out.mkdir(parents=True, exist_ok=True)
    table = summary_table(trials)
    written = []
    for env in sorted(table["env"].unique()):
        env_table = table[table["env"] == env]
        replay = replay_share_table(trials, env)
        text = f"## {env}\n\n" + markdown_table(env_table) + left_out_note([t for t in left_out if t.env == env])
        if not replay.empty:
            text += "\n\n### Replayed collision transitions per task (paper Fig. 3)\n\n"
            text += markdown_table(replay, ("algorithm", "task", "seeds", "replayed collision share"))
        (out / f"{env}.md").write_text(text)
        env_table.to_csv(out / f"{env}.csv", index=False)
        rounds_table(every_trial, env).to_csv(out / f"{env}_rounds.csv", index=False)
        rounds = {algo: [t.rounds for t in group] for (group_env, algo), group in _groups(trials).items()
                  if group_env == env}
        plot_comparison(rounds, env, out / f"{env}_comparison.png")
        written += [out / f"{env}.md", out / f"{env}.csv", out / f"{env}_rounds.csv", out / f"{env}_comparison.png"]
        if plot_curricula(curriculum_lines(trials, env), env, out / f"{env}_curricula.png"):
            written.append(out / f"{env}_curricula.png")
        if plot_replay_share(replay, env, out / f"{env}_replay.png"):
            written.append(out / f"{env}_replay.png")
    return written


def _groups(trials: list[Trial]) -> dict[tuple[str, str], list[Trial]]:
    groups: dict[tuple[str, str], list[Trial]] = {}
    for trial in sorted(trials, key=lambda t: (t.env, t.algo, t.seed)):
        groups.setdefault((trial.env, trial.algo), []).append(trial)
    return groups
