"""Why a dense GPI product over 8 heads costs more than its arithmetic at batch 1: the weights push the rest out of the cache.

At batch 1 the per-feature ψ network's first layer is 2·K stacked 300×64 float32 matrices:
150 KiB for one head, 1.2 MiB for eight, against a core's L2 cache (2 MiB where
docs/performance.md measured it). Reading them evicts what the interpreter and torch's
dispatcher keep in the cache, so the other steps of a call slow down too, although their work
does not depend on K.
The observation is uniform noise, so every call takes the dense product: GridWorld's own
observations (11 non-zero entries of 300) read only their rows at batch 1, which is what
``throughput.py`` times.
This script times the one-head GPI call (the same work every time) with an unrelated buffer read
(``sum()``, untimed) before each call: none, the size of the one-head first layer, of the
eight-head one, and twice L2; and then the eight-head call itself. Best of ``--blocks`` blocks of
``--calls`` calls, the conditions alternating, one torch thread.

    .venv/bin/python benchmarks/gpi_cache.py [--calls 3000] [--blocks 6]
"""

from __future__ import annotations

import argparse
import time

import torch

from throughput import make_module


def best_block_us(call, between, calls: int) -> float:
    """Mean µs of ``call`` over ``calls`` calls, with ``between`` run (untimed) before each call."""
    total = 0.0
    for _ in range(calls):
        between()
        started = time.perf_counter()
        call()
        total += time.perf_counter() - started
    return total / calls * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=3000, help="calls per timed block")
    parser.add_argument("--blocks", type=int, default=6, help="blocks per condition (the best one counts)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.set_grad_enabled(False)

    modules = {k: make_module(k) for k in (1, 8)}
    for k, module in modules.items():
        module.active_task.fill_(k - 1)
    obs = torch.rand(1, modules[1].observation_space.shape[0])
    first_layer = {k: module.psi_net.weights[0] for k, module in modules.items()}
    one_head = modules[1]
    head_bytes = {k: weight.nbytes for k, weight in first_layer.items()}
    sizes = {"nothing": 0, "the one-head first layer's size": head_bytes[1],
             "the eight-head first layer's size": head_bytes[8], "4 MiB (twice L2)": 4 << 20}
    conditions = {}
    for label, size in sizes.items():
        unrelated = torch.rand(size // 4)
        conditions[f"K=1, {label} read before each call"] = (
            lambda: one_head.gpi_actions(obs), (lambda: None) if size == 0 else unrelated.sum)
    conditions["K=8, nothing read before each call"] = (lambda: modules[8].gpi_actions(obs), lambda: None)
    best = {name: float("inf") for name in conditions}
    for call, between in conditions.values():  # warm-up
        best_block_us(call, between, 200)
    for _ in range(args.blocks):
        for name, (call, between) in conditions.items():
            best[name] = min(best[name], best_block_us(call, between, args.calls))

    print(f"first-layer weights: K=1 {head_bytes[1] / 1024:.0f} KiB, K=8 {head_bytes[8] / 1024:.0f} KiB")
    base = best["K=1, nothing read before each call"]
    for name, call_us in best.items():
        print(f"{name:62s} {call_us:6.1f} µs per GPI call ({call_us / base:.2f}x)")


if __name__ == "__main__":
    main()
