"""The preference-vector curriculum, pure maths with no Ray import.

``rules``: the IMC order and both readings of the dynamic rule (Eqs. 7–10). ``schedule``: when to
switch task, to which w, and each task's ε. ``rllib_prefvec.curriculum.<function>`` names the
rules, so ``from rllib_prefvec.curriculum import next_preference_published`` works as before.
"""

from rllib_prefvec.curriculum.rules import (
    DEFAULT_EPSILON,
    GAPS,
    RULES,
    current_group,
    imc_groups,
    initial_preference,
    min_switch_deltas,
    next_preference,
    next_preference_published,
    published_gap_weights,
    published_step,
)

__all__ = [
    "DEFAULT_EPSILON",
    "GAPS",
    "RULES",
    "current_group",
    "imc_groups",
    "initial_preference",
    "min_switch_deltas",
    "next_preference",
    "next_preference_published",
    "published_gap_weights",
    "published_step",
]
