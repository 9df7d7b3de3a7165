"""RLlib's PrioritizedEpisodeReplayBuffer with a sampler that returns columns.

Storage, the sum/min segment trees, max-priority insertion and ``update_priorities`` are RLlib's.
The only addition is ``sample_transitions``: the same proportional draw as ``sample()`` with
``n_step=1`` (same random numbers, same importance weights, same ``_last_sampled_indices`` for the
priority update), but it returns numpy columns (obs, next obs, action, phi, terminated, weight)
instead of building one ``SingleAgentEpisode`` per transition and running the learner connector
over them — the two steps that cost PrefVeC ~15x its maths.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Dict

import numpy as np
from ray.rllib.core.columns import Columns
from ray.rllib.utils.replay_buffers.prioritized_episode_buffer import PrioritizedEpisodeReplayBuffer

from rllib_prefvec.constants import PHI

WEIGHTS = "weights"


class ColumnarPrioritizedEpisodeReplayBuffer(PrioritizedEpisodeReplayBuffer):
    """A PrioritizedEpisodeReplayBuffer that can also sample one-step transitions as columns."""

    def sample_transitions(self, num_items: int, beta: float = 0.0, normalize_per: int | None = None) -> Dict[str, np.ndarray]:
        """Draw ``num_items`` transitions by priority; returns a dict of columns of length ``num_items``.

        Columns: ``obs``, ``new_obs``, ``actions``, ``phi`` (from the info of the step out of s_t),
        ``terminateds``, ``truncateds`` and ``weights``: importance weights ``(N·P(i))^-β`` divided by
        the largest possible one (the lowest-priority transition's, RLlib's and Schaul et al.'s rule),
        or, with ``normalize_per=B``, by the largest in each consecutive minibatch of B (the
        published code's ``PrioritizedReplayBuffer.sample``).
        Afterwards ``update_priorities`` applies to exactly these transitions, as after ``sample()``.
        """
        self._last_sampled_indices = []
        total_segment_sum = self._sum_segment.sum()
        p_min = self._min_segment.min() / total_segment_sum
        max_weight = (p_min * self.get_num_timesteps()) ** (-beta)
        observations, next_observations, actions, phis, terminateds, truncateds, weights = [], [], [], [], [], [], []
        while len(actions) < num_items:
            random_sum = self.rng.random() * self._sum_segment.sum()
            idx = self._sum_segment.find_prefixsum_idx(random_sum)
            p_sample = self._sum_segment[idx] / total_segment_sum
            weight = (p_sample * self.get_num_timesteps()) ** (-beta)
            episode_idx, episode_ts = self._indices[self._tree_idx_to_sample_idx[idx]][:2]
            episode = self.episodes[episode_idx - self._num_episodes_evicted]
            if episode_ts + 1 > len(episode):
                continue  # as sample(): no transition starts at the last observation
            observations.append(episode.get_observations(episode_ts))
            next_observations.append(episode.get_observations(episode_ts + 1))
            actions.append(episode.get_actions(episode_ts))
            phis.append(episode.get_infos(episode_ts + 1)["phi"])
            terminateds.append(episode_ts + 1 == len(episode) and episode.is_terminated)
            truncateds.append(episode_ts + 1 == len(episode) and episode.is_truncated)
            weights.append(weight / max_weight)
            self._last_sampled_indices.append(idx)
        self.sampled_timesteps += num_items
        weights = np.asarray(weights, dtype=np.float64)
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
