"""RLlib's DQN module, acting without the per-call work that changes nothing here.

RLlib's ``TorchRLModule.forward_exploration`` / ``forward_inference`` switch the module to eval
mode and back on every call (a walk over every submodule, twice); RLlib's DQN then builds a
categorical distribution object per call only to take its ``argmax``, and records an autograd
graph no one reads. The DQN networks here (the MLP and the ego-attention network) have no dropout
and no batch norm, so the mode changes no output, and the argmax of the Q-values is the
distribution's deterministic sample. Without them one Merge env runner samples about 1.26× the
steps per second (``docs/performance.md``, "Baselines: RLlib DQN and SAC").

Everything else is RLlib's ``DefaultDQNTorchRLModule`` as it is: the same Q-values, the same
ε-schedule, and the same random draws in the same order (``torch.multinomial`` over the valid
actions, then ``torch.rand``), so an env runner samples the same episodes from the same seed
(``tests/test_dqn_module.py`` checks it against RLlib's module). Training (``forward_train``) is
untouched.
"""

from __future__ import annotations

from typing import Any, Dict

import torch
from ray.rllib.algorithms.dqn.default_dqn_rl_module import QF_PREDS
from ray.rllib.algorithms.dqn.torch.default_dqn_torch_rl_module import DefaultDQNTorchRLModule
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.utils.annotations import override

from rllib_prefvec.algorithm.mode_free_acting import ModeFreeActingTorchRLModule


class DQNTorchModule(ModeFreeActingTorchRLModule, DefaultDQNTorchRLModule):
    """RLlib's DQN module whose acting skips the eval/train switch and the distribution objects."""

    @override(RLModule)
    @torch.no_grad()
    def _forward_inference(self, batch: Dict[str, Any], **kwargs) -> Dict[str, Any]:
        q_outputs = self.compute_q_values(batch)
        return self._with_state(q_outputs, {Columns.ACTIONS: q_outputs[QF_PREDS].argmax(dim=-1)})

    @override(RLModule)
    @torch.no_grad()
    def _forward_exploration(self, batch: Dict[str, Any], t: int = 0, **kwargs) -> Dict[str, Any]:
        q_outputs = self.compute_q_values(batch)
        q_values = q_outputs[QF_PREDS]
        greedy = q_values.argmax(dim=-1)
        self.epsilon_schedule.update(t)
        epsilon = self.epsilon_schedule.get_current_value()
        # A uniform draw over the actions whose Q-value is not zero (RLlib's rule: a masked action
        # carries a Q of -inf or 0), then one uniform number per row, as RLlib's module draws them.
        valid = (torch.nan_to_num(q_values.reshape(-1, q_values.size(-1)), neginf=0.0) != 0.0).float()
        random_actions = torch.multinomial(valid, num_samples=1).squeeze(1)
        explore = torch.rand((q_values.shape[0],), device=q_values.device) < epsilon
        return self._with_state(q_outputs, {Columns.ACTIONS: torch.where(explore, random_actions, greedy)})

    @staticmethod
    def _with_state(q_outputs: Dict[str, Any], output: Dict[str, Any]) -> Dict[str, Any]:
        if Columns.STATE_OUT in q_outputs:
            output[Columns.STATE_OUT] = q_outputs[Columns.STATE_OUT]
        return output
