"""Registries of the envs and algorithms the harness and the CLI know, by their CLI names.

Entries name their builders by dotted path and are resolved only when a trial is built, so the
CLI can validate its arguments (and fail in milliseconds) without importing Ray. Later envs,
PrefVeC variants and baselines are added here; the CLI code does not change.
"""

from __future__ import annotations

import functools
import importlib
import re
from dataclasses import dataclass
from typing import Any, Callable


@dataclass(frozen=True)
class EnvEntry:
    """An env the harness can train on.

    Args:
        name: CLI name, e.g. ``"gridworld"``.
        gym_id: gymnasium id; ``"module:id"`` ids import ``module`` first (gymnasium's rule).
        description: one line for ``--help``.
        eval_interval_episodes: default evaluation interval in training episodes (docs/design.md, "Result keys").
        eval_episodes: default number of episodes per evaluation round.
        static_curriculum: the paper's static curriculum (PrefVeC_S), one preference per task.
        psi_output_activation: ψ output activation that suits the env's features.
        max_episode_steps: the env's time limit in steps.
        num_actions: size of the env's Discrete action space.
        evaluation_env_config: env config of an evaluation env that shares the trial's process
            (OmniSafe's, and RLlib's unless ``evaluation_in_own_process``).
        evaluation_in_own_process: RLlib trials evaluate on one env runner of their own, a process
            with its own simulation, instead of in the trial's process (with the training env's config).
        network_architecture: the network of PrefVeC's ψ heads and of DQN's Q-network: ``"mlp"``
            (the paper's 64-32) or ``"ego_attention"`` (rl-agents' ego-attention network, for
            vehicle-list observations).
    """

    name: str
    gym_id: str
    description: str
    eval_interval_episodes: int = 500
    eval_episodes: int = 100
    static_curriculum: tuple[tuple[float, ...], ...] = ()
    psi_output_activation: str = "sigmoid"
    max_episode_steps: int = 20
    num_actions: int = 5
    evaluation_env_config: tuple[tuple[str, Any], ...] = ()
    evaluation_in_own_process: bool = False
    network_architecture: str = "mlp"


@dataclass(frozen=True)
class AlgorithmEntry:
    """An algorithm the harness can train.

    Args:
        name: CLI and Tune trial name, e.g. ``"dqn"``.
        build_config: ``"module:function"`` of a function ``(TrialSettings) -> AlgorithmConfig``
            that sets the algorithm's own hyper-parameters; the harness adds env, resources,
            metrics, evaluation and seed.
        description: one line for ``--help``.
        kind: ``"rllib"`` (``build_config`` returns an RLlib AlgorithmConfig) or ``"omnisafe"``
            (``build_config`` names the function that trains it in its own process).
    """

    name: str
    build_config: str
    description: str
    kind: str = "rllib"

    def resolve_builder(self) -> Callable[..., Any]:
        """Import and return the config builder."""
        module_name, function_name = self.build_config.split(":")
        return getattr(importlib.import_module(module_name), function_name)


ENVS: dict[str, EnvEntry] = {
    "gridworld": EnvEntry(
        name="gridworld",
        gym_id="prefvec/GridWorld-v0",
        description="the paper's 10x10 GridWorld, w_T = [-1000, 1]",
        static_curriculum=tuple((w1, 1.0) for w1 in (0.0, -2.0, -50.0, -100.0, -500.0, -1000.0)),
        max_episode_steps=20,
        num_actions=5,
    ),
    "intersection": EnvEntry(
        name="intersection",
        gym_id="prefvec/Intersection-v0",
        description="highway-env's intersection, left turn, w_T = [-1000, 1, 1]",
        static_curriculum=tuple((w1, 1.0, 1.0) for w1 in (0.0, -2.0, -50.0, -100.0, -500.0, -1000.0)),
        # The speed feature accumulates over the episode: its psi exceeds 1.
        psi_output_activation="linear",
        max_episode_steps=13,
        num_actions=3,
        # The paper's Intersection networks (§VII-A): the social-attention DQN of rl-agents.
        network_architecture="ego_attention",
    ),
    "merge": EnvEntry(
        name="merge",
        gym_id="prefvec/Merge-v0",
        description="SUMO on-ramp merge through libsumo, w_T = [-1e6, 1]",
        static_curriculum=tuple((w1, 1.0) for w1 in (0.0, -2.0, -50.0, -1000.0, -5000.0, -1e6)),
        max_episode_steps=250,
        num_actions=3,
        # libsumo runs one simulation per process and the training env may already hold it: RLlib
        # evaluates in a process of its own on libsumo, OmniSafe in its worker through traci
        # (a SUMO process per env, ~12x slower per step).
        evaluation_env_config=(("backend", "traci"),),
        evaluation_in_own_process=True,
    ),
}

