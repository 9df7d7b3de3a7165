"""RLlib's PrioritizedEpisodeReplayBuffer with batched priority trees and a sampler that returns columns.

Storage, max-priority insertion and eviction are RLlib's. Three things differ:
- the sum/min segment trees keep their nodes in numpy (``array_segment_tree``), so a learner
  call's 1,280 draws and priority updates are a few array operations, in float64;
- ``update_priorities`` is RLlib's rule as one batched update;
- ``sample_transitions`` is the same proportional draw as ``sample()`` with ``n_step=1`` (the same
  random numbers, importance weights and ``_last_sampled_indices``) but returns numpy columns
  (obs, next obs, action, phi, terminated, weight) instead of one ``SingleAgentEpisode`` per
  transition for the learner connector.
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


class ColumnarPrioritizedEpisodeReplayBuffer(PrioritizedEpisodeReplayBuffer):
    """A PrioritizedEpisodeReplayBuffer that can also sample one-step transitions as columns."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._sum_segment = ArraySumSegmentTree(self._sum_segment.capacity)
        self._min_segment = ArrayMinSegmentTree(self._min_segment.capacity)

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
        # The same random numbers, in the same order, as one `rng.random()` per draw; a draw that
        # lands on an episode's last observation is skipped and replaced by the next one.
        indices, positions = [], []
        while len(indices) < num_items:
            drawn = self._sum_segment.find_prefixsum_idxs(self.rng.random(num_items - len(indices)) * total_segment_sum)
            for idx in drawn.tolist():
                episode_idx, episode_ts = self._indices[self._tree_idx_to_sample_idx[idx]][:2]
                episode = self.episodes[episode_idx - self._num_episodes_evicted]
                if episode_ts + 1 <= len(episode):  # as sample(): no transition starts at the last observation
                    indices.append(idx)
                    positions.append((episode, episode_ts))
        observations, next_observations, actions, phis, terminateds, truncateds = [], [], [], [], [], []
        for episode, episode_ts in positions:
            observations.append(episode.get_observations(episode_ts))
            next_observations.append(episode.get_observations(episode_ts + 1))
            actions.append(episode.get_actions(episode_ts))
            phis.append(episode.get_infos(episode_ts + 1)["phi"])
            terminateds.append(episode_ts + 1 == len(episode) and episode.is_terminated)
            truncateds.append(episode_ts + 1 == len(episode) and episode.is_truncated)
        probabilities = self._sum_segment.value[np.asarray(indices) + self._sum_segment.capacity] / total_segment_sum
        weights = (probabilities * num_timesteps) ** (-beta) / max_weight
        self._last_sampled_indices = indices
        self.sampled_timesteps += num_items
        if normalize_per:
            for start in range(0, num_items, normalize_per):
                chunk = weights[start:start + normalize_per]
                weights[start:start + normalize_per] = chunk / chunk.max()
        return {
            Columns.OBS: np.asarray(observations, dtype=np.float32),
            Columns.NEXT_OBS: np.asarray(next_observations, dtype=np.float32),
            Columns.ACTIONS: np.asarray(actions, dtype=np.int64),
            PHI: np.asarray(phis, dtype=np.float32),
            Columns.TERMINATEDS: np.asarray(terminateds, dtype=bool),
            Columns.TRUNCATEDS: np.asarray(truncateds, dtype=bool),
            WEIGHTS: weights.astype(np.float32),
        }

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
            return super().set_state(state)
        empty = {name: type(getattr(self, name))(getattr(self, name).capacity) for name in trees}
        maxlen = self._free_nodes.maxlen  # RLlib's set_state drops it
        super().set_state({**state, **{name: tree.get_state() for name, tree in empty.items()},
                           "_free_nodes": state["_free_nodes"]["head"].tolist() + list(range(*state["_free_nodes"]["run"]))})
        self._free_nodes = deque(self._free_nodes, maxlen=maxlen)
        for name, saved in trees.items():
            tree = getattr(self, name)
            for leaf, value in zip(saved["leaves"].tolist(), saved["values"].tolist()):
                tree[leaf] = value
