"""The columnar buffer: ``add`` as RLlib's node for node without its copies (``owned=True``), its
columns, its draws against RLlib's ``sample()`` and learner connectors, and its checkpoint."""

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from ray.rllib.connectors.learner.add_next_observations_from_episodes_to_train_batch import (
    AddNextObservationsFromEpisodesToTrainBatch,
)
from ray.rllib.core.columns import Columns
from ray.rllib.env.single_agent_episode import SingleAgentEpisode
from ray.rllib.utils.replay_buffers.prioritized_episode_buffer import PrioritizedEpisodeReplayBuffer

from rllib_prefvec.algorithm.columnar_replay_buffer import WEIGHTS, ColumnarPrioritizedEpisodeReplayBuffer
from rllib_prefvec.algorithm.curriculum_states import uniform_observations
from rllib_prefvec.algorithm.prefvec_learner import AddPhiFromEpisodesToTrainBatch
from rllib_prefvec.constants import PHI
from tests.chain_env import CHAIN_ID
from tests.episodes import counter_episode, random_chain_episodes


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
        assert columns[Columns.REWARDS][row] == np.float32(episode.get_rewards(ts))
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


def test_the_columnar_sampler_draws_exactly_what_rllibs_sample_and_connectors_give():
    def filled_buffer():
        buffer = ColumnarPrioritizedEpisodeReplayBuffer(capacity=1000, alpha=0.9)
        buffer.rng = np.random.default_rng(7)  # both buffers draw the same random numbers
        source = random_chain_episodes(n=30, seed=3)
        buffer.add(list(source.episodes))
        buffer.sample(num_items=50, n_step=1)  # give the transitions different priorities
        buffer.update_priorities(np.linspace(0.01, 5.0, 50))
        return buffer

    episode_path, columnar = filled_buffer(), filled_buffer()
    sampled = episode_path.sample(num_items=200, n_step=1, beta=0.6, include_infos=True)
    batch = {}
    for connector in (AddNextObservationsFromEpisodesToTrainBatch(), AddPhiFromEpisodesToTrainBatch()):
        batch = connector(rl_module=None, batch=batch, episodes=sampled, explore=False, shared_data={})
    columns = columnar.sample_transitions(num_items=200, beta=0.6)

    def flat(per_episode):
        return np.concatenate([np.stack(items) for items in per_episode.values()])

    assert columnar._last_sampled_indices == episode_path._last_sampled_indices
    np.testing.assert_array_equal(columns[Columns.OBS], [e.get_observations(0) for e in sampled])
    np.testing.assert_array_equal(columns[Columns.NEXT_OBS], flat(batch[Columns.NEXT_OBS]))
    np.testing.assert_array_equal(columns[PHI], flat(batch[PHI]))
    np.testing.assert_array_equal(columns[Columns.ACTIONS], [e.get_actions(0) for e in sampled])
    np.testing.assert_array_equal(columns[Columns.REWARDS], np.float32([e.get_rewards(0) for e in sampled]))
    np.testing.assert_array_equal(columns[Columns.TERMINATEDS], [e.is_terminated for e in sampled])
    np.testing.assert_array_equal(columns[Columns.TRUNCATEDS], [e.is_truncated for e in sampled])
    np.testing.assert_allclose(columns[WEIGHTS], [e.get_extra_model_outputs("weights", 0) for e in sampled], rtol=1e-6)
    assert columns[Columns.TERMINATEDS].any() and not columns[Columns.TERMINATEDS].all()
    assert len(set(columns[WEIGHTS].tolist())) > 1  # priorities differ, so the IS weights do


