"""RLlib's PrioritizedEpisodeReplayBuffer with batched priority trees and a sampler that returns columns.

Storage of episodes, max-priority insertion and eviction are RLlib's. What differs:
- the sum/min segment trees keep their nodes in numpy (``array_segment_tree``), and
  ``update_priorities`` is RLlib's rule as one batched update, in float64;
- ``add`` also writes each new transition once into preallocated columns (obs, next obs, action,
  reward, phi, terminated, truncated; one row per tree index), and ``sample_transitions`` draws a whole
  batch by priority and returns those rows with their importance weights. RLlib's ``sample()``
  builds one ``SingleAgentEpisode`` per drawn transition for the learner connector instead;
- ``add(..., owned=True)``, for chunks straight from an env runner in this process, keeps the
  chunks it never changes as they are: RLlib deep-copies every chunk (~0.2 ms each on GridWorld,
  most of it the gym spaces) and sets each new transition's tree leaves one by one.
The columns double the memory of the stored observations; checkpoints do not hold them.
"""

from __future__ import annotations

import copy
from collections import deque
from typing import Any, Dict

import numpy as np
import torch
from ray.rllib.core import DEFAULT_AGENT_ID, DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.utils import force_list
from ray.rllib.utils.replay_buffers.prioritized_episode_buffer import PrioritizedEpisodeReplayBuffer

from rllib_prefvec.algorithm.array_segment_tree import ArrayMinSegmentTree, ArraySumSegmentTree
from rllib_prefvec.constants import PHI

