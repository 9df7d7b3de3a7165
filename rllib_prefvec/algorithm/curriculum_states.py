"""The states a task switch hands the dynamic rule: observations drawn from the finished task's buffer.

The rule (``rllib_prefvec.curriculum``) reads the finished head's successor features on these
states. Both draws happen on a buffer that the switch replaces right after.
"""

from __future__ import annotations

import numpy as np
from ray.rllib.policy.sample_batch import SampleBatch


def prioritized_observations(buffer, max_states: int) -> np.ndarray:
    """Observations of ``min(max_states, stored)`` transitions drawn by replay priority (published).

    Args:
        buffer: a ``ColumnarPrioritizedEpisodeReplayBuffer``; its sampled indices are reset, which
            does not matter on a buffer about to be replaced.
        max_states: the rule's N_max.
    """
    count = min(max_states, buffer.get_num_timesteps())
    if count == 0:
        return np.zeros((0,), dtype=np.float32)
    return buffer.sample_transitions(num_items=count)[SampleBatch.OBS]


def uniform_observations(buffer, max_states: int, rng: np.random.Generator) -> np.ndarray:
    """Observations of up to ``max_states`` transitions' start states, drawn uniformly without replacement.

    Args:
        buffer: any RLlib episode replay buffer; its stored episodes are read directly, because
            its ``sample()`` is prioritized.
        max_states: the rule's N_max.
        rng: the generator to draw with (the algorithm's, so that a seed fixes the states).
    """
    episodes = list(buffer.episodes)
    lengths = np.array([len(episode) for episode in episodes])
    ends = np.cumsum(lengths)
    count = min(max_states, int(ends[-1])) if len(ends) else 0
    if count == 0:
        return np.zeros((0,), dtype=np.float32)
    flat = rng.choice(int(ends[-1]), size=count, replace=False)
    which = np.searchsorted(ends, flat, side="right")
    offsets = flat - (ends[which] - lengths[which])
    return np.stack([np.asarray(episodes[e].get_observations(int(t)), dtype=np.float32) for e, t in zip(which, offsets)])
