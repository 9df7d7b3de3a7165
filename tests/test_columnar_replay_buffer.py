"""The columnar buffer's ``add``: RLlib's ``add`` node for node without its copies (``owned=True``), and its columns."""

import copy

import gymnasium as gym
import numpy as np
from ray.rllib.core.columns import Columns
from ray.rllib.env.single_agent_episode import SingleAgentEpisode

from rllib_prefvec.algorithm.columnar_replay_buffer import ColumnarPrioritizedEpisodeReplayBuffer
from rllib_prefvec.constants import PHI
from tests.chain_env import CHAIN_ID


def sampled_chunks(num_calls: int, fragment: int, seed: int = 0):
    """What an env runner's ``sample(num_timesteps=fragment)`` returns, call after call, on the chain.

    Each call's list holds the episodes finished in it, then the ongoing episode's chunk; the
    runner goes on with ``cut()`` of that chunk, and returns every chunk numpy'ized.
    """
    env, rng = gym.make(CHAIN_ID), np.random.default_rng(seed)

    def new_episode():
        obs, info = env.reset(seed=int(rng.integers(10**6)))
        episode = SingleAgentEpisode(observation_space=env.observation_space, action_space=env.action_space)
        episode.add_env_reset(observation=obs, infos=info)
        return episode

    episode = new_episode()
    for _ in range(num_calls):
        returned = []
        for _ in range(fragment):
            action = int(rng.integers(2))
            obs, reward, terminated, truncated, info = env.step(action)
            episode.add_env_step(observation=obs, action=action, reward=reward, infos=info,
                                 terminated=terminated, truncated=truncated)
            if episode.is_done:
                returned.append(episode.to_numpy())
                episode = new_episode()
        if episode.t > episode.t_started:
            ongoing, episode = episode, episode.cut()
            returned.append(ongoing.to_numpy())
        yield returned


def buffer_state(buffer):
    """Everything ``add`` changes, in comparable form."""
    return {
        "indices": list(buffer._indices),
        "tree_to_sample": dict(buffer._tree_idx_to_sample_idx),
        "free_nodes": list(buffer._free_nodes),
        "max_idx": buffer._max_idx,
        "timesteps": (buffer._num_timesteps, buffer._num_timesteps_added, buffer._num_episodes_evicted),
        "episode_ids": dict(buffer.episode_id_to_index),
        "episodes": [(episode.id_, len(episode), episode.is_terminated, episode.get_return(),
                      np.asarray(episode.get_observations()).tolist()) for episode in buffer.episodes],
        "sum_tree": buffer._sum_segment.value.tolist(),
        "min_tree": buffer._min_segment.value.tolist(),
        "columns": {name: column.tolist() for name, column in buffer._columns.items()},
        "row_source": buffer._row_source.tolist(),
    }


def assert_columns_hold_each_transition(buffer):
    """Every stored transition's row, against that transition read from its episode step by step."""
    columns = buffer._columns
    for episode_idx, ts, row in buffer._indices:
        episode = buffer.episodes[episode_idx - buffer._num_episodes_evicted]
        last = ts + 1 == len(episode)
        assert np.array_equal(columns[Columns.OBS][row], episode.get_observations(ts))
        assert np.array_equal(columns[Columns.NEXT_OBS][row], episode.get_observations(ts + 1))
        assert columns[Columns.ACTIONS][row] == episode.get_actions(ts)
        assert np.array_equal(columns[PHI][row], episode.get_infos(ts + 1)["phi"])  # the step out of s_t
        assert columns[Columns.TERMINATEDS][row] == (last and episode.is_terminated)
        assert columns[Columns.TRUNCATEDS][row] == (last and episode.is_truncated)


def test_an_owned_add_builds_rllibs_buffer_node_for_node_and_leaves_the_runners_chunks_as_they_were():
    # Capacity 120: the first calls fit, later ones evict (RLlib's own add takes over).
    rllibs = ColumnarPrioritizedEpisodeReplayBuffer(capacity=120, alpha=0.9)
    owned = ColumnarPrioritizedEpisodeReplayBuffer(capacity=120, alpha=0.9)
    handed_over = []  # (chunk, its length and return when returned), as the runner's metrics read them
    fast_adds = []
    add_without_eviction = owned._add_without_eviction
    owned._add_without_eviction = lambda *args: fast_adds.append(1) or add_without_eviction(*args)
    for call, chunks in enumerate(sampled_chunks(num_calls=40, fragment=5)):
        rllibs.add(copy.deepcopy(chunks))
        owned.add(chunks, owned=True)
        handed_over += [(chunk, len(chunk), chunk.get_return()) for chunk in chunks]
        if call == 3:  # later transitions get new priorities, so insertion uses a new maximum
            for buffer in (rllibs, owned):
                buffer.rng = np.random.default_rng(call)
                buffer.sample_transitions(num_items=8)
                buffer.update_priorities(np.linspace(0.5, 3.0, 8))
        assert buffer_state(owned) == buffer_state(rllibs), f"after call {call}"
    # Both ways were taken, and episodes did come in several chunks.
    assert 0 < len(fast_adds) < 40 and rllibs._num_episodes_evicted > 0
    assert len({chunk.id_ for chunk, _, _ in handed_over}) < len(handed_over)
    assert all((len(chunk), chunk.get_return()) == (length, ret) for chunk, length, ret in handed_over)
    assert rllibs.get_metrics() == owned.get_metrics()
    assert_columns_hold_each_transition(owned)
    rllibs.rng, owned.rng = np.random.default_rng(1), np.random.default_rng(1)
    drawn, redrawn = rllibs.sample_transitions(num_items=64, beta=0.4), owned.sample_transitions(num_items=64, beta=0.4)
    assert all(np.array_equal(drawn[key], redrawn[key]) for key in drawn)


def test_an_owned_add_keeps_a_finished_chunk_and_copies_one_that_will_grow():
    buffer = ColumnarPrioritizedEpisodeReplayBuffer(capacity=1000)
    calls = sampled_chunks(num_calls=10, fragment=5)
    chunks = next(calls)
    while chunks[-1].is_done or not any(chunk.is_done for chunk in chunks):
        chunks = next(calls)
    buffer.add(chunks, owned=True)
    stored = {episode.id_: episode for episode in buffer.episodes}
    finished, ongoing = chunks[0], chunks[-1]
    assert stored[finished.id_] is finished  # RLlib would have stored a deep copy
    assert stored[ongoing.id_] is not ongoing and len(stored[ongoing.id_]) == len(ongoing)
