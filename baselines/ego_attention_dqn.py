"""RLlib's DQN module with rl-agents' ego-attention Q-network: the paper's Intersection DQN ([39]).

The paper aligned PrefVeC's Intersection networks with this DQN's (§VII-A), so the DQN baseline
gets the same network PrefVeC's ψ heads use, one of them with A outputs: ``StackedEgoAttention``
with a single network. Everything else is the harness's ``DQNTorchModule`` (RLlib's as it is)
(exploration, double-Q targets, target network, inference-only copies); only its encoder is the
attention network and its Q head is the identity, since the network ends in its own output layer.
"""

from __future__ import annotations

from typing import Any, Dict

import numpy as np
from ray.rllib.core.columns import Columns
from ray.rllib.core.models.base import ENCODER_OUT
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.utils.annotations import override
from torch import nn

from baselines.dqn_module import DQNTorchModule
from rllib_prefvec.algorithm.successor_features_module import EGO_ATTENTION_DEFAULTS
from rllib_prefvec.algorithm.stacked_networks import StackedEgoAttention

# model_config key of the attention sizes (overrides of EGO_ATTENTION_DEFAULTS).
EGO_ATTENTION_KEY = "ego_attention"


class EgoAttentionQEncoder(nn.Module):
    """One ego-attention network from flat vehicle-list observations to Q-values, as an RLlib encoder."""

    def __init__(self, obs_size: int, num_actions: int, settings: Dict[str, Any]):
        super().__init__()
        settings = {**EGO_ATTENTION_DEFAULTS, **settings}
        features = int(settings.pop("entity_features"))
        if obs_size % features or obs_size // features < 2:
            raise ValueError(f"ego_attention needs observations of whole rows of {features} features, the ego "
                             f"and at least one other; got {obs_size} values")
        self.network = StackedEgoAttention(1, obs_size // features, features, num_actions, **settings)

    def forward(self, batch: Dict[str, Any]) -> Dict[str, Any]:
        obs = batch[Columns.OBS]
        return {ENCODER_OUT: self.network(obs.reshape(obs.shape[0], -1).float(), heads=0)}


class EgoAttentionDQNTorchModule(DQNTorchModule):
    """DQN whose Q-network is rl-agents' ``EgoAttentionNetwork`` (the published sizes by default).

    ``model_config[EGO_ATTENTION_KEY]`` overrides the sizes of ``EGO_ATTENTION_DEFAULTS``. Dueling
    and distributional heads need an encoder that stops before the output layer: not supported.
    """

    @override(RLModule)
    def setup(self):
        if self.model_config.get("dueling") or self.model_config.get("num_atoms", 1) > 1:
            raise ValueError("the ego-attention DQN module supports neither dueling nor num_atoms > 1")
        super().setup()  # RLlib's encoder and head, replaced below before any target copy exists
        self.encoder = EgoAttentionQEncoder(int(np.prod(self.observation_space.shape)), int(self.action_space.n),
                                            dict(self.model_config.get(EGO_ATTENTION_KEY) or {}))
        self.af = nn.Identity()
