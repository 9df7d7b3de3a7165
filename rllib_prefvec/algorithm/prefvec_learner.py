"""The PrefVeC learner: SF TD loss on the active head, wPER priorities, target sync, task switches.

Only the active head receives gradients, and the optimizer (``ActiveRowsAdam``) steps only its
rows of the stacked weights, so frozen heads stay bit-identical. The optimizer state is cleared at
every switch, as the published code builds a new optimizer per task: Adam's step count, and with
it the bias correction, starts again for each head.

A task switch and a new ε change module buffers without a gradient update; the learner then bumps
its weights sequence number itself, because RLlib's env runners skip a weight sync whose sequence
number has not grown and would keep acting with the old head, w and ε.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
import torch
from ray.rllib.connectors.common.add_observations_from_episodes_to_batch import (
    AddObservationsFromEpisodesToBatch,
)
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.connectors.learner.add_next_observations_from_episodes_to_train_batch import (
    AddNextObservationsFromEpisodesToTrainBatch,
)
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.learner import Learner
from ray.rllib.core.learner.torch.torch_learner import TorchLearner
from ray.rllib.core.learner.utils import update_target_network
from ray.rllib.core.rl_module.apis import TargetNetworkAPI
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.annotations import override
from ray.rllib.utils.minibatch_utils import MiniBatchCyclicIterator
from ray.rllib.utils.metrics import (
    ALL_MODULES,
    MODULE_TRAIN_BATCH_SIZE_MEAN,
    NUM_ENV_STEPS_TRAINED,
    NUM_ENV_STEPS_TRAINED_LIFETIME,
    NUM_MODULE_STEPS_TRAINED,
    NUM_MODULE_STEPS_TRAINED_LIFETIME,
    NUM_TARGET_UPDATES,
    TD_ERROR_KEY,
    WEIGHTS_SEQ_NO,
)
from ray.rllib.utils.torch_utils import clip_gradients
from ray.rllib.utils.typing import ModuleID

from rllib_prefvec.constants import PHI, PRIORITY_MEAN_KEY, PSI, PSI_TARGET_NEXT, SF_LOSS_KEY
from rllib_prefvec.gpi import sf_priorities
from rllib_prefvec.algorithm.active_rows_adam import ActiveRowsAdam
from rllib_prefvec.algorithm.finite_gradients import all_finite, apply_if_finite
from rllib_prefvec.algorithm.prefvec_loss import successor_features_td_loss
from rllib_prefvec.algorithm.successor_features_module import SuccessorFeaturesTorchModule


class AddPhiFromEpisodesToTrainBatch(ConnectorV2):
    """Adds each transition's reward features ``phi`` to the train batch.

    ``phi`` of transition t (s_t, a_t → s_{t+1}) is in the info emitted by that step, i.e. the
    info stored beside observation t+1 — the same offset as ``Columns.NEXT_OBS``. The info beside
    observation t belongs to the step *into* s_t (docs/design.md, "RLlib pitfalls": the easiest bug to make).
    """

    @override(ConnectorV2)
    def __call__(self, *, rl_module, batch: Dict[str, Any], episodes, explore=None, shared_data=None, **kwargs):
        if PHI in batch:
            return batch
        for episode in self.single_agent_episode_iterator(episodes, agents_that_stepped_only=False):
            infos = episode.get_infos(slice(1, len(episode) + 1))
            self.add_n_batch_items(
                batch,
                PHI,
                items_to_add=[np.asarray(info["phi"], dtype=np.float32) for info in infos],
                num_items=len(episode),
                single_agent_episode=episode,
            )
        return batch


def consecutive_minibatches(iterator: MiniBatchCyclicIterator) -> Optional[Iterator[MultiAgentBatch]]:
    """The minibatches ``iterator`` would yield, as plain slices, when the batch splits into them evenly.

    PrefVeC's learner call is one pass, unshuffled, over a batch of ``updates × batch size`` rows.
    RLlib's cyclic iterator then yields consecutive slices too, but concatenates each one from its
    pieces (~0.1 ms per minibatch, about 3 % of an update). Returns None where it would do more
    than slice: shuffling, sequences, several epochs or a remainder.
    """
    batch, size = iterator._batch, iterator._minibatch_size
    lengths = {len(module_batch) for module_batch in batch.policy_batches.values()}
    if (iterator._shuffle_batch_per_epoch or len(lengths) != 1 or not size
            or any(module_batch._slice_seq_lens_in_B or SampleBatch.SEQ_LENS in module_batch
                   for module_batch in batch.policy_batches.values())):
        return None
    (length,) = lengths
    if length % size or iterator._num_total_minibatches != length // size:
        return None
    return (MultiAgentBatch({module_id: row_slice(module_batch, start, start + size)
                             for module_id, module_batch in batch.policy_batches.items()}, len(batch))
            for start in range(0, length, size))


def row_slice(batch: SampleBatch, start: int, stop: int) -> SampleBatch:
    """``batch[start:stop]`` for a batch without sequences, as views of its columns.

    RLlib's slicing builds the new batch twice (once inside ``dm-tree``'s map, once from its result).
    """
    return SampleBatch({key: value[start:stop] for key, value in batch.items()}, _is_training=batch.is_training,
                       _time_major=batch.time_major, _num_grad_updates=batch.num_grad_updates)


class PrefVeCTorchLearner(TorchLearner):
    """Learner of PrefVeC; one module (the ψ-network), hard target syncs every N gradient steps."""

    @override(TorchLearner)
    def build(self) -> None:
        super().build()
        self.module.foreach_module(
            lambda mid, module: module.make_target_networks() if isinstance(module, TargetNetworkAPI) else None
        )
        for module in self.module._rl_modules.values():  # see compute_gradients
            if isinstance(module.unwrapped(), SuccessorFeaturesTorchModule):
                module.unwrapped().train_through_leaf_rows = True
        self._learner_connector.insert_after(
            AddObservationsFromEpisodesToBatch, AddNextObservationsFromEpisodesToTrainBatch()
        )
        self._learner_connector.insert_after(
            AddNextObservationsFromEpisodesToTrainBatch, AddPhiFromEpisodesToTrainBatch()
        )
        self._gradient_steps = 0
        self._gradient_steps_at_last_sync = 0
        self._last_minibatch_metrics: Dict[ModuleID, Tuple[torch.Tensor, torch.Tensor]] = {}
        self._steps_trained_this_call: Dict[ModuleID, List[int]] = {}
        self._env_steps_trained_this_call = 0

    @override(Learner)
    def _create_iterator_if_necessary(self, **kwargs):
        iterator = super()._create_iterator_if_necessary(**kwargs)
        if type(iterator) is MiniBatchCyclicIterator:
            return consecutive_minibatches(iterator) or iterator
        return iterator

    @override(TorchLearner)
    def compute_loss_for_module(self, *, module_id: ModuleID, config, batch: Dict[str, Any], fwd_out: Dict[str, Any]):
        module = self.module[module_id].unwrapped()
        w = module.preferences[module.active_task]
        loss, td = successor_features_td_loss(
            psi=fwd_out[PSI],
            actions=batch[Columns.ACTIONS],
            phi=batch[PHI],
            psi_target_next=fwd_out[PSI_TARGET_NEXT],
            terminateds=self._ends_bootstrapping(batch, config),
            w=w,
            gamma=config.gamma,
            weights=batch.get("weights"),
            td_loss=config.td_loss,
            reduction=config.loss_reduction,
        )
        # The published buffer stores (|e| + 0.01)^α, so no transition's priority reaches zero.
        priorities = sf_priorities(td, w, mode=config.priority, combine=config.priority_combine)
        priorities = priorities + config.priority_epsilon
        # RLlib's replay-buffer update reads the priorities from where DQN logs its TD errors.
        self.metrics.log_value(key=(module_id, TD_ERROR_KEY), value=priorities, reduce="item_series")
        # Reported with window 1, so only the call's last minibatch shows: logged once per call,
        # as RLlib logs its total loss (see after_gradient_based_update).
        self._last_minibatch_metrics[module_id] = (loss.detach(), priorities)
        return loss

    @staticmethod
    def _ends_bootstrapping(batch: Dict[str, Any], config) -> torch.Tensor:
        """Where the SF target does not bootstrap: terminal steps, and time limits if so configured."""
        done = batch[Columns.TERMINATEDS].bool()
        if config.truncation_is_terminal:
            done = done | batch[Columns.TRUNCATEDS].bool()
        return done

    @override(TorchLearner)
    def configure_optimizers_for_module(self, module_id: ModuleID, config=None) -> None:
        """Adam on the active task's rows: AMSGrad if ``config.adam_amsgrad`` (the published code's
        optimizer), torch's fused kernel if ``config.adam_fused``."""
        params = self.get_parameters(self.module[module_id])
        module = self.module[module_id].unwrapped()
        optimizer = ActiveRowsAdam(params, active_rows=module.active_rows, amsgrad=bool(config.adam_amsgrad),
                                   fused=bool(config.adam_fused))
        self.register_optimizer(module_id=module_id, optimizer=optimizer, params=params, lr_or_lr_schedule=config.lr)

    @override(TorchLearner)
    def compute_gradients(self, loss_per_module: Dict[ModuleID, torch.Tensor], **kwargs) -> Dict[Any, Any]:
        """RLlib's ``compute_gradients``, with backward into the active task's rows only.

        The module's training forward reads the active rows through leaves of their own
        (``SuccessorFeaturesTorchModule.trained_rows``; turned on at ``build``, since another
        learner would find no gradient on the parameters), so backward writes their gradients and
        no zero-filled gradient of every parameter's full size (six heads: ~1 MB set to zero and
        allocated anew on every update). Each row gradient is copied into a ``.grad`` of the
        parameter's full size that stays between updates: its other rows are zero, as they were
        from slicing, and are zeroed again at a task switch (``switch_task``). The gradients RLlib
        returns are thus the same tensors, bit for bit. A module that trains through its
        parameters (any other module, or this one with ``train_through_leaf_rows`` off) gets RLlib's
        own treatment: its gradients are cleared before backward.
        """
        leaf_modules = [mid for mid in loss_per_module
                        if getattr(self.module[mid].unwrapped(), "train_through_leaf_rows", False)]
        for module_id in loss_per_module:
            if module_id not in leaf_modules:
                for _, optimizer in self.get_optimizers_for_module(module_id):
                    optimizer.zero_grad(set_to_none=True)
        if self._grad_scalers is not None:
            total_loss = sum(self._grad_scalers[mid].scale(loss) for mid, loss in loss_per_module.items())
        else:
            total_loss = sum(loss_per_module.values())
        if isinstance(total_loss, int) or total_loss.grad_fn is None:  # no loss, or every parameter frozen
            return {}
        total_loss.backward()
        for module_id in leaf_modules:
            module = self.module[module_id].unwrapped()
            rows = module.active_rows()
            for parameter, leaf in module.trained_rows.items():
                if parameter.grad is None:
                    parameter.grad = torch.zeros_like(parameter)
                parameter.grad[rows].copy_(leaf.grad)
        return {param_ref: parameter.grad for param_ref, parameter in self._params.items()}

    @override(TorchLearner)
    def apply_gradients(self, gradients_dict) -> None:
        """One optimizer step, then a hard target sync if ``target_network_update_freq`` steps have passed.

        Counted per gradient step rather than per ``update()`` call (RLlib's
        ``after_gradient_based_update``), so "every N updates" holds for any number of minibatches
        per call.
        """
        # One finiteness check where RLlib's method makes two per tensor (`finite_gradients`).
        if not apply_if_finite(self, gradients_dict, self._all_finite):
            super().apply_gradients(gradients_dict)
        self._gradient_steps += 1
        if self._gradient_steps - self._gradient_steps_at_last_sync >= self.config.target_network_update_freq:
            self.sync_target_networks()
            self._gradient_steps_at_last_sync = self._gradient_steps

    def _all_finite(self, gradients_dict) -> bool:
        """Whether the active task's gradients are free of nan and inf (a norm overflow counts as not finite).

        The other rows' gradients are exactly zero (their heads are not in the loss), and
        ``ActiveRowsAdam`` never reads them.
        """
        rows = self.module[DEFAULT_MODULE_ID].unwrapped().active_rows()
        return all_finite([grad[rows] for grad in gradients_dict.values() if grad is not None])

    @override(TorchLearner)
    def _get_clip_function(self) -> Callable:
        """RLlib's ``clip_gradients``; clipping by value touches only the active task's rows.

        The other rows are exactly zero, which a clip leaves as they are, so this is the same
        result at 1/K of the work.
        """
        def clip(gradients_dict, *, grad_clip=None, grad_clip_by="value"):
            if grad_clip is None or grad_clip_by != "value":
                return clip_gradients(gradients_dict, grad_clip=grad_clip, grad_clip_by=grad_clip_by)
            rows = self.module[DEFAULT_MODULE_ID].unwrapped().active_rows()
            for grad in gradients_dict.values():
                if grad is not None:
                    grad[rows].clamp_(-grad_clip, grad_clip)
            return None

        return clip

    # Per-call metrics. RLlib logs eight steps-trained metrics after every minibatch (~0.1 ms, 3 %
    # of an update here); the same totals are logged once per `update()` call instead.
    @override(Learner)
    def _log_steps_trained_metrics(self, batch: MultiAgentBatch) -> None:
        for module_id, module_batch in batch.policy_batches.items():
            self._steps_trained_this_call.setdefault(module_id, []).append(len(module_batch))
        self._env_steps_trained_this_call += batch.env_steps()

    @override(TorchLearner)
    def after_gradient_based_update(self, *, timesteps: Dict[str, Any]) -> None:
        super().after_gradient_based_update(timesteps=timesteps)
        for module_id, (loss, priorities) in self._last_minibatch_metrics.items():
            self.metrics.log_dict({SF_LOSS_KEY: loss, PRIORITY_MEAN_KEY: priorities.mean()}, key=module_id, window=1)
        self._last_minibatch_metrics.clear()
        self._log_steps_trained_this_call()

    def _log_steps_trained_this_call(self) -> None:
        """RLlib's ``Learner._log_steps_trained_metrics`` for all of this call's minibatches at once."""
        all_modules = 0
        for module_id, sizes in self._steps_trained_this_call.items():
            trained = sum(sizes)
            all_modules += trained
            self.metrics.log_value((module_id, WEIGHTS_SEQ_NO), self._weights_seq_no, window=1)
            # Every minibatch of a call has the same size, so one value gives the same mean.
            self.metrics.log_value((module_id, MODULE_TRAIN_BATCH_SIZE_MEAN), trained / len(sizes), reduce="mean")
            self.metrics.log_value((module_id, NUM_MODULE_STEPS_TRAINED), trained, reduce="sum")
            self.metrics.log_value((module_id, NUM_MODULE_STEPS_TRAINED_LIFETIME), trained, reduce="lifetime_sum",
                                   with_throughput=True)
        if self._steps_trained_this_call:
            self.metrics.log_value((ALL_MODULES, NUM_MODULE_STEPS_TRAINED), all_modules, reduce="sum",
                                   with_throughput=True)
            self.metrics.log_value((ALL_MODULES, NUM_MODULE_STEPS_TRAINED_LIFETIME), all_modules,
                                   reduce="lifetime_sum", with_throughput=True)
            self.metrics.log_value((ALL_MODULES, NUM_ENV_STEPS_TRAINED), self._env_steps_trained_this_call,
                                   reduce="sum", with_throughput=True)
            self.metrics.log_value((ALL_MODULES, NUM_ENV_STEPS_TRAINED_LIFETIME), self._env_steps_trained_this_call,
                                   reduce="lifetime_sum", with_throughput=True)
        self._steps_trained_this_call.clear()
        self._env_steps_trained_this_call = 0

    def sync_target_networks(self) -> None:
        """Copy every online network into its target (tau = 1)."""
        for module_id, module in self.module._rl_modules.items():
            for online, target in module.unwrapped().get_target_network_pairs():
                update_target_network(main_net=online, target_net=target, tau=1.0)
            self.metrics.log_value((module_id, NUM_TARGET_UPDATES), 1, reduce="lifetime_sum")

    # Checkpoints also hold the gradient-step count, so a resumed run syncs its target on schedule.
    @override(TorchLearner)
    def get_state(self, *args, **kwargs) -> Dict[str, Any]:
        state = super().get_state(*args, **kwargs)
        state["prefvec_gradient_steps"] = [self._gradient_steps, self._gradient_steps_at_last_sync]
        return state

    @override(TorchLearner)
    def set_state(self, state: Dict[str, Any]) -> None:
        super().set_state(state)
        for optimizer in self._named_optimizers.values():
            optimizer.zero_grad(set_to_none=True)  # kept gradients may hold another task's rows
        if "prefvec_gradient_steps" in state:
            self._gradient_steps, self._gradient_steps_at_last_sync = state["prefvec_gradient_steps"]

    # Curriculum support, called by the algorithm through `learner_group.foreach_learner`.
    def switch_task(self, task: int, preference: Sequence[float]) -> None:
        """Start ``task``: copy the previous head (online and target), fresh optimizer state, target synced."""
        module = self.module[DEFAULT_MODULE_ID].unwrapped()
        module.start_task(task, preference)
        for optimizer in self._named_optimizers.values():
            optimizer.state.clear()
            optimizer.zero_grad(set_to_none=True)  # the kept gradients' rows of the finished task
        self.sync_target_networks()
        self._gradient_steps_at_last_sync = self._gradient_steps
        self._weights_seq_no += 1  # so the next weight sync reaches the env runners

    def set_epsilon(self, epsilon: float) -> None:
        """Set the exploration ε held in the module (reaches env runners with the next weight sync)."""
        module = self.module[DEFAULT_MODULE_ID].unwrapped()
        if module.epsilon.item() != torch.tensor(float(epsilon), dtype=module.epsilon.dtype).item():
            module.set_epsilon(epsilon)
            self._weights_seq_no += 1  # so the next weight sync reaches the env runners

    @torch.no_grad()
    def active_psi(self, observations: np.ndarray) -> np.ndarray:
        """Online ψ of the active head on a batch of observations, (N, A, d) as numpy."""
        module = self.module[DEFAULT_MODULE_ID].unwrapped()
        obs = torch.as_tensor(observations, dtype=torch.float32, device=self._device)
        return module.active_psi(obs).cpu().numpy()

    def curriculum_state(self) -> Dict[str, Any]:
        """The module's curriculum buffers as plain Python values."""
        module = self.module[DEFAULT_MODULE_ID].unwrapped()
        return {
            "active_task": int(module.active_task),
            "preferences": module.preferences.cpu().numpy().tolist(),
            "epsilon": float(module.epsilon),
        }