ALGORITHMS: dict[str, AlgorithmEntry] = {
    "prefvec_d": AlgorithmEntry(
        name="prefvec_d",
        build_config="rllib_prefvec.algorithm.variants:prefvec_d_config",
        description="PrefVeC, dynamic curriculum (Eqs. 7-10), weighted PER",
    ),
    "prefvec_s": AlgorithmEntry(
        name="prefvec_s",
        build_config="rllib_prefvec.algorithm.variants:prefvec_s_config",
        description="PrefVeC, the paper's static curriculum, weighted PER",
    ),
    "fastrl": AlgorithmEntry(
        name="fastrl",
        build_config="rllib_prefvec.algorithm.variants:fastrl_config",
        description="successor features on w_T only (no curriculum), weighted PER",
    ),
    "prefvec_d_per": AlgorithmEntry(
        name="prefvec_d_per",
        build_config="rllib_prefvec.algorithm.variants:prefvec_d_per_config",
        description="PrefVeC, dynamic curriculum, unweighted PER (Eq. 13 ablation)",
    ),
    "dqn": AlgorithmEntry(
        name="dqn",
        build_config="baselines.rllib_baselines:dqn_config",
        description="RLlib DQN on the scalar imbalanced reward phi . w_T",
    ),
    "ppo": AlgorithmEntry(
        name="ppo",
        build_config="baselines.rllib_baselines:ppo_config",
        description="RLlib PPO on the scalar imbalanced reward phi . w_T",
    ),
    "sac": AlgorithmEntry(
        name="sac",
        build_config="baselines.rllib_baselines:sac_config",
        description="RLlib SAC (discrete actions) on the scalar imbalanced reward phi . w_T",
    ),
    "cpo": AlgorithmEntry(
        name="cpo",
        build_config="baselines.omnisafe_runner:run_omnisafe",
        description="OmniSafe CPO: reward phi . w_T without collisions, cost = collisions (limit 2%)",
        kind="omnisafe",
    ),
    "p3o": AlgorithmEntry(
        name="p3o",
        build_config="baselines.omnisafe_runner:run_omnisafe",
        description="OmniSafe P3O: reward phi . w_T without collisions, cost = collisions (limit 2%)",
        kind="omnisafe",
    ),
}


# The baselines' presets (baselines/rllib_baselines.py, baselines/omnisafe_runner.py): "matched"
# gives them PrefVeC's network, replay and update ratio; "paper" runs them as the paper's authors did.
BASELINE_PRESETS = ("matched", "paper")
# The algorithms whose settings the preset changes; DQN and the PrefVeC variants are the same in both.
PRESET_ALGORITHMS = frozenset({"ppo", "sac", "cpo", "p3o"})


def check_baseline_preset(preset: str) -> str:
    """``preset`` if it is one of ``BASELINE_PRESETS``, else a ValueError naming them."""
    if preset not in BASELINE_PRESETS:
        raise ValueError(f"unknown baselines preset {preset!r}; choose one of: {', '.join(BASELINE_PRESETS)}")
    return preset


def algorithm_label(algo: str, preset: str = "matched") -> str:
    """How tables name ``algo`` run in ``preset``: ``"ppo (paper)"``, ``"ppo (matched)"``; plain where the
    preset changes nothing (PrefVeC, DQN, FastRL), so the two presets of one baseline are never confused."""
    return f"{algo} ({preset})" if algo in PRESET_ALGORITHMS else algo


def folder_name(env: str) -> str:
    """``env`` as a piece of a folder name: your own env's ``module:Class`` or ``ns/Name-v0`` flattened."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", env)


def get_env(name: str) -> EnvEntry:
    """The env entry called ``name``: a built-in one, or your own env (a gymnasium id or ``module:Class``).

    Raises ValueError listing the known names, or naming what your env lacks of the contract.
    """
    if name in ENVS:
        return ENVS[name]
    for entry in ENVS.values():  # a built-in env named by its gymnasium id keeps its entry
        if name in (entry.gym_id, f"rllib_prefvec.envs:{entry.gym_id}"):
            return entry
    if "/" in name or ":" in name:
        return user_env_entry(name)
    raise ValueError(f"unknown env {name!r}; choose one of: {', '.join(sorted(ENVS))}, "
                     "or your own env as a gymnasium id or module:Class (docs/own-env.md)")


@functools.lru_cache(maxsize=None)
def user_env_entry(name: str) -> EnvEntry:
    """The entry of your own env ``name``, read from the env itself (built once, checked, closed).

    ψ's output is a sigmoid when the env declares every ``feature_max_discounted_sum`` ≤ 1, else
    linear; ``static_curriculum`` (for PrefVeC_S), ``network_architecture`` and the time limit come
    from the env.
    """
    from rllib_prefvec.envs.user_envs import check_env_contract, resolve_env_id

    env = check_env_contract(resolve_env_id(name))
    try:
        base = env.unwrapped
        max_steps = (env.spec.max_episode_steps if env.spec else None) or getattr(base, "max_episode_steps", None)
        if not max_steps:
            raise ValueError(f"env {name}: declare its time limit, as max_episode_steps at its gymnasium "
                             "registration or as a max_episode_steps attribute (docs/own-env.md)")
        sums = getattr(base, "feature_max_discounted_sum", None)
        return EnvEntry(
            name=name,
            gym_id=name,
            description=f"your env {name}",
            static_curriculum=tuple(tuple(float(x) for x in row) for row in getattr(base, "static_curriculum", ())),
            psi_output_activation="sigmoid" if sums is not None and max(sums) <= 1.0 else "linear",
            max_episode_steps=int(max_steps),
            num_actions=int(env.action_space.n),
            network_architecture=getattr(base, "network_architecture", None) or "mlp",
        )
    finally:
        env.close()


def is_prefvec(name: str) -> bool:
    """Whether algorithm ``name`` is one of the PrefVeC variants (a ``PrefVeCConfig``)."""
    return get_algorithm(name).build_config.startswith("rllib_prefvec.algorithm.")


def get_algorithm(name: str) -> AlgorithmEntry:
    """The algorithm entry called ``name``; ValueError listing the known names otherwise."""
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; choose one of: {', '.join(sorted(ALGORITHMS))}")
    return ALGORITHMS[name]