def test_batch_max_importance_weights_keep_the_ratios_and_peak_at_one_per_minibatch():
    def sample(normalize_per):
        buffer = ColumnarPrioritizedEpisodeReplayBuffer(capacity=1000, alpha=0.9)
        buffer.add(list(random_chain_episodes(n=30).episodes))
        buffer.rng = np.random.default_rng(0)
        buffer.sample_transitions(num_items=40)
        buffer.update_priorities(np.linspace(0.01, 3.0, 40))  # uneven priorities
        return buffer.sample_transitions(num_items=48, beta=0.6, normalize_per=normalize_per)[WEIGHTS]

    global_min, per_batch = sample(None), sample(16)
    assert global_min.max() <= 1.0 + 1e-6
    for start in range(0, 48, 16):
        chunk, reference = per_batch[start:start + 16], global_min[start:start + 16]
        assert chunk.max() == pytest.approx(1.0)
        np.testing.assert_allclose(chunk, reference / reference.max(), rtol=1e-6)


def test_uniform_curriculum_states_are_each_stored_transitions_start_state_once():
    buffer = PrioritizedEpisodeReplayBuffer(capacity=100)
    buffer.add([counter_episode(3), counter_episode(5), counter_episode(1)])
    rng = np.random.default_rng(0)
    every = uniform_observations(buffer, max_states=100, rng=rng)
    # CounterEnv's observation is the step count: transitions start at s_0..s_{n-1}, never at s_n.
    assert sorted(every[:, 0].tolist()) == sorted([0, 1, 2] + [0, 1, 2, 3, 4] + [0])
    some = uniform_observations(buffer, max_states=4, rng=rng)
    assert some.shape[0] == 4 and set(some[:, 0].tolist()) <= {0, 1, 2, 3, 4}


def test_the_columnar_buffers_checkpoint_keeps_only_used_leaves_and_restores_the_trees_exactly():
    def buffer():
        return ColumnarPrioritizedEpisodeReplayBuffer(capacity=5000, alpha=0.9)

    original = buffer()
    original.add(list(random_chain_episodes(n=30, seed=3).episodes))
    original.sample_transitions(num_items=40)
    original.update_priorities(np.linspace(0.01, 5.0, 40))
    state = original.get_state()
    restored = buffer()
    restored.set_state(pickle.loads(pickle.dumps(state)))

    assert np.array_equal(restored._sum_segment.value, original._sum_segment.value)  # every node, bit for bit
    assert np.array_equal(restored._min_segment.value, original._min_segment.value)
    assert list(restored._free_nodes) == list(original._free_nodes)
    assert restored._free_nodes.maxlen == original._free_nodes.maxlen
    assert len(state["_sum_segment"]["leaves"]) == original.get_num_timesteps()
    # RLlib's layout pickles the whole trees (2 x 16,384 nodes each at this capacity) and node list.
    rllib_state = super(ColumnarPrioritizedEpisodeReplayBuffer, original).get_state()
    assert len(pickle.dumps(state)) < len(pickle.dumps(rllib_state)) / 3
    original.rng, restored.rng = np.random.default_rng(5), np.random.default_rng(5)
    drawn, redrawn = original.sample_transitions(num_items=64), restored.sample_transitions(num_items=64)
    assert all(np.array_equal(drawn[key], redrawn[key]) for key in drawn)


def test_the_free_node_list_round_trips_after_evictions_put_nodes_back_in_front():
    small = ColumnarPrioritizedEpisodeReplayBuffer(capacity=100, alpha=0.9)  # evicts old episodes
    episodes = list(random_chain_episodes(n=40, seed=1).episodes)  # 228 steps
    for start in range(0, 40, 5):
        small.add(episodes[start:start + 5])
    assert small._num_episodes_evicted > 0
    state = small.get_state()
    assert len(state["_free_nodes"]["head"]) > 0  # the evicted nodes, in front of the unused run
    restored = ColumnarPrioritizedEpisodeReplayBuffer(capacity=100, alpha=0.9)
    restored.set_state(state)
    assert list(restored._free_nodes) == list(small._free_nodes)
    assert np.array_equal(restored._sum_segment.value, small._sum_segment.value)
