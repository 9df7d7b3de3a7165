"""When PrefVeC switches task, to which preference, and the ε of each task: plain Python, no Ray.

The algorithm asks ``due(episodes)`` after every training step; when a switch is due it hands
``next_preference(psi)`` the finished head's successor features on states from the task's buffer
and records the switch with ``advance``. Budget split (docs/design.md, "The algorithm as run"): each of the K
tasks gets ``budget / K`` episodes and the last one is always w_T. Once w_T is reached early,
``after_target="repeat"`` (the published code) trains it again as a new task at every remaining
switch (head copied, fresh optimizer, ε restarted, buffer emptied); ``"stop"`` gives the final
task the rest of the budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from rllib_prefvec import curriculum as imc


@dataclass
class CurriculumSchedule:
    """The task sequence of one PrefVeC run.

    Args:
        mode: ``"dynamic"``, ``"static"`` or ``"none"``.
        target: w_T.
        num_tasks: K, the heads allocated (the last task is always w_T).
        budget_episodes: total training episodes, split evenly over the K tasks.
        preferences: the preferences known so far: the whole static list, or task 1.
        rho: dynamic rule's fraction of states whose greedy action changes.
        margin: dynamic rule's ε added to δ.
        exploration: ``(start, end, fraction)`` of each task's linear ε schedule.
        rule: dynamic rule, ``"published"`` (Eq. 10 as the authors' code computes it) or
            ``"rho_fraction"`` (a fraction ρ of the states changes action).
        gap: the features the published rule's gap reads, ``"all_features"`` or ``"first_two_features"``.
        after_target: ``"repeat"`` (train w_T again at every remaining switch) or ``"stop"``.
    """

    mode: str
    target: np.ndarray
    num_tasks: int
    budget_episodes: int
    preferences: List[List[float]]
    rho: float = 0.1
    margin: float = imc.DEFAULT_EPSILON
    exploration: Sequence[float] = (0.5, 0.01, 0.4)
    rule: str = "published"
    gap: str = "all_features"
    after_target: str = "repeat"
    task: int = 0
    task_start_episode: int = 0
    changed_fraction: float = float("nan")
    switch_episodes: List[int] = field(default_factory=list)

    @property
    def preference(self) -> np.ndarray:
        """The active task's preference."""
        return np.asarray(self.preferences[self.task], dtype=np.float64)

    def task_end_episode(self, task: int) -> float:
        """Training-episode count at which ``task`` ends; ``inf`` for the final task."""
        if task >= self.num_tasks - 1:
            return math.inf
        return round((task + 1) * self.budget_episodes / self.num_tasks)

    def due(self, episodes_total: int) -> bool:
        """True when the active task's budget is spent and another task follows it."""
        if self.after_target == "stop" and np.array_equal(self.preference, self.target):
            return False
        return episodes_total >= self.task_end_episode(self.task)

    def next_preference(self, psi: Optional[np.ndarray]) -> np.ndarray:
        """w of the next task, from the finished head's ψ on N buffer states (N, A, d), or None if none."""
        following = self.task + 1
        if self.mode == "static":
            return np.asarray(self.preferences[following], dtype=np.float64)
        if following == self.num_tasks - 1 or np.array_equal(self.preference, self.target):
            return self.target.copy()  # the last allowed task is always w_T, and w_T repeats
        if psi is None or len(psi) == 0:
            # No visited states to measure: as the rule does when too few states can switch.
            group = imc.current_group(self.preference, self.target)
            jumped = self.preference.copy()
            jumped[group] = self.target[group]
            return jumped
        if self.rule == "published":
            return imc.next_preference_published(psi, self.preference, self.target, self.rho, self.gap)
        return imc.next_preference(psi, self.preference, self.target, self.rho, self.margin)

    def advance(self, w_next: Sequence[float], episodes_total: int, changed_fraction: float) -> int:
        """Record the switch to the next task with preference ``w_next``; returns its index."""
        self.task += 1
        if self.mode != "static":
            self.preferences.append([float(x) for x in w_next])
        self.task_start_episode = episodes_total
        self.changed_fraction = float(changed_fraction)
        self.switch_episodes.append(int(episodes_total))
        return self.task

    def exploration_epsilon(self, episodes_total: int) -> float:
        """ε decaying linearly from start to end over the first ``fraction`` of the task's episodes."""
        start, end, fraction = self.exploration
        progress = (episodes_total - self.task_start_episode) / (fraction * self.budget_episodes / self.num_tasks)
        return start + (end - start) * min(1.0, max(0.0, progress))

    def state(self) -> Dict[str, Any]:
        """What a checkpoint stores (plain Python values)."""
        return {
            "task": self.task,
            "preferences": [list(map(float, row)) for row in self.preferences],
            "task_start_episode": self.task_start_episode,
            "changed_fraction": self.changed_fraction,
            "switch_episodes": list(self.switch_episodes),
        }

    def load_state(self, state: Dict[str, Any]) -> None:
        """Restore what ``state()`` returned."""
        self.task = int(state["task"])
        self.preferences = [list(row) for row in state["preferences"]]
        self.task_start_episode = int(state["task_start_episode"])
        self.changed_fraction = float(state["changed_fraction"])
        self.switch_episodes = list(state["switch_episodes"])


def changed_action_fraction(psi: Optional[np.ndarray], w_before: np.ndarray, w_after: np.ndarray) -> float:
    """Fraction of states whose greedy action differs between ``w_before`` and ``w_after`` (NaN without states)."""
    if psi is None or len(psi) == 0:
        return float("nan")
    return float(np.mean(np.argmax(psi @ w_after, -1) != np.argmax(psi @ w_before, -1)))
