"""The successor-features RLModule of PrefVeC: K task heads ψ_k(s, ·) ∈ R^{A×d} in one network.

All K heads exist from the start (RLlib syncs weights with ``strict=False``, so a head added later
would silently never reach the env runners) and are evaluated in one batched op: the weights of
each layer are stacked along a leading axis and applied with ``bmm``, so GPI over K heads costs
about one forward pass. With ``network="per_feature"`` (the published code's ``PrefVeC`` model,
``model_prefvec/model.py``) each task has d separate networks, one per reward feature, each with A
outputs: K·d stacked networks. With ``network="shared"`` each task has one with A·d outputs. Each
network is an MLP (``architecture="mlp"``, the paper's GridWorld and Merge model) or an
ego-attention network over vehicle rows (``architecture="ego_attention"``, its Intersection model);
both live in ``stacked_networks.py``.

The curriculum state lives in module buffers — active task, every task's preference, the target
preference and the exploration ε — so env runners, evaluation runners and checkpoints always
agree with the learner after a weight sync.
"""

from __future__ import annotations

from typing import Any, Dict, List, Sequence, Tuple

import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.utils import make_target_network
from ray.rllib.core.rl_module.apis import InferenceOnlyAPI, QNetAPI, TargetNetworkAPI
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.utils.annotations import override
from torch import nn

from rllib_prefvec.algorithm.mode_free_acting import ModeFreeActingTorchRLModule
from rllib_prefvec.algorithm.stacked_networks import StackedEgoAttention, StackedMLP
from rllib_prefvec.constants import PSI, PSI_TARGET_NEXT, QF_PREDS
from rllib_prefvec.gpi import gpi_actions

OUTPUT_ACTIVATIONS = ("sigmoid", "linear")
PSI_NETWORKS = ("per_feature", "shared")
PSI_ARCHITECTURES = ("mlp", "ego_attention")
# The published ego-attention network (rl-agents' EgoAttentionNetwork as the authors configured it).
EGO_ATTENTION_DEFAULTS = {"entity_features": 7, "embedding_sizes": [64, 64], "attention_heads": 2,
                          "output_hiddens": [64, 64], "presence_index": 0}


