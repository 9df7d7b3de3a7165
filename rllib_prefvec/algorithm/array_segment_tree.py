"""RLlib's sum and min segment trees with numpy storage and batched draws and updates.

RLlib's trees (``ray.rllib.execution.segment_tree``) keep their nodes in a Python list and walk
one path per call: a learner call of 10 minibatches of 128 costs 1,280 prefix-sum descents and
2 × 1,280 leaf-to-root updates in Python, about 40 % of a real GridWorld run's time. These
subclasses store the same array (``value``, root at 1, leaves from ``capacity``) as float64 numpy
and add ``find_prefixsum_idxs`` and ``set_leaves``, which take the scalar methods' steps for a
whole batch, level by level (a test checks them against the scalar ones). The scalar API stays
for RLlib's own code paths (``add``, ``sample``). RLlib's list holds whatever type arrives
(float32 priorities make it compute in float32); these always compute in float64.

torchrl's and cpprb's compiled trees would be faster still, but neither is on the project's
package index.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from ray.rllib.execution.segment_tree import MinSegmentTree, SumSegmentTree


class _ArrayStorage:
    """The numpy storage and the batched leaf update shared by both trees."""

    capacity: int
    neutral_element: float
    _combine: Any  # numpy ufunc equal to the tree's ``operation`` on floats

    def __init__(self, capacity: int):
        super().__init__(capacity)  # RLlib's tree: capacity, operation, neutral element
        self.value = np.full(2 * self.capacity, self.neutral_element, dtype=np.float64)

    def __setitem__(self, idx: int, val: float) -> None:
        # One leaf (RLlib's `add` sets each new transition's): walk its path, as RLlib's list does.
        assert 0 <= idx < self.capacity, f"idx={idx} capacity={self.capacity}"
        value, node = self.value, idx + self.capacity
        value[node] = val
        node >>= 1
        while node >= 1:
            value[node] = self.operation(value[2 * node], value[2 * node + 1])
            node >>= 1

    def __getitem__(self, idx: int) -> float:
        assert 0 <= idx < self.capacity
        return float(self.value[idx + self.capacity])

    def set_leaves(self, indices: np.ndarray, values: np.ndarray) -> None:
        """``tree[i] = v`` for every pair, in order (a repeated index keeps its last value)."""
        indices = np.asarray(indices, dtype=np.int64)
        # The last occurrence of each index wins, as with one assignment after the other.
        last = len(indices) - 1 - np.unique(indices[::-1], return_index=True)[1]
        nodes = indices[last] + self.capacity  # sorted, as np.unique returns them
        self.value[nodes] = np.asarray(values, dtype=np.float64)[last]
        level = self.capacity  # first node of the depth `nodes` are at: every leaf is at the same depth
        while level > 1:
            if len(nodes) == 1:
                # One path left to the root (a few neighbouring new leaves soon share one parent):
                # node by node, with the same combination: ~0.7 µs a level against ~4.5 for the arrays.
                value, combine, node = self.value, self._combine, int(nodes[0]) >> 1
                while node >= 1:
                    value[node] = combine(value[2 * node], value[2 * node + 1])
                    node >>= 1
                return
            if level <= 4 * len(nodes):
                # Near the root most nodes of a level change: recomputing the whole level is cheaper
                # than finding them, and gives the same values (each node is its children's combination).
                self.value[level // 2:level] = self._combine(self.value[level:2 * level:2],
                                                             self.value[level + 1:2 * level:2])
            else:
                nodes = nodes >> 1  # still sorted, so equal parents are neighbours
                nodes = nodes[np.concatenate(([True], nodes[1:] != nodes[:-1]))]
                self.value[nodes] = self._combine(self.value[2 * nodes], self.value[2 * nodes + 1])
            level >>= 1

    def get_state(self) -> np.ndarray:
        return self.value

    def set_state(self, state) -> None:
        assert len(state) == self.capacity * 2
        self.value = np.array(state, dtype=np.float64)


class ArraySumSegmentTree(_ArrayStorage, SumSegmentTree):
    """``SumSegmentTree`` in numpy, with ``find_prefixsum_idxs`` for a batch of draws."""

    _combine = np.add

    def sum(self, start: int = 0, end: Optional[int] = None) -> float:
        if start == 0 and end is None:
            return float(self.value[1])  # what reduce() returns for the whole range: 0.0 + root
        return super().sum(start, end)

    def find_prefixsum_idx(self, prefixsum: float) -> int:
        assert 0 <= prefixsum <= self.sum() + 1e-5
        return int(self.find_prefixsum_idxs(np.array([prefixsum]))[0])

    def find_prefixsum_idxs(self, prefixsums: np.ndarray) -> np.ndarray:
        """``find_prefixsum_idx`` of every element, with the same clipping and float steps."""
        total = self.value[1]
        remaining = np.where(prefixsums >= total, total - 1e-5, np.asarray(prefixsums, dtype=np.float64))
        idx = np.ones(len(remaining), dtype=np.int64)
        for _ in range(int(np.log2(self.capacity))):  # every leaf is at the same depth
            idx <<= 1  # the left child
            left = self.value[idx]
            go_right = ~(left > remaining)  # RLlib's test, negated: a NaN goes right as there
            np.subtract(remaining, left, out=remaining, where=go_right)
            idx += go_right
        return idx - self.capacity


class ArrayMinSegmentTree(_ArrayStorage, MinSegmentTree):
    """``MinSegmentTree`` in numpy."""

    _combine = np.minimum

    def min(self, start: int = 0, end: Optional[int] = None) -> float:
        if start == 0 and end is None:
            return float(self.value[1])  # what reduce() returns for the whole range: min(inf, root)
        return super().min(start, end)
