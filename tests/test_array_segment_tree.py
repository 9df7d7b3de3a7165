"""The numpy segment trees against RLlib's own, and the prioritized draw against its definition."""

import numpy as np
import pytest
from ray.rllib.execution.segment_tree import MinSegmentTree, SumSegmentTree
from scipy.stats import chisquare

from rllib_prefvec.algorithm.array_segment_tree import ArrayMinSegmentTree, ArraySumSegmentTree
from rllib_prefvec.algorithm.columnar_replay_buffer import ColumnarPrioritizedEpisodeReplayBuffer
from tests.episodes import random_chain_episodes

CAPACITY = 64


def filled_trees(rng):
    """RLlib's trees and ours after the same scalar assignments of float64 values."""
    rllib_sum, rllib_min = SumSegmentTree(CAPACITY), MinSegmentTree(CAPACITY)
    array_sum, array_min = ArraySumSegmentTree(CAPACITY), ArrayMinSegmentTree(CAPACITY)
    for idx, value in zip(rng.integers(CAPACITY, size=200).tolist(), rng.exponential(size=200).tolist()):
        for tree in (rllib_sum, rllib_min, array_sum, array_min):
            tree[idx] = value
    return rllib_sum, rllib_min, array_sum, array_min


def test_scalar_assignments_build_exactly_rllibs_trees():
    rllib_sum, rllib_min, array_sum, array_min = filled_trees(np.random.default_rng(0))
    assert np.array_equal(array_sum.value, np.array(rllib_sum.value))
    assert np.array_equal(array_min.value, np.array(rllib_min.value))
    assert array_sum.sum() == rllib_sum.sum() and array_min.min() == rllib_min.min()
    assert array_sum.sum(3, 17) == rllib_sum.sum(3, 17)  # partial ranges use RLlib's reduce


def assert_batched_update_is_rllibs_assignments(rng, indices):
    """``set_leaves(indices, values)`` leaves both trees exactly as RLlib's one-by-one assignments do."""
    rllib_sum, rllib_min, array_sum, array_min = filled_trees(rng)
    values = rng.exponential(size=len(indices))
    for idx, value in zip(indices.tolist(), values.tolist()):
        rllib_sum[idx] = value
        rllib_min[idx] = value
    array_sum.set_leaves(indices, values)
    array_min.set_leaves(indices, values)
    assert np.array_equal(array_sum.value, np.array(rllib_sum.value))
    assert np.array_equal(array_min.value, np.array(rllib_min.value))


def test_a_batched_update_equals_one_assignment_after_the_other_with_repeats():
    # 5 and 9 repeat: the last value must win.
    assert_batched_update_is_rllibs_assignments(np.random.default_rng(1), np.array([5, 9, 5, 40, 9, 9, 63, 0]))


@pytest.mark.parametrize("count", [1, 3, 16, 40, 300])  # near the root, few or most nodes of a level change
def test_batched_updates_of_any_size_equal_rllibs_assignments(count):
    rng = np.random.default_rng(count)
    assert_batched_update_is_rllibs_assignments(rng, rng.integers(CAPACITY, size=count))


def test_a_run_of_new_neighbouring_leaves_equals_rllibs_assignments():
    # What `add` writes: consecutive tree indices, whose paths merge into one after a few levels
    # (leaves 40..43 of 64: 2 parents, then 1, whose path to the root is walked node by node).
    assert_batched_update_is_rllibs_assignments(np.random.default_rng(4), np.arange(40, 44))


def test_a_batched_prefix_sum_search_finds_what_rllibs_scalar_search_finds():
    rllib_sum, _, array_sum, _ = filled_trees(np.random.default_rng(2))
    total = rllib_sum.sum()
    # Also ties: a prefix sum equal to the left subtree's sum goes right, at the root and below it.
    ties = [rllib_sum.value[2], rllib_sum.value[4], rllib_sum.value[2] + rllib_sum.value[6]]
    prefixsums = np.concatenate([np.random.default_rng(3).random(500) * total, [0.0, total, total + 1e-6], ties])
    expected = [rllib_sum.find_prefixsum_idx(float(p)) for p in prefixsums]
    assert array_sum.find_prefixsum_idxs(prefixsums).tolist() == expected
    assert array_sum.find_prefixsum_idx(float(prefixsums[7])) == expected[7]


def test_prioritized_draws_follow_priority_to_the_alpha_and_importance_weights_are_exact():
    alpha, beta = 0.9, 0.6
    buffer = ColumnarPrioritizedEpisodeReplayBuffer(capacity=1000, alpha=alpha)
    buffer.rng = np.random.default_rng(11)
    buffer.add(list(random_chain_episodes(n=30, seed=4).episodes))
    n = buffer.get_num_timesteps()
    used = np.array(sorted(buffer._tree_idx_to_sample_idx))
    priorities = np.linspace(0.05, 3.0, len(used))  # a fixed priority per stored transition
    buffer._last_sampled_indices = used.tolist()
    buffer.update_priorities(priorities)

    draws = buffer.sample_transitions(num_items=40_000, beta=beta)
    chosen = np.array(buffer._last_sampled_indices)
    p = priorities**alpha / (priorities**alpha).sum()
    counts = np.array([(chosen == idx).sum() for idx in used])
    assert counts.sum() == 40_000
    assert chisquare(counts, 40_000 * p).pvalue > 1e-3
    # (N·P(i))^-β over the largest possible one, (N·min P)^-β.
    expected = (n * p) ** -beta / (n * p.min()) ** -beta
    np.testing.assert_allclose(draws["weights"], expected[np.searchsorted(used, chosen)], rtol=1e-6)
    assert buffer._max_priority == pytest.approx(3.0)
