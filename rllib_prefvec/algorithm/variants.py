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
        preferences = static_curriculum(settings.env.static_curriculum, settings.env_config.get("target_preference"))
        if preferences:  # else the run's .curriculum(preferences=...) gives them (check_static_curriculum)
            config.curriculum(preferences=preferences)
    return config


def static_curriculum(paper_rows, target=None) -> list[list[float]] | None:
    """The env's static curriculum, ending at ``target`` when a run sets its own ``w_T``.

    The paper lists one curriculum per env, ending at the env's ``w_T`` (Merge: collision weights 0,
    −2, −50, −1000, −5000, −1e6). For another ``w_T`` (Merge at −100 or −1000, Fig. 2c) the rows
    whose first (collision) weight is smaller in magnitude are kept, then ``w_T``: −100 gives 0, −2,
    −50, −100; an env without a list gets ``[w_T]``. None when a row differs from ``w_T`` in
    another weight: then the run must give its tasks (``.curriculum(preferences=[...])``).
    """
    rows = [[float(x) for x in row] for row in paper_rows]
    if target is None or (rows and [float(x) for x in target] == rows[-1]):
        return rows
    target = [float(x) for x in target]
    if any(row[1:] != target[1:] for row in rows):
        return None
    return [row for row in rows if abs(row[0]) < abs(target[0])] + [target]


def check_static_curriculum(env, algos, env_options, curriculum) -> None:
    """ValueError, before Ray starts, when PrefVeC_S would have no tasks for the run's ``w_T``."""
    if "prefvec_s" not in algos or (curriculum or {}).get("preferences"):
        return
    target = (env_options or {}).get("target_preference")
    if static_curriculum(env.static_curriculum, target) is None:
        raise ValueError(f"prefvec_s: the static curriculum {list(env.static_curriculum)} cannot end at "
                         f"target_preference={target} (it differs in more than the first weight); give the "
                         "tasks with --curriculum preferences=[[...],...,w_T]")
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
