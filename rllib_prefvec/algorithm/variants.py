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
        config.curriculum(preferences=static_curriculum(settings.env.static_curriculum,
                                                        settings.env_config.get("target_preference")))
    return config


def static_curriculum(paper_rows, target=None) -> list[list[float]]:
    """The env's static curriculum, ending at ``target`` when a run sets its own ``w_T``.

    The paper lists one curriculum per env, ending at the env's ``w_T`` (Merge: collision weights 0,
    −2, −50, −1000, −5000, −1e6). For another ``w_T`` (Merge at −100 or −1000, Fig. 2c) the rows
    whose first (collision) weight is smaller in magnitude are kept, then ``w_T``: −100 gives 0, −2,
    −50, −100. The other weights must be ``w_T``'s in every row (a ValueError otherwise).
    """
    rows = [[float(x) for x in row] for row in paper_rows]
    if target is None or [float(x) for x in target] == rows[-1]:
        return rows
    target = [float(x) for x in target]
    if any(row[1:] != target[1:] for row in rows):
        raise ValueError(f"the static curriculum {rows} differs from w_T={target} in more than the first weight: "
                         "give PrefVeC_S its tasks with .curriculum(preferences=[...]) (--curriculum preferences=...)")
    return [row for row in rows if abs(row[0]) < abs(target[0])] + [target]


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
