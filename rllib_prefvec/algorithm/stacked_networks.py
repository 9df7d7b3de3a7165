"""Many networks of one shape evaluated as one: the ψ networks of every (task, feature).

Every parameter has a leading axis of size ``num_heads``; row ``h`` of every parameter is network
``h``. A forward over a slice of rows is a handful of batched matrix products, so GPI over K
tasks costs about one forward pass, and the learner trains a task by touching its rows alone.

- :class:`StackedMLP`: the paper's MLP (64-32 ReLU) per network.
- :class:`StackedEgoAttention`: rl-agents' ``EgoAttentionNetwork`` per network, the model the
  paper's Intersection runs used (§VII-A: the DQN of [39]; the authors build one per task and
  feature, ``model_prefvec/model.py``, class ``PrefVeC``). Written from its description:
  separate ego and other-vehicle embeddings (Linear + ReLU per layer), the ego row queries every
  vehicle row (itself included) with multi-head scaled dot-product attention, absent vehicles
  (presence < 0.5) masked, ``(combine(attended) + ego) / 2``, then an output MLP.

Pure torch: no Ray import.
"""

from __future__ import annotations

import math
from typing import Dict, List, Sequence, Tuple

import torch
from torch import nn

# Largest share of non-zero inputs for which the MLP's first layer reads only their weight rows.
SPARSE_INPUT_MAX_DENSITY = 0.25
# What masked attention scores become (rl-agents' value): exp() of it is exactly 0 in float32.
MASKED_SCORE = -1e9


def _uniform(num_heads: int, fan_in: int, *shape: int) -> nn.Parameter:
    """nn.Linear's default initialisation, drawn independently for every network."""
    bound = 1.0 / math.sqrt(fan_in)
    return nn.Parameter(torch.empty(num_heads, *shape).uniform_(-bound, bound))


class StackedHeads(nn.Module):
    """What every stacked network shares: rows of its parameters as leaves, and copying a row."""

    num_heads: int

    def leaf_rows(self, heads: slice) -> Dict[nn.Parameter, torch.Tensor]:
        """Rows ``heads`` of every parameter as autograd leaves of their own, sharing its storage.

        A forward through these instead of through :meth:`layers` leaves the parameters out of the
        graph: backward fills a gradient for the rows alone, where slicing a parameter would make
        it build a zero-filled gradient of the parameter's full size.
        """
        return {parameter: parameter[heads].detach().requires_grad_() for parameter in self.parameters()}

    @torch.no_grad()
    def copy_head(self, source: int, destination: int) -> None:
        """Overwrite network ``destination`` with network ``source``."""
        for parameter in self.parameters():
            parameter[destination].copy_(parameter[source])


def apply_layers(layers: Sequence[Tuple[torch.Tensor, torch.Tensor]], x: torch.Tensor, *,
                 sparse_input: bool = False) -> torch.Tensor:
    """Stacked MLP layers (``(bias (H, 1, out), weight (H, in, out))``, ReLU between) on ``x``: (H, B, out).

    ``x`` is (B, in), the same input for every network, or (H, B, in), one input per network.
    ``sparse_input``: for one observation (B = 1) with at most ``SPARSE_INPUT_MAX_DENSITY`` of its
    entries non-zero, the first layer multiplies only those entries with their weight rows. It is
    the same sum without its zero terms (GridWorld's planes: 11 non-zero of 300), so it can differ
    from the dense product in the last bit; over many heads the dense product reads over a MiB
    of weights (about half of an L2 cache) mostly to multiply them by zero.
    """
    (bias, weight), rest = layers[0], layers[1:]
    if x.dim() == 2:
        if sparse_input and x.shape[0] == 1:
            nonzero = x[0].nonzero().squeeze(1)
            if nonzero.numel() <= SPARSE_INPUT_MAX_DENSITY * x.shape[1]:
                x, weight = x[:, nonzero], weight.index_select(1, nonzero)
        x = x.unsqueeze(0).expand(weight.shape[0], *x.shape)
    hidden = torch.baddbmm(bias, x, weight)
    for bias, weight in rest:
        hidden = torch.baddbmm(bias, torch.relu(hidden), weight)
    return hidden


