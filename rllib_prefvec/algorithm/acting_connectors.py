"""RLlib's default acting pipelines for PrefVeC's and DQN's case, one connector piece each.

RLlib's default env-to-module pipeline (five pieces) and module-to-env pipeline (six) serve every
case: multi-agent, recurrent modules, continuous actions, nested observation spaces. For a
single-agent module that outputs its actions itself (PrefVeC's ``SuccessorFeaturesTorchModule``
and RLlib's DQN module, ε-greedy included) on the CPU, with a Box observation and Discrete actions
(every env here), they come down to two steps, which these pieces do directly:

- env to module: stack each episode's latest observation into one float32 tensor;
- module to env: turn the module's output tensors into numpy, int64 as int32 and float64 as
  float32, as RLlib's ``TensorToNumpy`` does (so the episodes store the same int32 actions).

On Merge the eleven stock pieces took ~170 µs of a ~760 µs sampled step (docs/performance.md).
``ResumableEnvRunner`` uses these pieces only when its pipelines hold exactly RLlib's default
pieces and :func:`acting_pipelines_apply` holds; a user's own connectors keep the stock pipeline.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional

import gymnasium as gym
import numpy as np
import torch
from ray.rllib.connectors.common import (
    AddObservationsFromEpisodesToBatch,
    AddStatesFromEpisodesToBatch,
    AddTimeDimToBatchAndZeroPad,
    BatchIndividualItems,
    NumpyToTensor,
    TensorToNumpy,
)
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.connectors.module_to_env import (
    GetActions,
    ListifyDataForVectorEnv,
    NormalizeAndClipActions,
    RemoveSingleTsTimeRankFromBatch,
    UnBatchToIndividualItems,
)
from ray.rllib.algorithms.dqn.torch.default_dqn_torch_rl_module import DefaultDQNTorchRLModule
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.utils.annotations import override
from ray.rllib.utils.typing import EpisodeType

from rllib_prefvec.algorithm.successor_features_module import SuccessorFeaturesTorchModule

# RLlib 2.61's default pieces of a single-agent env runner, in order.
DEFAULT_ENV_TO_MODULE_PIECES = (AddObservationsFromEpisodesToBatch, AddTimeDimToBatchAndZeroPad,
                                AddStatesFromEpisodesToBatch, BatchIndividualItems, NumpyToTensor)
DEFAULT_MODULE_TO_ENV_PIECES = (GetActions, TensorToNumpy, UnBatchToIndividualItems,
                                RemoveSingleTsTimeRankFromBatch, NormalizeAndClipActions, ListifyDataForVectorEnv)
# Modules whose exploration and inference outputs hold the actions, so RLlib's GetActions has
# nothing to sample (PPO's and SAC's output distribution inputs instead and keep the stock pieces).
MODULES_THAT_OUTPUT_ACTIONS = (SuccessorFeaturesTorchModule, DefaultDQNTorchRLModule)


def acting_pipelines_apply(observation_space: gym.Space, action_space: gym.Space, module: RLModule,
                           env_to_module_pieces: List[ConnectorV2], module_to_env_pieces: List[ConnectorV2]) -> bool:
    """Whether the two pieces below do exactly what the given stock pipelines would.

    Args:
        observation_space: one env's observation space.
        action_space: one env's action space.
        module: the env runner's RLModule.
        env_to_module_pieces: the runner's env-to-module connector pieces.
        module_to_env_pieces: the runner's module-to-env connector pieces.
    """
    numpy_to_tensor = env_to_module_pieces[-1] if env_to_module_pieces else None
    return (
        tuple(map(type, env_to_module_pieces)) == DEFAULT_ENV_TO_MODULE_PIECES
        and tuple(map(type, module_to_env_pieces)) == DEFAULT_MODULE_TO_ENV_PIECES
        and isinstance(observation_space, gym.spaces.Box)
        and isinstance(action_space, gym.spaces.Discrete)
        and isinstance(module, MODULES_THAT_OUTPUT_ACTIONS)
        and not module.is_stateful()
        and numpy_to_tensor._device in (None, "cpu", torch.device("cpu"))  # RLlib keeps the device private
    )


class LatestObservationsToTensor(ConnectorV2):
    """The module's batch: every episode's latest observation, stacked into one tensor."""

    @override(ConnectorV2)
    def __call__(self, *, rl_module: RLModule, batch: Dict[str, Any], episodes: List[EpisodeType],
                 explore: Optional[bool] = None, shared_data: Optional[dict] = None, **kwargs) -> Any:
        observations = torch.from_numpy(np.stack([episode.get_observations(-1) for episode in episodes]))
        batch[Columns.OBS] = observations.float() if observations.dtype == torch.float64 else observations
        return batch


def _to_numpy(tensor: torch.Tensor) -> np.ndarray:
    array = tensor.numpy()
    if np.issubdtype(array.dtype, np.floating):
        return array.astype(np.float32)
    if np.issubdtype(array.dtype, np.integer):
        return array.astype(np.int32)
    return array


class ModuleOutputsToNumpy(ConnectorV2):
    """The module's outputs as numpy arrays of batch length, ready for the vector env and episodes."""

    @override(ConnectorV2)
    def __call__(self, *, rl_module: RLModule, batch: Dict[str, Any], episodes: List[EpisodeType],
                 explore: Optional[bool] = None, shared_data: Optional[dict] = None, **kwargs) -> Any:
        return {column: _to_numpy(value) for column, value in batch.items()}