WEIGHTS = "weights"
COLUMN_DTYPES = {
    Columns.OBS: np.float32,
    Columns.NEXT_OBS: np.float32,
    Columns.ACTIONS: np.int64,
    Columns.REWARDS: np.float32,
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

    def add(self, episodes, weight: float | None = None, *, owned: bool = False) -> None:
        """RLlib's ``add``, then each new transition written once into the columns ``sample_transitions`` reads.

        Args:
            episodes: episode chunks, as an env runner returns them.
            weight: priority of the new transitions; None: the largest so far (RLlib's default).
            owned: the chunks come straight from an env runner in this process (not through Ray's
                object store, whose arrays a stored chunk would keep pinned), and nothing but that
                runner's episode metrics reads them afterwards. Then, while nothing has to be
                evicted, only a chunk that later chunks will be appended to is copied (the runner
                still reads its length and return); the result is RLlib's, node for node.
        """
        episodes = force_list(episodes)
        if owned and self._num_timesteps + sum(len(episode) for episode in episodes) <= self.capacity:
            self._add_without_eviction(episodes, weight)
        else:
            super().add(episodes, weight)
        # RLlib appends the new transitions' (episode, timestep, tree index) at the end of
        # `_indices`; walk back until a row already holds its transition.
        new = []
        for episode_idx, episode_ts, row in reversed(self._indices):
            if row < len(self._row_source) and tuple(self._row_source[row]) == (episode_idx, episode_ts):
                break
            new.append((episode_idx, episode_ts, row))
        if new:
            self._write_rows(new[::-1])

    def _add_without_eviction(self, episodes, weight: float | None) -> None:
        """RLlib's ``add`` where nothing is evicted: the same episodes, indices, tree nodes and metrics."""
        priority = (self._max_priority if weight is None else weight) ** self._alpha
        added = {"episodes": 0, "steps": 0}
        nodes = []
        for episode in episodes:
            self._num_timesteps += len(episode)
            self._num_timesteps_added += len(episode)
        for episode in episodes:
            if episode.id_ in self.episode_id_to_index:  # a later chunk: appended, itself unchanged
                episode_idx = self.episode_id_to_index[episode.id_]
                stored = self.episodes[episode_idx - self._num_episodes_evicted]
                first_ts = len(stored)
                stored.concat_episode(episode)
            else:
                if not episode.is_done:  # later chunks will be appended to it
                    # Its own copy, sharing only the gym spaces (never changed): ~1/3 of a full copy.
                    spaces = (episode.observation_space, episode.action_space)
                    episode = copy.deepcopy(episode, {id(space): space for space in spaces})
                self.episodes.append(episode)
                episode_idx = len(self.episodes) - 1 + self._num_episodes_evicted
                self.episode_id_to_index[episode.id_] = episode_idx
                first_ts = 0
                added["episodes"] += 1
            new = [self._free_nodes.popleft() for _ in range(len(episode))]
            for offset, node in enumerate(new):
                self._tree_idx_to_sample_idx[node] = len(self._indices) + offset
            self._indices.extend((episode_idx, first_ts + offset, node) for offset, node in enumerate(new))
            nodes.extend(new)
            added["steps"] += len(episode)
        if nodes:
            self._max_idx = max(self._max_idx, max(nodes))
            self._sum_segment.set_leaves(np.array(nodes), np.full(len(nodes), priority))
            self._min_segment.set_leaves(np.array(nodes), np.full(len(nodes), priority))
        none = {DEFAULT_AGENT_ID: 0}
        self._update_add_metrics(
            num_episodes_added=added["episodes"], num_env_steps_added=added["steps"],
            num_episodes_evicted=0, num_env_steps_evicted=0,
            agent_to_num_episodes_added={DEFAULT_AGENT_ID: added["episodes"]},
            agent_to_num_steps_added={DEFAULT_AGENT_ID: added["steps"]},
            agent_to_num_episodes_evicted=none, agent_to_num_steps_evicted=none,
            module_to_num_episodes_added={DEFAULT_MODULE_ID: added["episodes"]},
            module_to_num_steps_added={DEFAULT_MODULE_ID: added["steps"]},
            module_to_num_episodes_evicted={DEFAULT_MODULE_ID: 0}, module_to_num_steps_evicted={DEFAULT_MODULE_ID: 0},
        )

    def _write_rows(self, entries) -> None:
        """Write the transitions ``entries`` ((episode index, timestep, row) each, in ``_indices`` order) into the columns.

        Each run of one episode's consecutive timesteps is read with one slice per field.
        """
        rows = np.array([row for _, _, row in entries], dtype=np.int64)
        values = {name: [] for name in COLUMN_DTYPES}
        start = 0
        while start < len(entries):
            episode_idx, first, _ = entries[start]
            stop = start + 1
            while stop < len(entries) and entries[stop][:2] == (episode_idx, first + stop - start):
                stop += 1
            end = first + stop - start  # the run's transitions are timesteps first .. end - 1
            episode = self.episodes[episode_idx - self._num_episodes_evicted]
            observations = np.asarray(episode.get_observations(slice(first, end + 1)))
            values[Columns.OBS].append(observations[:-1])
            values[Columns.NEXT_OBS].append(observations[1:])
            values[Columns.ACTIONS].append(np.asarray(episode.get_actions(slice(first, end))))
            values[Columns.REWARDS].append(np.asarray(episode.get_rewards(slice(first, end))))
            values[PHI].append([info["phi"] for info in episode.get_infos(slice(first + 1, end + 1))])
            ends_episode = np.arange(first, end) + 1 == len(episode)
            values[Columns.TERMINATEDS].append(ends_episode & episode.is_terminated)
            values[Columns.TRUNCATEDS].append(ends_episode & episode.is_truncated)
            start = stop
        values = {name: np.concatenate([np.asarray(run, dtype=COLUMN_DTYPES[name]) for run in runs])
                  for name, runs in values.items()}
        needed = int(rows.max()) + 1
        if needed > len(self._row_source):  # grow by doubling: rows are tree indices, handed out low first
            size = max(needed, 2 * len(self._row_source), 1024)
            self._row_source = np.concatenate([self._row_source, np.full((size - len(self._row_source), 2), -1)])
            for name, column in values.items():
                grown = np.zeros((size, *column.shape[1:]), dtype=column.dtype)
                if name in self._columns:
                    grown[: len(self._columns[name])] = self._columns[name]
                self._columns[name] = grown
        for name, column in values.items():
            self._columns[name][rows] = column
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
        leaf_values = floored**self._alpha
        self._sum_segment.set_leaves(indices, leaf_values)
        self._min_segment.set_leaves(indices, leaf_values)
        self._max_priority = max(self._max_priority, float(floored.max()))
        self._last_sampled_indices.clear()

    def sample_transitions(self, num_items: int, beta: float = 0.0, normalize_per: int | None = None) -> Dict[str, np.ndarray]:
        """Draw ``num_items`` transitions by priority; returns a dict of columns of length ``num_items``.

        Columns: ``obs``, ``new_obs``, ``actions``, ``rewards``, ``phi`` (from the info of the step out of s_t),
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
        # torch's row gather into fresh memory takes about a third of numpy's fancy indexing here.
        rows = torch.from_numpy(indices)
        columns = {name: torch.from_numpy(column).index_select(0, rows).numpy() for name, column in self._columns.items()}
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