class StackedMLP(StackedHeads):
    """``num_heads`` MLPs of identical shape (ReLU between layers, none after the last).

    Args:
        num_heads: number of independent MLPs.
        layer_sizes: input size, hidden sizes and output size, e.g. ``[300, 64, 32, 10]``.
    """

    def __init__(self, num_heads: int, layer_sizes: Sequence[int]):
        super().__init__()
        self.num_heads = num_heads
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(layer_sizes[:-1], layer_sizes[1:]):
            self.weights.append(_uniform(num_heads, fan_in, fan_in, fan_out))
            self.biases.append(_uniform(num_heads, fan_in, fan_out))

    def forward(self, x: torch.Tensor, heads: slice | int = slice(None)) -> torch.Tensor:
        """Outputs of the selected heads: (H, B, out) for a slice, (B, out) for one head index."""
        if isinstance(heads, int):
            return self.forward(x, slice(heads, heads + 1))[0]
        return self.run(self.layers(heads), x)

    def layers(self, heads: slice) -> List[Tuple[torch.Tensor, torch.Tensor]]:
        """(bias (H, 1, out), weight (H, in, out)) per layer of the heads ``heads``: views of the parameters."""
        return [(bias[heads].unsqueeze(1), weight[heads]) for weight, bias in zip(self.weights, self.biases)]

    def layers_of(self, tensors: Dict[nn.Parameter, torch.Tensor]) -> List[Tuple[torch.Tensor, torch.Tensor]]:
        """:meth:`layers` built from ``tensors`` (e.g. :meth:`leaf_rows`) in place of the parameters."""
        return [(tensors[bias].unsqueeze(1), tensors[weight]) for weight, bias in zip(self.weights, self.biases)]

    @staticmethod
    def run(layers, x: torch.Tensor, *, sparse_input: bool = False) -> torch.Tensor:
        """The networks of ``layers`` (from :meth:`layers`) on flat inputs ``x`` (B, in): (H, B, out)."""
        return apply_layers(layers, x, sparse_input=sparse_input)


