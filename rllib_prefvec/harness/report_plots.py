"""The figures of ``prefvec report``, drawn from plain tables (``report.py`` reads the trials).

Each plot takes one env's data keyed by row label ("dqn", "ppo (paper)", "prefvec_d,
target_preference=[-1000, 1]"), so the figure's lines are the report table's rows.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from matplotlib.figure import Figure

CURVE_POINTS = 100


@dataclass
class CurriculumLine:
    """One seed's preference component over training episodes, and where its tasks switched."""

    seed: int
    component: str
    episodes: np.ndarray
    values: np.ndarray
    switch_episodes: np.ndarray


def mean_curve(rounds: list[pd.DataFrame], column: str, points: int = CURVE_POINTS) -> tuple[np.ndarray, ...]:
    """(episodes, mean, std) of an evaluation ``column`` over seeds, on the episodes all seeds cover.

    Seeds evaluate at slightly different episode counts, so each is interpolated onto one grid.
    """
    usable = [r for r in rounds if len(r)]
    if not usable:
        return np.array([]), np.array([]), np.array([])
    start = max(r["at_episodes"].iloc[0] for r in usable)
    end = min(r["at_episodes"].iloc[-1] for r in usable)
    grid = np.linspace(start, end, points) if end > start else np.array([float(end)])
    values = np.stack([np.interp(grid, r["at_episodes"], r[column]) for r in usable])
    return grid, values.mean(axis=0), values.std(axis=0)


def line_base(label: str) -> str:
    """A row label without its baseline preset and "unfinished" mark: the rows one colour is for."""
    return re.sub(r" \((paper|matched)\)", "", label).removesuffix(", unfinished")


def line_styles(labels: list[str]) -> dict[str, dict[str, str]]:
    """A colour per algorithm (and ``--label-by`` value) and a line style per baseline preset:
    ``ppo (paper)`` solid and ``ppo (matched)`` dashed in one colour, so the two read as one baseline."""
    import matplotlib

    bases = list(dict.fromkeys(line_base(label) for label in labels))
    palette = matplotlib.colormaps["tab10"].colors
    return {label: {"color": palette[bases.index(line_base(label)) % len(palette)],
                    "linestyle": "--" if "(matched)" in label else "-"} for label in labels}


def comparison_figure(rounds: dict[str, list[pd.DataFrame]], env: str) -> Figure:
    """The paper's Fig. 2 layout: collision rate on top, success rate below, x = training episodes.

    ``rounds`` holds, per row label, each seed's evaluation rounds (``at_episodes``, ``success_rate``,
    ``collision_rate``); a line is their mean, the band ± one std. Returns the matplotlib figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles = line_styles(list(rounds))
    figure, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for label, seeds_rounds in rounds.items():
        for axis, column in ((top, "collision_rate"), (bottom, "success_rate")):
            episodes, mean, std = mean_curve(seeds_rounds, column)
            if episodes.size:
                seeds = f"{len(seeds_rounds)} seed{'s' if len(seeds_rounds) > 1 else ''}"
                axis.plot(episodes, mean, label=f"{label} ({seeds})", **styles[label])
                axis.fill_between(episodes, np.clip(mean - std, 0, 1), np.clip(mean + std, 0, 1),
                                  color=styles[label]["color"], alpha=0.15)
    top.set_ylabel("collision rate")
    bottom.set_ylabel("success rate")
    bottom.set_xlabel("training episodes")
    for axis in (top, bottom):
        axis.set_ylim(-0.02, 1.02)
        axis.grid(alpha=0.3)
    top.set_title(f"{env}: evaluation under w_T (mean ± std over seeds)")
    # Beside the axes: with nine algorithms and two presets a legend inside hides the curves. Left out
    # of tight_layout, so long --label-by labels do not squeeze the axes; back in for savefig's tight
    # box, which then widens the image to hold it.
    legend = top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    legend.set_in_layout(False)
    figure.tight_layout()
    legend.set_in_layout(True)
    return figure


def plot_comparison(rounds: dict[str, list[pd.DataFrame]], env: str, path: Path) -> None:
    """Write :func:`comparison_figure` to ``path`` (PNG), the legend included."""
    import matplotlib.pyplot as plt

    figure = comparison_figure(rounds, env)
    figure.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(figure)


def plot_curricula(lines: dict[str, list[CurriculumLine]], env: str, path: Path) -> bool:
    """One panel per PrefVeC row: each seed's active preference over episodes, switches marked.

    Returns False (and writes nothing) when there is no line, i.e. no PrefVeC trial for ``env``.
    """
    if not lines:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(len(lines), 1, sharex=True, squeeze=False, figsize=(7, 1.8 + 2.0 * len(lines)))
    for axis, (label, label_lines) in zip(axes[:, 0], lines.items()):
        for line in label_lines:
            drawn, = axis.step(line.episodes, line.values, where="post", label=f"seed {line.seed}: w_{line.component}")
            at_switch = np.searchsorted(line.episodes, line.switch_episodes)
            axis.plot(line.switch_episodes, line.values[at_switch], "o", color=drawn.get_color(), markersize=4)
        axis.set_yscale("symlog", linthresh=1.0)
        axis.set_ylabel(label, fontsize="small")
        axis.grid(alpha=0.3)
        axis.legend(loc="lower left", fontsize="x-small")
    axes[0, 0].set_title(f"{env}: active preference w per task (dots: task switches)")
    axes[-1, 0].set_xlabel("training episodes")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return True


def plot_replay_share(table: pd.DataFrame, env: str, path: Path, feature: str = "collision") -> bool:
    """Grouped bars: per task, each PrefVeC row's replayed ``feature`` share (± std over seeds)."""
    if table.empty:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algorithms, tasks = list(dict.fromkeys(table["algorithm"])), sorted(table["task"].unique())
    width = 0.8 / len(algorithms)
    figure, axis = plt.subplots(figsize=(7, 3.5))
    for i, algo in enumerate(algorithms):
        rows = table[table["algorithm"] == algo].set_index("task").reindex(tasks)
        axis.bar(np.arange(len(tasks)) + (i - (len(algorithms) - 1) / 2) * width, rows["mean"], width,
                 yerr=rows["std"], label=algo, capsize=3)
    axis.set_xticks(np.arange(len(tasks)), [f"task {t}" for t in tasks])
    axis.set_ylabel(f"share of replayed transitions\nwith {feature}")
    axis.set_title(f"{env}: replayed {feature} transitions per task (mean ± std over seeds)")
    axis.grid(alpha=0.3, axis="y")
    axis.legend(fontsize="small")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return True
