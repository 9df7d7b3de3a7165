"""RLlib's PrioritizedEpisodeReplayBuffer with batched priority trees and a sampler that returns columns.

Storage of episodes, max-priority insertion and eviction are RLlib's. What differs:
- the sum/min segment trees keep their nodes in numpy (``array_segment_tree``), and
  ``update_priorities`` is RLlib's rule as one batched update, in float64;
- ``add`` also writes each new transition once into preallocated columns (obs, next obs, action,
  phi, terminated, truncated; one row per tree index), and ``sample_transitions`` draws a whole
  batch by priority and returns those rows with their importance weights. RLlib's ``sample()``
  builds one ``SingleAgentEpisode`` per drawn transition for the learner connector instead.
The columns double the memory of the stored observations; checkpoints do not hold them.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Dict

import numpy as np
from ray.rllib.core.columns import Columns
from ray.rllib.utils.replay_buffers.prioritized_episode_buffer import PrioritizedEpisodeReplayBuffer

from rllib_prefvec.algorithm.array_segment_tree import ArrayMinSegmentTree, ArraySumSegmentTree
from rllib_prefvec.constants import PHI

WEIGHTS = "weights"
COLUMN_DTYPES = {
    Columns.OBS: np.float32,
    Columns.NEXT_OBS: np.float32,
    Columns.ACTIONS: np.int64,
    PHI: np.float32,
    Columns.TERMINATEDS: bool,
    Columns.TRUNCATEDS: bool,
}


class ColumnarPrioritizedEpisodeReplayBuffer(PrioritizedEpisodeReplayBuffer):
    """A PrioritizedEpisodeReplayBuffer that can also sample one-step transitions as columns."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._sum_segment = ArraySumSegmentTree(self._sum_segment.capacity)
        self._min_segment = ArrayMinSegmentTree(self._min_segment.capacity)
        self._columns: Dict[str, np.ndarray] = {}  # one row per segment-tree index
        self._row_source = np.zeros((0, 2), dtype=np.int64)  # (episode index, timestep) written to each row

    def add(self, episodes, weight: float | None = None) -> None:
        """RLlib's ``add``, then each new transition written once into the columns ``sample_transitions`` reads."""
        super().add(episodes, weight)
        # RLlib appends the new transitions' (episode, timestep, tree index) at the end of
        # `_indices`; walk back until a row already holds its transition.
        new = []
        for episode_idx, episode_ts, row in reversed(self._indices):
            if row < len(self._row_source) and tuple(self._row_source[row]) == (episode_idx, episode_ts):
                break
            new.append((episode_idx, episode_ts, row))
        if new:
            self._write_rows(new)

    def _write_rows(self, entries) -> None:
        rows = np.array([row for _, _, row in entries], dtype=np.int64)
        values = {name: [] for name in (Columns.OBS, Columns.NEXT_OBS, Columns.ACTIONS, PHI, Columns.TERMINATEDS,
                                        Columns.TRUNCATEDS)}
        for episode_idx, episode_ts, _ in entries:
            episode = self.episodes[episode_idx - self._num_episodes_evicted]
            last = episode_ts + 1 == len(episode)
            values[Columns.OBS].append(episode.get_observations(episode_ts))
            values[Columns.NEXT_OBS].append(episode.get_observations(episode_ts + 1))
            values[Columns.ACTIONS].append(episode.get_actions(episode_ts))
            values[PHI].append(episode.get_infos(episode_ts + 1)["phi"])
            values[Columns.TERMINATEDS].append(last and episode.is_terminated)
            values[Columns.TRUNCATEDS].append(last and episode.is_truncated)
        needed = int(rows.max()) + 1
        if needed > len(self._row_source):  # grow by doubling: rows are tree indices, handed out low first
            size = max(needed, 2 * len(self._row_source), 1024)
            self._row_source = np.concatenate([self._row_source, np.full((size - len(self._row_source), 2), -1)])
            for name, items in values.items():
                sample = np.asarray(items[0], dtype=COLUMN_DTYPES[name])
                grown = np.zeros((size, *sample.shape), dtype=sample.dtype)
                if name in self._columns:
                    grown[: len(self._columns[name])] = self._columns[name]
                self._columns[name] = grown
        for name, items in values.items():
            self._columns[name][rows] = np.asarray(items, dtype=COLUMN_DTYPES[name])
        self._row_source[rows] = [(episode_idx, episode_ts) for episode_idx, episode_ts, _ in entries]

    def update_priorities(self, priorities: np.ndarray, module_id: Any = None) -> None:
        """RLlib's ``update_priorities`` for the last sampled batch, as one batched tree update.

        Same rule: each priority floored at 1e-12 and raised to α, a repeated transition keeps its
        last priority, and the running maximum (new transitions' priority) grows. In float64,
        where RLlib's scalar loop computes in the priorities' own dtype (float32 here).
        """
        assert len(priorities) == len(self._last_sampled_indices)
        floored = np.maximum(np.asarray(priorities, dtype=np.float64), 1e-12)
        indices = np.asarray(self._last_sampled_indices, dtype=np.int64)
        assert ((indices >= 0) & (indices < self._sum_segment.capacity)).all()
        self._sum_segment.set_leaves(indices, floored**self._alpha)
        self._min_segment.set_leaves(indices, floored**self._alpha)
        self._max_priority = max(self._max_priority, float(floored.max()))
        self._last_sampled_indices.clear()

    def sample_transitions(self, num_items: int, beta: float = 0.0, normalize_per: int | None = None) -> Dict[str, np.ndarray]:
        """Draw ``num_items`` transitions by priority; returns a dict of columns of length ``num_items``.

        Columns: ``obs``, ``new_obs``, ``actions``, ``phi`` (from the info of the step out of s_t),
        ``terminateds``, ``truncateds`` and ``weights``: importance weights ``(N·P(i))^-β`` divided by
        the largest possible one (the lowest-priority transition's, RLlib's and Schaul et al.'s rule),
        or, with ``normalize_per=B``, by the largest in each consecutive minibatch of B (the
        published code's ``PrioritizedReplayBuffer.sample``).
        Afterwards ``update_priorities`` applies to exactly these transitions, as after ``sample()``.
        """
        total_segment_sum = self._sum_segment.sum()
        p_min = self._min_segment.min() / total_segment_sum
        num_timesteps = self.get_num_timesteps()
        max_weight = (p_min * num_timesteps) ** (-beta)
        indices = self._sum_segment.find_prefixsum_idxs(self.rng.random(num_items) * total_segment_sum)
        probabilities = self._sum_segment.value[indices + self._sum_segment.capacity] / total_segment_sum
        weights = (probabilities * num_timesteps) ** (-beta) / max_weight
        self._last_sampled_indices = indices.tolist()
        self.sampled_timesteps += num_items
        if normalize_per:
            for start in range(0, num_items, normalize_per):
                chunk = weights[start:start + normalize_per]
                weights[start:start + normalize_per] = chunk / chunk.max()
        columns = {name: column[indices] for name, column in self._columns.items()}
        return {**columns, WEIGHTS: weights.astype(np.float32)}

    # Checkpoints. RLlib's state holds both segment trees and the free-node list in full: about
    # 2 million Python floats per tree and 1 million node ids at the default capacity (~43 MB
    # pickled) however little is stored. Only the leaves in use carry information; the inner
    # nodes are recomputed from them exactly as the buffer computes them.
    def get_state(self) -> Dict[str, Any]:
        state = super().get_state()
        used = np.fromiter(self._tree_idx_to_sample_idx, dtype=np.int64)
        leaves = used + self._sum_segment.capacity
        state["_sum_segment"] = {"leaves": used, "values": np.asarray(self._sum_segment.value)[leaves]}
        state["_min_segment"] = {"leaves": used, "values": np.asarray(self._min_segment.value)[leaves]}
        # The free nodes end in one increasing run (those never used yet): stored as its bounds.
        nodes = np.fromiter(self._free_nodes, dtype=np.int64)
        breaks = np.flatnonzero(np.diff(nodes) != 1)
        run_start = int(breaks[-1]) + 1 if len(breaks) else 0
        run = (int(nodes[run_start]), int(nodes[-1]) + 1) if len(nodes) else (0, 0)
        state["_free_nodes"] = {"head": nodes[:run_start], "run": run}
        return state

    def set_state(self, state: Dict[str, Any]) -> None:
        trees = {"_sum_segment": state["_sum_segment"], "_min_segment": state["_min_segment"]}
        if not isinstance(trees["_sum_segment"], dict):  # RLlib's own full layout
            super().set_state(state)
            return self._rewrite_columns()
        empty = {name: type(getattr(self, name))(getattr(self, name).capacity) for name in trees}
        maxlen = self._free_nodes.maxlen  # RLlib's set_state drops it
        super().set_state({**state, **{name: tree.get_state() for name, tree in empty.items()},
                           "_free_nodes": state["_free_nodes"]["head"].tolist() + list(range(*state["_free_nodes"]["run"]))})
        self._free_nodes = deque(self._free_nodes, maxlen=maxlen)
        for name, saved in trees.items():
            tree = getattr(self, name)
            tree.set_leaves(saved["leaves"], saved["values"])
        self._rewrite_columns()

    def _rewrite_columns(self) -> None:
        """The columns of every stored transition, from the episodes (checkpoints do not hold them)."""
        self._columns, self._row_source = {}, np.zeros((0, 2), dtype=np.int64)
        if self._indices:
            self._write_rows(list(self._indices))