class StackedEgoAttention(StackedHeads):
    """``num_heads`` ego-attention networks of identical shape (rl-agents' ``EgoAttentionNetwork``).

    The input is a flat observation of ``num_entities`` rows of ``entity_features`` each, the ego
    vehicle first (highway-env's Kinematics observation; only the other rows are shuffled).

    Args:
        num_heads: number of independent networks.
        num_entities: rows per observation (ego + other vehicles); highway-env's ``vehicles_count``.
        entity_features: features per row; the paper's 7 (presence, x, y, vx, vy, cos_h, sin_h).
        outputs: outputs of each network.
        embedding_sizes: the ego and the other-vehicle embedding MLPs' layers (ReLU after each).
            Published: [64, 64].
        attention_heads: attention heads; the last embedding size must divide by it. Published: 2.
        output_hiddens: hidden layers of the output MLP (ReLU after each, linear output).
            Published: [64, 64].
        presence_index: the column of the presence feature (rows with presence < 0.5 are masked).
    """

    def __init__(self, num_heads: int, num_entities: int, entity_features: int, outputs: int, *,
                 embedding_sizes: Sequence[int] = (64, 64), attention_heads: int = 2,
                 output_hiddens: Sequence[int] = (64, 64), presence_index: int = 0):
        super().__init__()
        feature_size = int(embedding_sizes[-1])
        if feature_size % attention_heads:
            raise ValueError(f"the embedding size {feature_size} must divide by attention_heads={attention_heads}")
        if not 0 <= presence_index < entity_features:
            raise ValueError(f"presence_index {presence_index} is not a column of {entity_features} features")
        self.num_heads, self.num_entities, self.entity_features = num_heads, num_entities, entity_features
        self.attention_heads, self.presence_index = attention_heads, presence_index
        self.ego_embedding = StackedMLP(num_heads, [entity_features, *embedding_sizes])
        self.others_embedding = StackedMLP(num_heads, [entity_features, *embedding_sizes])
        # Query (ego), key and value (all rows) and the combination of the heads: no biases.
        self.query = _uniform(num_heads, feature_size, feature_size, feature_size)
        self.key = _uniform(num_heads, feature_size, feature_size, feature_size)
        self.value = _uniform(num_heads, feature_size, feature_size, feature_size)
        self.combine = _uniform(num_heads, feature_size, feature_size, feature_size)
        self.output_mlp = StackedMLP(num_heads, [feature_size, *output_hiddens, outputs])

    def layers(self, heads: slice) -> Dict[str, object]:
        """Views of the parameters of the networks ``heads``, by part."""
        return {"ego": self.ego_embedding.layers(heads), "others": self.others_embedding.layers(heads),
                "query": self.query[heads], "key": self.key[heads], "value": self.value[heads],
                "combine": self.combine[heads], "output": self.output_mlp.layers(heads)}

    def layers_of(self, tensors: Dict[nn.Parameter, torch.Tensor]) -> Dict[str, object]:
        """:meth:`layers` built from ``tensors`` (e.g. :meth:`leaf_rows`) in place of the parameters."""
        return {"ego": self.ego_embedding.layers_of(tensors), "others": self.others_embedding.layers_of(tensors),
                "query": tensors[self.query], "key": tensors[self.key], "value": tensors[self.value],
                "combine": tensors[self.combine], "output": self.output_mlp.layers_of(tensors)}

    def forward(self, x: torch.Tensor, heads: slice | int = slice(None)) -> torch.Tensor:
        """Outputs of the selected networks: (H, B, out) for a slice, (B, out) for one index."""
        if isinstance(heads, int):
            return self.forward(x, slice(heads, heads + 1))[0]
        return self.run(self.layers(heads), x)

    def run(self, layers: Dict[str, object], x: torch.Tensor, *, sparse_input: bool = False) -> torch.Tensor:
        """The networks of ``layers`` on flat observations ``x`` (B, N·F): (H, B, out).

        The keys and values of every row are never formed: a score is ``query · (row K)``, computed
        as ``(query Kᵀ) · row``, and the attended value ``Σ p_row (row V)`` as ``(Σ p_row row) V``.
        The same sums in another order (equal up to float rounding), without the two (N·E × E)
        products per network (a module update 21.6 → 17.4 ms, docs/performance.md). ``sparse_input``
        is accepted for the MLP's signature and ignored.
        """
        batch, rows = x.shape[0], self.num_entities
        entities = x.reshape(batch, rows, self.entity_features)
        absent = entities[:, :, self.presence_index] < 0.5  # (B, N)
        # rl-agents' embedding MLPs end in a ReLU too (they have no separate output layer).
        ego = torch.relu(apply_layers(layers["ego"], entities[:, 0]))  # (H, B, E)
        num_nets, size = ego.shape[0], ego.shape[-1]
        heads, per_head = self.attention_heads, size // self.attention_heads
        # Only present vehicles are embedded (about half of Intersection's rows): an absent row's
        # score is masked, so its softmax weight is exactly 0 and what it holds cannot matter.
        others_in = entities[:, 1:].reshape(batch * (rows - 1), -1)
        present = (~absent[:, 1:]).reshape(-1).nonzero().squeeze(1)
        embedded = torch.relu(apply_layers(layers["others"], others_in.index_select(0, present)))  # (H, P, E)
        others = embedded.new_zeros(num_nets, batch * (rows - 1), size).index_copy(1, present, embedded)
        all_rows = torch.cat([ego.unsqueeze(2), others.reshape(num_nets, batch, rows - 1, size)], dim=2)
        query = torch.bmm(ego, layers["query"]).reshape(num_nets, batch, heads, per_head)
        key = layers["key"].reshape(num_nets, size, heads, per_head)
        query_in_rows = torch.einsum("hbgc,hegc->hbge", query, key)  # (H, B, G, E)
        scores = torch.matmul(query_in_rows, all_rows.transpose(-1, -2)) / math.sqrt(per_head)  # (H, B, G, N)
        scores = scores.masked_fill(absent[None, :, None, :], MASKED_SCORE)
        pooled = torch.matmul(torch.softmax(scores, dim=-1), all_rows)  # (H, B, G, E)
        value = layers["value"].reshape(num_nets, size, heads, per_head)
        attended = torch.einsum("hbge,hegc->hbgc", pooled, value).reshape(num_nets, batch, size)
        combined = (torch.bmm(attended, layers["combine"]) + ego) / 2
        return apply_layers(layers["output"], combined)
