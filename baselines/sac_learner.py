"""RLlib's SAC torch learner with its entropy temperature in checkpoints and one finiteness check per update.

RLlib 2.61's ``SACLearner`` keeps log α in ``curr_log_alpha``, outside the state ``Learner.get_state``
saves (the RLModule, the registered optimizers and the metrics), so a restored SAC restarts at the
initial α (1.0) while its α optimizer resumes its Adam moments. This learner adds log α to its
state and writes it back in place, so the α optimizer keeps updating the same tensor.

``TorchLearner.apply_gradients`` checks every gradient tensor for NaN/inf twice, one
``isfinite(...).all()`` per tensor each time; here one total norm stands for all of them
(``rllib_prefvec.algorithm.finite_gradients``, as PrefVeC's learner does), and only a non-finite
step goes to RLlib's own method (``docs/performance.md``, "Baselines: RLlib DQN and SAC").
"""

from __future__ import annotations

import torch
from ray.rllib.algorithms.sac.torch.sac_torch_learner import SACTorchLearner

from rllib_prefvec.algorithm.finite_gradients import all_finite, apply_if_finite

LOG_ALPHA_STATE = "curr_log_alpha"


class CheckpointedAlphaSACTorchLearner(SACTorchLearner):
    """``SACTorchLearner`` whose checkpoints also hold each module's log α, checking gradients once per update."""

    def apply_gradients(self, gradients_dict) -> None:
        if not apply_if_finite(self, gradients_dict, lambda grads: all_finite(list(grads.values()))):
            super().apply_gradients(gradients_dict)

    def get_state(self, *args, **kwargs):
        state = super().get_state(*args, **kwargs)
        state[LOG_ALPHA_STATE] = {module_id: log_alpha.detach().clone()
                                  for module_id, log_alpha in self.curr_log_alpha.items()}
        return state

    def set_state(self, state) -> None:
        super().set_state(state)
        with torch.no_grad():
            for module_id, log_alpha in state.get(LOG_ALPHA_STATE, {}).items():
                self.curr_log_alpha[module_id].copy_(torch.as_tensor(log_alpha))
