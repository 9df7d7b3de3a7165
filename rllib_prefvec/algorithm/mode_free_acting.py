"""Acting without ``TorchRLModule``'s switch to eval mode and back on every call.

RLlib's ``TorchRLModule.forward_inference`` / ``forward_exploration`` call ``self.eval()`` before
and ``self.train()`` after each call, a walk over every submodule both times. For a module with
no dropout and no batch norm the mode changes no output, and at batch 1 between env steps the
walks cost more than the network (``docs/performance.md``, "Acting and sampling"). PrefVeC's ψ
module and the baselines' DQN module act through this base.
"""

from __future__ import annotations

from typing import Any, Dict

from ray.rllib.core.rl_module.torch.torch_rl_module import TorchRLModule
from ray.rllib.utils.annotations import override


class ModeFreeActingTorchRLModule(TorchRLModule):
    """A ``TorchRLModule`` whose acting calls ``_forward_inference`` / ``_forward_exploration`` directly.

    Only for modules without train/eval-dependent layers (dropout, batch norm). The subclass's
    ``_forward_*`` methods run under ``torch.no_grad`` themselves.
    """

    @override(TorchRLModule)
    def forward_inference(self, batch: Dict[str, Any], **kwargs) -> Dict[str, Any]:
        return self._forward_inference(batch, **kwargs)

    @override(TorchRLModule)
    def forward_exploration(self, batch: Dict[str, Any], **kwargs) -> Dict[str, Any]:
        return self._forward_exploration(batch, **kwargs)