class SuccessorFeaturesTorchModule(ModeFreeActingTorchRLModule, TargetNetworkAPI, InferenceOnlyAPI, QNetAPI):
    """ψ-network of PrefVeC (paper §VI): networks per task, output (A, d), sigmoid or linear.

    ``model_config`` keys (PrefVeCConfig fills them):
        num_tasks: K, the number of heads.
        target_preference: w_T, length d.
        initial_preferences: preferences known up front (the static list, or task 1), rows of d.
        architecture: ``"mlp"`` (default) or ``"ego_attention"``.
        hiddens: the MLP's hidden layer sizes; paper ``[64, 32]``.
        ego_attention: the ego-attention network's sizes, over ``EGO_ATTENTION_DEFAULTS``
            (the published ones); the observation must hold whole rows of ``entity_features``.
        output_activation: ``"sigmoid"`` (paper; needs every discounted feature sum in [0, 1])
            or ``"linear"``.
        network: ``"per_feature"`` (one MLP per task and feature, the published code) or
            ``"shared"`` (one MLP per task with A·d outputs).
        initial_epsilon: exploration ε before the algorithm sets it; paper 0.5.
    """

    framework: str = "torch"

    @override(RLModule)
    def setup(self):
        config = self.model_config
        self.num_tasks = int(config["num_tasks"])
        target = torch.as_tensor(config["target_preference"], dtype=torch.float32)
        self.num_features = int(target.shape[0])
        self.num_actions = int(self.action_space.n)
        self.output_activation = config.get("output_activation", "sigmoid")
        if self.output_activation not in OUTPUT_ACTIVATIONS:
            raise ValueError(f"output_activation must be one of {OUTPUT_ACTIVATIONS}; got {self.output_activation!r}")
        self.network = config.get("network", "per_feature")
        if self.network not in PSI_NETWORKS:
            raise ValueError(f"network must be one of {PSI_NETWORKS}; got {self.network!r}")
        # Stacked networks per task: d of them with A outputs each, or one with A·d outputs.
        self.nets_per_task = self.num_features if self.network == "per_feature" else 1
        outputs = self.num_actions * self.num_features // self.nets_per_task
        self.psi_net = build_psi_networks(config, self.observation_space, self.num_tasks * self.nets_per_task, outputs)

        preferences = torch.zeros(self.num_tasks, self.num_features)
        known = torch.as_tensor(np.asarray(config["initial_preferences"], dtype=np.float32))
        preferences[: len(known)] = known
        self.register_buffer("active_task", torch.tensor(0, dtype=torch.int64))
        self.register_buffer("preferences", preferences)
        self.register_buffer("target_preference", target)
        self.register_buffer("epsilon", torch.tensor(float(config.get("initial_epsilon", 0.5))))
        self._acting_views: Dict[Tuple[int, int], Any] = {}  # see _acting_layers
        # With `train_through_leaf_rows` (set by PrefVeCTorchLearner, which knows where to find the
        # gradients), the training forward reads the active rows through autograd leaves of their
        # own, kept in `trained_rows`; otherwise through slices, for any learner.
        self.train_through_leaf_rows = False
        self.trained_rows: Dict[nn.Parameter, torch.Tensor] = {}

    # Successor features.
    def _psi_from(self, net: StackedMLP | StackedEgoAttention, obs: torch.Tensor, heads: slice | int, *,
                  reuse_views: bool = False, layers: Any = None,
                  sparse_input: bool = False) -> torch.Tensor:
        """ψ of the tasks ``heads`` (a slice: (K', B, A, d); one index: (B, A, d)).

        ``reuse_views`` (acting under ``no_grad`` only) takes the online layers from
        :meth:`_acting_layers` instead of slicing the parameters again; ``layers``, when given,
        are those heads' layers (``net`` only runs them); ``sparse_input``: see
        ``stacked_networks.apply_layers`` (the MLP only).
        """
        tasks = slice(heads, heads + 1) if isinstance(heads, int) else heads
        start, stop, _ = tasks.indices(self.num_tasks)
        n = self.nets_per_task
        rows = slice(start * n, stop * n)
        if layers is None:
            layers = self._acting_layers(rows) if reuse_views else net.layers(rows)
        out = net.run(layers, obs.reshape(obs.shape[0], -1).float(), sparse_input=sparse_input)  # (K'·n, B, out)
        batch = out.shape[1]
        if self.network == "per_feature":  # (K'·d, B, A) -> (K', B, A, d)
            out = out.reshape(stop - start, self.num_features, batch, self.num_actions).permute(0, 2, 3, 1)
        else:
            out = out.reshape(stop - start, batch, self.num_actions, self.num_features)
        out = torch.sigmoid(out) if self.output_activation == "sigmoid" else out
        return out[0] if isinstance(heads, int) else out

    def _acting_layers(self, rows: slice) -> Any:
        """The online layers of ``rows``, kept between acting calls while no parameter moves.

        At batch 1, slicing the stacked parameters again on every step doubled an exploring step
        measured alone (66 µs against 30 µs; docs/performance.md). The views follow in-place writes (weight syncs and
        optimizer steps copy into the parameters), so they are rebuilt only for other rows or
        when a parameter's storage is replaced (``to()``, loading with ``assign=True``).
        """
        key = tuple(parameter.data_ptr() for parameter in self.psi_net.parameters())
        cached = self._acting_views.get((rows.start, rows.stop))
        if cached is None or cached[0] != key:
            cached = (key, self.psi_net.layers(rows))
            self._acting_views[(rows.start, rows.stop)] = cached
        return cached[1]

    def psi(self, obs: torch.Tensor) -> torch.Tensor:
        """Online successor features of all K heads, shape (K, B, A, d)."""
        return self._psi_from(self.psi_net, obs, slice(None))

    def active_psi(self, obs: torch.Tensor) -> torch.Tensor:
        """Online successor features of the active head, shape (B, A, d)."""
        return self._psi_from(self.psi_net, obs, int(self.active_task))

    def task_parameters(self, task: int) -> List[torch.Tensor]:
        """Views of the online parameters that belong to ``task`` (its d MLPs, or its one MLP)."""
        n = self.nets_per_task
        return [parameter[task * n:(task + 1) * n] for parameter in self.psi_net.parameters()]

    def active_rows(self) -> slice:
        """Rows of every stacked parameter that belong to the active task (the only ones that train)."""
        task, n = int(self.active_task), self.nets_per_task
        return slice(task * n, (task + 1) * n)

    @torch.no_grad()
    def gpi_actions(self, obs: torch.Tensor, w: torch.Tensor | None = None) -> torch.Tensor:
        """GPI actions over heads 0..active under ``w`` (default ``w_T``; any w is GPE, Eq. 4).

        One observation at a time (an env runner acting) with few non-zero entries reads only
        their first-layer weight rows, so that the cost hardly grows with the number of heads.
        """
        heads = slice(0, int(self.active_task) + 1)
        psi = self._psi_from(self.psi_net, obs, heads, reuse_views=True, sparse_input=True)
        return gpi_actions(psi, self.target_preference if w is None else w)

    # RLlib forward passes. The module has no dropout or batch norm, so acting needs neither
    # TorchRLModule's switch to eval mode and back (ModeFreeActingTorchRLModule) nor an autograd graph.
    @override(RLModule)
    def _forward_inference(self, batch: Dict[str, Any], **kwargs) -> Dict[str, Any]:
        return {Columns.ACTIONS: self.gpi_actions(batch[Columns.OBS])}  # under no_grad

    @override(RLModule)
    @torch.no_grad()
    def _forward_exploration(self, batch: Dict[str, Any], t: int = 0, **kwargs) -> Dict[str, Any]:
        obs = batch[Columns.OBS]
        random = torch.randint(self.num_actions, obs.shape[:1], device=obs.device)
        explore = torch.rand(obs.shape[:1], device=obs.device) < self.epsilon
        if bool(explore.all()):
            # A step that explores needs no ψ (the published code computes it all the same).
            # The random draws are those of every step, in the same order, so the actions are too.
            return {Columns.ACTIONS: random}
        task = int(self.active_task)
        psi = self._psi_from(self.psi_net, obs, task, reuse_views=True)
        greedy = (psi @ self.preferences[task]).argmax(dim=-1)
        return {Columns.ACTIONS: torch.where(explore, random, greedy)}

    @override(RLModule)
    def _forward_train(self, batch: Dict[str, Any], **kwargs) -> Dict[str, Any]:
        if self.inference_only:
            raise RuntimeError("an inference-only SuccessorFeaturesTorchModule cannot be trained")
        task = int(self.active_task)
        layers = None
        if self.train_through_leaf_rows:
            # Backward then fills a gradient for 1/K of the weights, in `trained_rows` (which the
            # learner copies into the parameters' `.grad`), not a zero-filled one for all K heads.
            self.trained_rows = self.psi_net.leaf_rows(self.active_rows())
            layers = self.psi_net.layers_of(self.trained_rows)
        out = {PSI: self._psi_from(self.psi_net, batch[Columns.OBS], task, layers=layers)}
        with torch.no_grad():
            out[PSI_TARGET_NEXT] = self.forward_target({Columns.OBS: batch[Columns.NEXT_OBS]})[PSI]
        return out

    @override(QNetAPI)
    def compute_q_values(self, batch: Dict[str, Any]) -> Dict[str, Any]:
        """Q of the active task, ``ψ_active(s, ·)·w_active``, shape (B, A)."""
        task = int(self.active_task)
        return {QF_PREDS: self.active_psi(batch[Columns.OBS]) @ self.preferences[task]}

    # Target network and inference-only copies.
    @override(TargetNetworkAPI)
    def make_target_networks(self) -> None:
        self._target_psi_net = make_target_network(self.psi_net)

    @override(TargetNetworkAPI)
    def get_target_network_pairs(self) -> List[Tuple[nn.Module, nn.Module]]:
        return [(self.psi_net, self._target_psi_net)]

    @override(TargetNetworkAPI)
    def forward_target(self, batch: Dict[str, Any]) -> Dict[str, Any]:
        """ψ of the active task's target network at ``batch[OBS]``, shape (B, A, d)."""
        return {PSI: self._psi_from(self._target_psi_net, batch[Columns.OBS], int(self.active_task))}

    @override(InferenceOnlyAPI)
    def get_non_inference_attributes(self) -> List[str]:
        return ["_target_psi_net"]

    # Curriculum state, changed only by the learner (then synced to the env runners).
    @torch.no_grad()
    def start_task(self, task: int, preference: Sequence[float]) -> None:
        """Make ``task`` active with ``preference``, initialised from the previous head (online and target)."""
        if not 0 < task < self.num_tasks:
            raise ValueError(f"task must be in [1, {self.num_tasks - 1}]; got {task}")
        previous, n = int(self.active_task), self.nets_per_task
        for offset in range(n):
            self.psi_net.copy_head(previous * n + offset, task * n + offset)
            self._target_psi_net.copy_head(previous * n + offset, task * n + offset)
        self.preferences[task] = torch.as_tensor(np.asarray(preference, dtype=np.float32))
        self.active_task.fill_(task)

    @torch.no_grad()
    def set_epsilon(self, epsilon: float) -> None:
        """Exploration ε used by ``forward_exploration``."""
        self.epsilon.fill_(float(epsilon))


def build_psi_networks(config: Dict[str, Any], observation_space, num_networks: int,
                       outputs: int) -> StackedMLP | StackedEgoAttention:
    """The stacked ψ networks ``config["architecture"]`` names, ``num_networks`` of them, ``outputs`` each."""
    architecture = config.get("architecture", "mlp")
    obs_size = int(np.prod(observation_space.shape))
    if architecture == "mlp":
        return StackedMLP(num_networks, [obs_size, *config.get("hiddens", [64, 32]), outputs])
    if architecture == "ego_attention":
        settings = {**EGO_ATTENTION_DEFAULTS, **(config.get("ego_attention") or {})}
        features = int(settings.pop("entity_features"))
        if obs_size % features or obs_size // features < 2:
            raise ValueError(f"ego_attention needs observations of whole rows of {features} features, the ego "
                             f"and at least one other; got {obs_size} values")
        return StackedEgoAttention(num_networks, obs_size // features, features, outputs, **settings)
    raise ValueError(f"architecture must be one of {PSI_ARCHITECTURES}; got {architecture!r}")
