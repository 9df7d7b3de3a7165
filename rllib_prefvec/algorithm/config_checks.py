"""The checks behind ``PrefVeCConfig.validate``: each bad setting is named, with what it may be."""

from __future__ import annotations

import warnings

import numpy as np

from rllib_prefvec import curriculum as imc
from rllib_prefvec.algorithm.prefvec_loss import LOSS_REDUCTIONS, TD_LOSSES
from rllib_prefvec.algorithm.successor_features_module import (EGO_ATTENTION_DEFAULTS, OUTPUT_ACTIVATIONS,
                                                               PSI_ARCHITECTURES, PSI_NETWORKS)
from rllib_prefvec.constants import (AFTER_TARGET, CURRICULUM_MODES, IS_WEIGHT_NORMALIZATIONS, ONE_LEARNER_ONLY,
                                     STATE_SAMPLING)
from rllib_prefvec.gpi import PRIORITY_COMBINES, PRIORITY_MODES


def fail(message: str):
    """Raise the one-line ``ValueError`` every check gives."""
    raise ValueError(f"PrefVeCConfig: {message}")


def check_prefvec_options(config) -> None:
    """The checks that need neither the env nor the budget: each option's type, range or allowed values.

    The CLI runs them on ``--set`` / ``--curriculum`` before Ray starts (``harness.compare``).
    """
    if config.num_learners > 1:
        fail(f"num_learners={config.num_learners}: {ONE_LEARNER_ONLY}")
    if config.curriculum_mode not in CURRICULUM_MODES:
        fail(f"curriculum(mode=...) must be one of {CURRICULUM_MODES}; got {config.curriculum_mode!r}")
    if not (isinstance(config.rho, (int, float)) and 0.0 < config.rho <= 1.0):
        fail(f"curriculum(rho=...) must be in (0, 1]; got {config.rho!r} (the paper uses 0.1)")
    if not (isinstance(config.max_tasks, int) and config.max_tasks >= 1):
        fail(f"curriculum(max_tasks=...) must be an integer >= 1; got {config.max_tasks!r}")
    if config.priority not in PRIORITY_MODES:
        fail(f"curriculum(priority=...) must be one of {PRIORITY_MODES}; got {config.priority!r}")
    if config.priority_combine not in PRIORITY_COMBINES:
        fail(f"curriculum(priority_combine=...) must be one of {PRIORITY_COMBINES}; got {config.priority_combine!r}")
    if not (isinstance(config.curriculum_num_states, int) and config.curriculum_num_states >= 1):
        fail(f"curriculum(num_states=...) must be an integer >= 1; got {config.curriculum_num_states!r}")
    for value, allowed, where in (
        (config.curriculum_rule, imc.RULES, "curriculum(rule=...)"),
        (config.curriculum_gap, imc.GAPS, "curriculum(gap=...)"),
        (config.after_target, AFTER_TARGET, "curriculum(after_target=...)"),
        (config.curriculum_state_sampling, STATE_SAMPLING, "curriculum(state_sampling=...)"),
        (config.psi_network, PSI_NETWORKS, "training(psi_network=...)"),
        (config.psi_architecture, ("auto", *PSI_ARCHITECTURES), "training(psi_architecture=...)"),
        (config.loss_reduction, LOSS_REDUCTIONS, "training(loss_reduction=...)"),
        (config.is_weight_normalization, IS_WEIGHT_NORMALIZATIONS, "training(is_weight_normalization=...)"),
    ):
        if value not in allowed:
            fail(f"{where} must be one of {allowed}; got {value!r}")
    unknown = set(config.psi_ego_attention or {}) - set(EGO_ATTENTION_DEFAULTS)
    if unknown:
        fail(f"training(psi_ego_attention=...) has unknown keys {sorted(unknown)}; "
             f"known: {sorted(EGO_ATTENTION_DEFAULTS)}")
    if not (isinstance(config.priority_epsilon, (int, float)) and config.priority_epsilon >= 0):
        fail(f"training(priority_epsilon=...) must be a number >= 0; got {config.priority_epsilon!r}")
    if config.n_step != 1:
        fail(f"n_step must be 1 (PrefVeC's SF targets are one-step); got {config.n_step}")
    if config.psi_output_activation not in OUTPUT_ACTIVATIONS:
        fail(f"training(psi_output_activation=...) must be one of {OUTPUT_ACTIVATIONS}")
    if config.td_loss not in TD_LOSSES:
        fail(f"training(td_loss=...) must be one of {TD_LOSSES}; got {config.td_loss!r}")
    if not (isinstance(config.updates_per_episode, (int, float)) and config.updates_per_episode > 0):
        fail(f"training(updates_per_episode=...) must be > 0; got {config.updates_per_episode!r}")
    if config.updates_per_env_step is not None and not config.updates_per_env_step > 0:
        fail(f"training(updates_per_env_step=...) must be > 0 or None; got {config.updates_per_env_step!r}")
    if not (isinstance(config.updates_per_learner_call, int) and config.updates_per_learner_call >= 1):
        fail(f"training(updates_per_learner_call=...) must be an integer >= 1; got {config.updates_per_learner_call!r}")
    for name in ("adam_amsgrad", "adam_fused", "truncation_is_terminal", "learning_starts_per_task",
                 "catch_up_updates"):
        value = getattr(config, name)
        if not isinstance(value, (bool, np.bool_)):  # a string such as "false" would read as True
            fail(f"training({name}=...) must be True or False; got {value!r}")
    start, end, fraction = config.exploration_epsilon
    if not (0 <= end <= 1 and 0 <= start <= 1 and 0 < fraction <= 1):
        fail("training(exploration_epsilon=(start, end, fraction)) needs ε in [0, 1], fraction in (0, 1]")


