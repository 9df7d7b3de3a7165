"""The PrefVeC variants the harness runs, with the paper's settings (§VII-A; docs/design.md, "The algorithm as run")."""

from __future__ import annotations

from rllib_prefvec.algorithm.prefvec import PrefVeCConfig

PAPER_RHO = 0.1
PAPER_MAX_TASKS = 6


def _prefvec_config(settings, mode: str, priority: str) -> PrefVeCConfig:
    config = (
        PrefVeCConfig()
        .curriculum(mode=mode, priority=priority, rho=PAPER_RHO, max_tasks=PAPER_MAX_TASKS, budget_episodes=settings.episodes)
        .training(psi_output_activation=settings.env.psi_output_activation,
                  psi_architecture=settings.env.network_architecture)
    )
    if mode == "static":
        config.curriculum(preferences=[list(row) for row in settings.env.static_curriculum])
    return config


def prefvec_d_config(settings) -> PrefVeCConfig:
    """PrefVeC_D: the dynamic curriculum with weighted PER."""
    return _prefvec_config(settings, "dynamic", "weighted")


def prefvec_s_config(settings) -> PrefVeCConfig:
    """PrefVeC_S: the env's static curriculum with weighted PER."""
    return _prefvec_config(settings, "static", "weighted")


def fastrl_config(settings) -> PrefVeCConfig:
    """FastRL: one task with w_T (no curriculum), weighted PER."""
    return _prefvec_config(settings, "none", "weighted")


def prefvec_d_per_config(settings) -> PrefVeCConfig:
    """PrefVeC_D with unweighted PER (the Eq. 13 ablation)."""
    return _prefvec_config(settings, "dynamic", "unweighted")
