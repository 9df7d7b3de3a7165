"""Adam that steps only the active task's rows of PrefVeC's stacked head weights.

Every parameter of the ψ-network stacks all K tasks' MLPs along its first axis, and only the
active task's rows get a gradient: the other rows' gradients are exactly zero and, because the
learner clears the optimizer state at every task switch, so is their Adam state. Adam leaves such
a row exactly as it is (its update is 0 / (0 + eps) = 0), so stepping the full tensors, as
``torch.optim.Adam`` does, spends K times the work for nothing. This class hands torch's own
Adam kernel (``torch.optim.adam.adam``) views of the active rows instead: the same arithmetic on
the same elements, bit for bit, at 1/K of the cost. Its state has ``torch.optim.Adam``'s layout,
full-size, so a checkpoint's optimizer state reads the same either way.

With ``fused=True`` the rows go through torch's fused kernel (``torch.optim.Adam(fused=True)``,
one kernel per parameter) instead of its per-tensor loop of about ten small ops per parameter
(step count, lerp, mul, addcmul, maximum, sqrt, div, add, addcdiv): on GridWorld's network the
optimizer step took 0.23 ms instead of 0.63 ms in the training loop of ``benchmarks/throughput.py``
(docs/performance.md). The result equals the loop's up to float rounding, not bit for bit: after
50 AMSGrad steps on GridWorld's layer shapes the parameters differed by at most 1.2e-7.
"""

from __future__ import annotations

from typing import Callable, Iterable

import torch
from torch.optim.adam import adam


class ActiveRowsAdam(torch.optim.Adam):
    """``torch.optim.Adam`` restricted to rows ``active_rows()`` of every parameter's first axis.

    Args:
        params: the stacked parameters; each has one row per head along its first axis.
        active_rows: returns the rows that currently train (the active task's heads).
        lr: learning rate; the published code's 1e-3.
        amsgrad: AMSGrad's running maximum of the second moment; the published code uses it.
        fused: torch's fused Adam kernel; False: its per-tensor loop, the published code's Adam bit for bit.
    """

    def __init__(self, params: Iterable[torch.Tensor], active_rows: Callable[[], slice], lr: float = 1e-3,
                 amsgrad: bool = True, fused: bool = False):
        super().__init__(params, lr=lr, amsgrad=amsgrad, foreach=False, fused=fused)
        self.active_rows = active_rows

    @torch.no_grad()
    def step(self, closure=None):
        """One Adam step on the active rows; rows outside them are not touched."""
        if closure is not None:
            raise ValueError("ActiveRowsAdam does not take a closure")
        rows = self.active_rows()
        for group in self.param_groups:
            if group["weight_decay"] or group["maximize"] or group["capturable"] or group["differentiable"]:
                raise ValueError("ActiveRowsAdam supports plain Adam/AMSGrad only (no weight decay, maximize, "
                                 "capturable or differentiable)")
            params, grads, exp_avgs, exp_avg_sqs, max_exp_avg_sqs, steps = [], [], [], [], [], []
            for param in group["params"]:
                if param.grad is None:
                    continue
                state = self.state[param]
                if not state:  # torch.optim.Adam's lazy initialisation, full-size
                    # the fused kernel reads the step count on the parameter's device
                    state["step"] = torch.zeros((), device=param.device) if group["fused"] else torch.tensor(0.0)
                    state["exp_avg"] = torch.zeros_like(param, memory_format=torch.preserve_format)
                    state["exp_avg_sq"] = torch.zeros_like(param, memory_format=torch.preserve_format)
                    if group["amsgrad"]:
                        state["max_exp_avg_sq"] = torch.zeros_like(param, memory_format=torch.preserve_format)
                params.append(param[rows])
                grads.append(param.grad[rows])
                exp_avgs.append(state["exp_avg"][rows])
                exp_avg_sqs.append(state["exp_avg_sq"][rows])
                if group["amsgrad"]:
                    max_exp_avg_sqs.append(state["max_exp_avg_sq"][rows])
                steps.append(state["step"])
            beta1, beta2 = group["betas"]
            adam(params, grads, exp_avgs, exp_avg_sqs, max_exp_avg_sqs, steps, foreach=False, fused=group["fused"],
                 amsgrad=group["amsgrad"], beta1=beta1, beta2=beta2, lr=group["lr"], weight_decay=0.0,
                 eps=group["eps"], maximize=False)
        return None