def check_prefvec_config(config) -> None:
    """Raise a ``ValueError`` that names the setting and its allowed values for the first invalid one.

    Args:
        config: the ``PrefVeCConfig`` to check; its env is built once to read the env contract.
    """
    check_prefvec_options(config)
    if config.curriculum_mode == "static" and not config.preferences:
        fail("mode='static' needs curriculum(preferences=[w_1, ..., w_T]), one row per task")
    if not (isinstance(config.budget_episodes, int) and config.budget_episodes >= 1):
        fail(
            "curriculum(budget_episodes=...) must be a positive integer: the total budget that the "
            f"tasks split (the paper: 20,000 for GridWorld); got {config.budget_episodes!r}"
        )
    if config.budget_episodes < config.num_tasks:
        fail(f"curriculum(budget_episodes={config.budget_episodes}) must give each of the {config.num_tasks} tasks an episode")

    contract = config.env_contract()
    names, d = contract["feature_names"], len(contract["feature_names"])
    target = np.asarray(config.resolved_target_preference(), dtype=np.float64)
    if target.shape != (d,):
        fail(f"target_preference must have one weight per reward feature {names} (length {d}); got {target.tolist()}")
    if not np.all(np.isfinite(target)):
        fail(f"target_preference must be finite; got {target.tolist()}")
    if not np.any(target):
        fail("target_preference must not be all zeros: there would be nothing to learn")
    if config.curriculum_mode == "static":
        _check_static_list(config, target, names, fail)
    if config.psi_output_activation == "sigmoid":
        bounds = contract["feature_max_discounted_sum"]
        if bounds is None or any(b > 1.0 for b in bounds):
            message = (
                "psi_output_activation='sigmoid' keeps every ψ in [0, 1], but the env does not promise "
                f"that each feature's discounted sum stays at most 1 (feature_max_discounted_sum={bounds}); "
                "use .training(psi_output_activation='linear') for features that accumulate"
            )
            warnings.warn(message, stacklevel=3)


def _check_static_list(config, target: np.ndarray, names, fail) -> None:
    if config.preferences is None or len(config.preferences) == 0:
        fail("mode='static' needs curriculum(preferences=[w_1, ..., w_T]), one row per task")
    rows = [np.asarray(row, dtype=np.float64) for row in config.preferences]
    for i, row in enumerate(rows):
        if row.shape != target.shape:
            fail(f"static preference {i} must have {len(names)} weights {names}; got {row.tolist()}")
        if not np.all(np.isfinite(row)):
            fail(f"static preference {i} must be finite; got {row.tolist()}")
    if not np.array_equal(rows[-1], target):
        fail(f"the static list must end at w_T = {target.tolist()}; it ends at {rows[-1].tolist()}")
