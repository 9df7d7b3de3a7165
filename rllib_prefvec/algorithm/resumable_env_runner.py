"""An env runner whose checkpoint also holds where sampling stands, so a resumed run continues exactly.

RLlib's ``SingleAgentEnvRunner`` checkpoints its module, connectors and step count, not the env
itself: a restored runner resets its env with the initial seed and starts new episodes, and the
torch generator behind ε-greedy exploration starts again. The run then learns from different
transitions than an uninterrupted one. This runner adds one more checkpoint component,
``SAMPLING_STATE``: the vectorised env (pickled, with its RNG and the episode in progress), the
episode chunks RLlib carries between ``sample()`` calls, and the torch RNG state of its process.

An env that cannot be pickled (Merge: libsumo holds a running SUMO) is left out with a warning;
such a run resumes with fresh episodes.

It also runs its env-to-module and module-to-env pipelines without their per-step telemetry
(a timer per connector piece, and episode-length sums): on Merge that bookkeeping was ~16 % of a
sampled step (docs/performance.md). The runner's own timers (env step, module forward, sample) stay.
Where RLlib's default pieces would do nothing but stack observations and convert actions (see
``acting_connectors``), the pipelines hold one piece each that does just that.
"""

from __future__ import annotations

import copy
import dataclasses
import io
import logging
import pickle
import types
from typing import Any, Collection, Optional, Union

import torch
from gymnasium.envs.registration import EnvSpec
from ray.rllib.connectors.env_to_module import EnvToModulePipeline
from ray.rllib.connectors.module_to_env import ModuleToEnvPipeline
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.utils.annotations import override
from ray.rllib.utils.typing import StateDict
from ray.util.debug import log_once

from rllib_prefvec.algorithm.acting_connectors import (
    LatestObservationsToTensor,
    ModuleOutputsToNumpy,
    acting_pipelines_apply,
)

logger = logging.getLogger(__name__)

SAMPLING_STATE = "prefvec_sampling_state"

# What `SingleAgentEnvRunner` carries from one `sample()` call to the next.
_CARRIED = (
    "_ongoing_episodes",
    "_ongoing_episodes_for_metrics",
    "_done_episodes_for_metrics",
    "_cached_to_module",
    "_shared_data",
    "_needs_initial_reset",
)


class _EnvPickler(pickle.Pickler):
    """Pickles an env without the two things RLlib's env creation leaves in it that cannot be.

    gymnasium's ``SyncVectorEnv`` keeps the spent generator of env factories it was built from,
    and the ``EnvSpec`` RLlib registers holds lambdas as entry points. Neither is read after the
    env exists; they are stored as ``None`` and as the spec without callable entry points.
    """

    def reducer_override(self, obj):
        if isinstance(obj, types.GeneratorType):
            return type(None), ()
        if isinstance(obj, EnvSpec) and (callable(obj.entry_point) or callable(obj.vector_entry_point)):
            kept = dataclasses.replace(
                obj,
                entry_point=None if callable(obj.entry_point) else obj.entry_point,
                vector_entry_point=None if callable(obj.vector_entry_point) else obj.vector_entry_point,
            )
            return copy.copy, (kept,)
        return NotImplemented


def _dumps(obj: Any) -> bytes:
    buffer = io.BytesIO()
    _EnvPickler(buffer).dump(obj)
    return buffer.getvalue()


class _UntimedEnvToModulePipeline(EnvToModulePipeline):
    """RLlib's env-to-module pipeline, run without per-step metrics."""

    @override(EnvToModulePipeline)
    def __call__(self, **kwargs):
        kwargs["metrics"] = None
        return super().__call__(**kwargs)


class _UntimedModuleToEnvPipeline(ModuleToEnvPipeline):
    """RLlib's module-to-env pipeline, run without per-step metrics."""

    @override(ModuleToEnvPipeline)
    def __call__(self, **kwargs):
        kwargs["metrics"] = None
        return super().__call__(**kwargs)


def _untimed(pipeline, stock_class, untimed_class, pieces):
    """``pieces`` in ``untimed_class``; a pipeline of any other class as it is."""
    if type(pipeline) is not stock_class:
        return pipeline
    return untimed_class(pipeline.input_observation_space, pipeline.input_action_space, connectors=pieces)


class ResumableEnvRunner(SingleAgentEnvRunner):
    """``SingleAgentEnvRunner`` plus its env, open episodes and exploration RNG in checkpoints."""

    def __init__(self, *, config, **kwargs):
        super().__init__(config=config, **kwargs)
        to_module, to_env = self._env_to_module.connectors, self._module_to_env.connectors
        if self.env is not None and self.module is not None and acting_pipelines_apply(
                self.env.single_observation_space, self.env.single_action_space, self.module, to_module, to_env):
            to_module, to_env = [LatestObservationsToTensor()], [ModuleOutputsToNumpy()]
        self._env_to_module = _untimed(self._env_to_module, EnvToModulePipeline, _UntimedEnvToModulePipeline,
                                       to_module)
        self._module_to_env = _untimed(self._module_to_env, ModuleToEnvPipeline, _UntimedModuleToEnvPipeline,
                                       to_env)

    @override(SingleAgentEnvRunner)
    def get_state(
        self,
        components: Optional[Union[str, Collection[str]]] = None,
        *,
        not_components: Optional[Union[str, Collection[str]]] = None,
        **kwargs,
    ) -> StateDict:
        state = super().get_state(components, not_components=not_components, **kwargs)
        # Weight syncs and connector-state syncs name their components, so they skip this.
        if self._check_component(SAMPLING_STATE, components, not_components) and self.env is not None:
            state[SAMPLING_STATE] = self._sampling_state()
        return state

    @override(SingleAgentEnvRunner)
    def set_state(self, state: StateDict) -> None:
        super().set_state(state)
        sampling = state.get(SAMPLING_STATE)
        if sampling is None or self.env is None:
            return
        torch.set_rng_state(sampling["torch_rng"])
        if sampling["env"] is None:  # not picklable: start fresh episodes, as RLlib would
            self._needs_initial_reset = True
            return
        self.env.close()
        self.env = pickle.loads(sampling["env"])
        for name, value in pickle.loads(sampling["carried"]).items():
            setattr(self, name, value)

    def _sampling_state(self) -> dict[str, Any]:
        try:
            env = _dumps(self.env)
        except Exception as error:  # noqa: BLE001 - any env; the run goes on without exact resume
            if log_once("prefvec_env_not_picklable"):  # every checkpoint would say it again
                logger.warning("The env cannot be pickled (%s); a run resumed from a checkpoint starts "
                               "new episodes instead of continuing the open ones.", error)
            env = None
        carried = {name: getattr(self, name) for name in _CARRIED} if env is not None else {}
        return {"env": env, "carried": pickle.dumps(carried), "torch_rng": torch.get_rng_state()}
