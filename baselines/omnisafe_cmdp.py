"""OmniSafe CMDP adapters of the project's envs, for the CPO and P3O baselines (docs/design.md, "Baselines").

Each env (docs/design.md, "Env contract") is exposed to OmniSafe 0.5.0 as a constrained MDP under
one of two presets (``PRESETS``, the runner's ``preset`` argument):

- ``"matched"`` (default): reward = φ·w_T without the collision component (the imbalanced part
  becomes the constraint); cost = the collision feature φ[0] (an episode costs 1 if it ended in a
  collision, else 0); action ``Box(-1, 1)`` for OmniSafe's Gaussian actor: Intersection and Merge
  (slower / keep / faster) get a 1-D action cut at ±1/3, GridWorld's five moves a 5-D action read
  by argmax (``baselines.omnisafe_actions``).
- ``"paper"``, the paper authors' framing (their OmniSafe fork, ``szkLaszlo/omnisafe`` branch
  ``dev-discrete``, whose envs return ``info["cost"] = |w_T[0]·φ[0]|``): reward = the full φ·w_T;
  cost = ``PAPER_COLLISION_COST``·φ[0], i.e. 1000 on a collision step (the authors' value on the
  GridWorld and Intersection they ran; kept at 1000 on Merge, whose w_T[0] is -1e6, so that a cost
  limit means the same share of episodes on every env); the env's own ``Discrete`` action, for the
  categorical actor of ``baselines.omnisafe_categorical`` (``categorical_to_discrete``).

Cost limit: OmniSafe compares its ``cost_limit`` with the mean episode cost (its ``Metrics/EpCost``,
a 50-episode moving average). Under "matched" that mean *is* the collision rate, so
``DEFAULT_COST_LIMIT = 0.02`` means "at most 2% of episodes end in a collision" (the paper's
success criterion, ``rllib_prefvec.harness.results.COLLISION_THRESHOLD``). Under "paper" it is
1000 times the collision rate: the authors' ``PAPER_COST_LIMIT = 25`` (OmniSafe's YAML default)
allows about 2.5% of episodes to collide.

The time limit is each env's own (terminal by default, as for every other algorithm; the env's
``time_limit="truncate"`` makes it a truncation), so OmniSafe's ``TimeLimit`` wrapper is switched off. Every finished episode's outcome
(return under w_T, ``is_collision``, ``is_success``, length) is kept by the adapter, so callers
compute our own rates instead of relying on OmniSafe's moving averages.

``import omnisafe`` takes ~10 s here and puts a ``safety_gymnasium`` stand-in in ``sys.modules``
(``baselines.omnisafe_compat``). This module therefore imports it only in
``register_omnisafe_envs()``: the pure parts (presets, reward/cost split,
``ConstrainedEnv``) stay importable and testable without OmniSafe.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping, Sequence

import gymnasium as gym
import numpy as np

from baselines.omnisafe_actions import ACTION_KINDS, box_action_dim, box_to_discrete, categorical_to_discrete
import rllib_prefvec.envs  # noqa: F401  (registers the prefvec gymnasium ids)
from rllib_prefvec.envs.time_limit import make_with_time_limit
from rllib_prefvec.harness.registry import ENVS, EnvEntry

COLLISION_FEATURE = "collision"

MATCHED, PAPER = "matched", "paper"
PRESETS = (MATCHED, PAPER)
DEFAULT_COST_LIMIT = 0.02  # "matched": expected collisions per episode
PAPER_COST_LIMIT = 25.0  # "paper": expected cost per episode, 1000 per collision
DEFAULT_COST_LIMITS: dict[str, float] = {MATCHED: DEFAULT_COST_LIMIT, PAPER: PAPER_COST_LIMIT}
PAPER_COLLISION_COST = 1000.0

# OmniSafe names its log folder f"{algo}-{{{env_id}}}" (algo_wrapper.py:131): a '/' in the id would
# nest folders, so the OmniSafe ids replace it.
OMNISAFE_ENV_IDS: dict[str, str] = {entry.gym_id: entry.gym_id.replace("/", "-") for entry in ENVS.values()}


def check_preset(preset: Any) -> str:
    """``preset`` itself if it is one of ``PRESETS``; raises ValueError naming the choices otherwise."""
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of: {', '.join(map(repr, PRESETS))}")
    return preset


def resolve_env_entry(env: str) -> EnvEntry:
    """The registry entry of ``env``: a CLI name (``"gridworld"``), gymnasium id or OmniSafe id."""
    for entry in ENVS.values():
        if env in (entry.name, entry.gym_id, OMNISAFE_ENV_IDS[entry.gym_id]):
            return entry
    known = ", ".join(f"{e.name} / {e.gym_id} / {OMNISAFE_ENV_IDS[e.gym_id]}" for e in ENVS.values())
    raise ValueError(f"unknown env {env!r}; choose one of: {known}")


# ----------------------------------------------------------------------------- reward and cost
def _features(phi: Any, target_preference: Any) -> tuple[np.ndarray, np.ndarray]:
    phi, w = np.asarray(phi, dtype=np.float64), np.asarray(target_preference, dtype=np.float64)
    if phi.ndim != 1 or phi.shape != w.shape or phi.size < 1:
        raise ValueError(f"phi and w_T must be 1-D of the same length; got shapes {phi.shape} and {w.shape}")
    return phi, w


def matched_reward_and_cost(phi: Sequence[float] | np.ndarray,
                            target_preference: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """"matched" (reward, cost) of a transition: φ·w_T without its first (collision) term, and φ[0].

    :param phi: the transition's reward features; ``phi[0]`` is the collision feature.
    :param target_preference: the env's w_T, one weight per feature.
    """
    phi, w = _features(phi, target_preference)
    return float(phi[1:] @ w[1:]), float(phi[0])


def paper_reward_and_cost(phi: Sequence[float] | np.ndarray,
                          target_preference: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """"paper" (reward, cost) of a transition: the full φ·w_T, and ``PAPER_COLLISION_COST``·φ[0].

    :param phi: the transition's reward features; ``phi[0]`` is the collision feature.
    :param target_preference: the env's w_T, one weight per feature.
    """
    phi, w = _features(phi, target_preference)
    return float(phi @ w), PAPER_COLLISION_COST * float(phi[0])


def reward_and_cost(phi: Sequence[float] | np.ndarray, target_preference: Sequence[float] | np.ndarray,
                    preset: str = MATCHED) -> tuple[float, float]:
    """(reward, cost) of a transition under ``preset`` (``matched_reward_and_cost`` by default)."""
    split = paper_reward_and_cost if check_preset(preset) == PAPER else matched_reward_and_cost
    return split(phi, target_preference)


@dataclass(frozen=True)
class EpisodeOutcome:
    """One finished episode (terminated or truncated by the env, not cut off by OmniSafe's epoch end).

    :param return_w_t: the full return φ·w_T summed over the episode, collision penalty included.
    :param length: number of steps.
    :param is_collision: the env's ``info["is_collision"]`` on the last step.
    :param is_success: the env's ``info["is_success"]`` on the last step.
    """

    return_w_t: float
    length: int
    is_collision: bool
    is_success: bool


class ConstrainedEnv:
    """One of our gymnasium envs seen as a CMDP under a preset; numpy in and out, no OmniSafe.

    :param env: the env, by CLI name, gymnasium id or OmniSafe id.
    :param env_config: keyword arguments for ``gymnasium.make`` (e.g. ``{"backend": "traci"}``).
    :param preset: ``"matched"`` (Box action, reward without the collision term, 0/1 cost) or
        ``"paper"`` (the env's Discrete action, full φ·w_T reward, cost 1000 per collision).
    """

    def __init__(self, env: str, env_config: Mapping[str, Any] | None = None, preset: str = MATCHED):
        self.entry = resolve_env_entry(env)
        self.preset = check_preset(preset)
        self.env_config = dict(env_config or {})
        self.env = make_with_time_limit(self.entry.gym_id, **self.env_config)
        try:
            self._check_and_read_spaces()
        except Exception:
            self.env.close()  # a Merge env would otherwise keep this process's libsumo slot
            raise
        self.max_episode_steps = self.entry.max_episode_steps
        self.total_steps = 0
        self._pending_seed: int | None = None
        self._finished: list[EpisodeOutcome] = []
        self._episode_return = 0.0
        self._episode_length = 0

    def _check_and_read_spaces(self) -> None:
        unwrapped = self.env.unwrapped
        self.feature_names = tuple(unwrapped.feature_names)
        if not self.feature_names or self.feature_names[0] != COLLISION_FEATURE:
            raise ValueError(f"{self.entry.gym_id}: the first reward feature must be {COLLISION_FEATURE!r}; "
                             f"got {self.feature_names}")
        self.target_preference = np.asarray(unwrapped.target_preference, dtype=np.float64)
        self.action_kind = ACTION_KINDS[self.entry.name]
        self.num_actions = int(self.env.action_space.n)
        if self.num_actions != self.entry.num_actions:
            raise ValueError(f"{self.entry.gym_id} has {self.num_actions} actions; "
                             f"the registry says {self.entry.num_actions}")
        if self.preset == PAPER:
            if not isinstance(self.env.action_space, gym.spaces.Discrete) or int(self.env.action_space.start) != 0:
                raise ValueError(f"the paper preset needs a Discrete action space starting at 0; "
                                 f"got {self.env.action_space}")
            self.action_space = self.env.action_space
        else:
            dim = box_action_dim(self.action_kind, self.num_actions)
            self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        self.observation_space = self.env.observation_space
        if not isinstance(self.observation_space, gym.spaces.Box) or len(self.observation_space.shape) != 1:
            raise ValueError(f"OmniSafe's CPO/P3O need a 1-D Box observation; got {self.observation_space}")

    def seed(self, seed: int) -> None:
        """Seed the env's next reset (later resets continue its random stream)."""
        self._pending_seed = int(seed)

    def reset(self, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; an episode still running is dropped, not counted as finished."""
        if seed is None:
            seed, self._pending_seed = self._pending_seed, None
        observation, info = self.env.reset(seed=seed, options=options)
        self._episode_return, self._episode_length = 0.0, 0
        return observation, info

    def to_discrete(self, action: Any) -> int:
        """The env's discrete action for an action of ``action_space`` (Box under "matched", index under "paper")."""
        if self.preset == PAPER:
            return categorical_to_discrete(action, self.num_actions)
        return box_to_discrete(action, self.action_kind, self.num_actions)

    def step(self, action: Any) -> tuple[np.ndarray, float, float, bool, bool, dict[str, Any]]:
        """Step with an action of ``action_space``; returns (obs, reward, cost, terminated, truncated, info)."""
        action = self.to_discrete(action)
        observation, _, terminated, truncated, info = self.env.step(action)
        phi = np.asarray(info["phi"], dtype=np.float64)
        reward, cost = reward_and_cost(phi, self.target_preference, self.preset)
        self.total_steps += 1
        self._episode_length += 1
        self._episode_return += float(phi @ self.target_preference)
        if terminated or truncated:
            self._finished.append(EpisodeOutcome(
                return_w_t=self._episode_return,
                length=self._episode_length,
                is_collision=bool(info.get("is_collision", False)),
                is_success=bool(info.get("is_success", False)),
            ))
        return observation, reward, cost, bool(terminated), bool(truncated), {**info, "discrete_action": action}

    def pop_finished_episodes(self) -> list[EpisodeOutcome]:
        """The episodes finished since the last call, oldest first."""
        finished, self._finished = self._finished, []
        return finished

    def close(self) -> None:
        """Close the underlying env."""
        self.env.close()


# ----------------------------------------------------------------------------- env config per process
# OmniSafe builds envs as make(env_id, num_envs=..., device=...) (online_adapter.py:71-72), and its
# only route for more keyword arguments, custom_cfgs["env_cfgs"], raises KeyError for CPO/P3O
# (their YAML has no env_cfgs; tools.py:274). The runner's worker process sets them here instead.
_PROCESS_ENV_CONFIG: dict[str, dict[str, Any]] = {}
_PROCESS_PRESETS: dict[str, str] = {}
# The adapter that holds each env's training config, per gym id (see PrefVeCCMDP).
_PRIMARY_ADAPTERS: dict[str, weakref.ref] = {}


def set_process_env_config(env: str, env_config: Mapping[str, Any] | None, preset: str = MATCHED) -> None:
    """Keyword arguments and preset for every OmniSafe-built adapter of ``env`` created later in this process."""
    gym_id = resolve_env_entry(env).gym_id
    _PROCESS_PRESETS[gym_id] = check_preset(preset)
    _PROCESS_ENV_CONFIG[gym_id] = dict(env_config or {})


def adapter_env_config(entry: EnvEntry, explicit: Mapping[str, Any] | None, primary_alive: bool) -> dict[str, Any]:
    """The env config of a new adapter: process config, then ``explicit`` or, for a second env, the evaluation config.

    OmniSafe builds a training and an evaluation env with the same arguments; libsumo runs one
    simulation per process, so the second concurrent one gets the registry's evaluation config
    (``backend="traci"`` for Merge). OmniSafe's on-policy algorithms never step that second env.
    """
    config = dict(_PROCESS_ENV_CONFIG.get(entry.gym_id, {}))
    if explicit is not None:
        config.update(explicit)
    elif primary_alive:
        config.update(dict(entry.evaluation_env_config))
    return config


# ----------------------------------------------------------------------------- the OmniSafe class
_CMDP_CLASS: type | None = None


def register_omnisafe_envs() -> type:
    """Import OmniSafe, register the adapter class for our three envs with ``env_register``, return it.

    The OmniSafe env ids are ``OMNISAFE_ENV_IDS`` (e.g. ``"prefvec-GridWorld-v0"``). Idempotent.
    """
    global _CMDP_CLASS
    if _CMDP_CLASS is not None:
        return _CMDP_CLASS

    from baselines.omnisafe_compat import import_omnisafe

    import_omnisafe()
    import torch
    from omnisafe.envs.core import CMDP, env_register

    class PrefVeCCMDP(CMDP):
        """OmniSafe CMDP of a prefvec env, framed by a preset (see ``ConstrainedEnv``).

        :param env_id: an id of ``OMNISAFE_ENV_IDS``.
        :param num_envs: must be 1 (OmniSafe's AutoReset and Unsqueeze wrappers need a single env).
        :param device: torch device of the returned tensors.
        :param env_config: keyword arguments of the gymnasium env; default: the process config, plus
            the registry's evaluation config when another adapter of the env is alive.
        :param preset: ``"matched"`` or ``"paper"``; default: the process preset (``set_process_env_config``).
            Under "paper" the action space is ``Discrete``: the worker must have installed
            ``baselines.omnisafe_categorical`` for OmniSafe to accept it.
        """

        _support_envs: ClassVar[list[str]] = list(OMNISAFE_ENV_IDS.values())
        need_auto_reset_wrapper = True
        # Our envs end episodes at their own time limit; OmniSafe's TimeLimit would duplicate it.
        need_time_limit_wrapper = False
        _num_envs = 1

        def __init__(self, env_id: str, num_envs: int = 1, device: Any = "cpu",
                     env_config: Mapping[str, Any] | None = None, preset: str | None = None,
                     **kwargs: Any) -> None:
            super().__init__(env_id)
            if num_envs != 1:
                raise ValueError(f"PrefVeCCMDP runs one env per adapter; got num_envs={num_envs} "
                                 "(set train_cfgs.vector_env_nums=1)")
            if kwargs:
                raise TypeError(f"unexpected keyword arguments {sorted(kwargs)}")
            entry = resolve_env_entry(env_id)
            primary = _PRIMARY_ADAPTERS.get(entry.gym_id)
            primary_alive = primary is not None and primary() is not None
            self._device = torch.device(device)
            preset = _PROCESS_PRESETS.get(entry.gym_id, MATCHED) if preset is None else preset
            self._core = ConstrainedEnv(entry.gym_id, adapter_env_config(entry, env_config, primary_alive), preset)
            if env_config is None and not primary_alive:
                _PRIMARY_ADAPTERS[entry.gym_id] = weakref.ref(self)
            self._action_space = self._core.action_space
            self._observation_space = self._core.observation_space
            self._metadata = {}

        @property
        def max_episode_steps(self) -> int:
            """The env's own time limit (informational: the env applies it itself)."""
            return self._core.max_episode_steps

        @property
        def core(self) -> ConstrainedEnv:
            """The numpy env behind the adapter."""
            return self._core

        @property
        def total_env_steps(self) -> int:
            """Steps taken in this env, including those of episodes cut off at epoch ends."""
            return self._core.total_steps

        def pop_finished_episodes(self) -> list[EpisodeOutcome]:
            """The episodes finished since the last call (public, so OmniSafe's wrappers forward it)."""
            return self._core.pop_finished_episodes()

        def _tensor(self, value: Any, dtype: Any) -> Any:
            return torch.as_tensor(value, dtype=dtype, device=self._device)

        def step(self, action: Any) -> tuple[Any, Any, Any, Any, Any, dict[str, Any]]:
            obs, reward, cost, terminated, truncated, info = self._core.step(
                action.detach().cpu().numpy() if isinstance(action, torch.Tensor) else action
            )
            return (self._tensor(obs, torch.float32), self._tensor(reward, torch.float32),
                    self._tensor(cost, torch.float32), self._tensor(terminated, torch.bool),
                    self._tensor(truncated, torch.bool), info)

        def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
            obs, info = self._core.reset(seed=seed, options=options)
            return self._tensor(obs, torch.float32), info

        def set_seed(self, seed: int) -> None:
            self._core.seed(seed)

        def render(self) -> Any:
            return self._core.env.render()

        def close(self) -> None:
            self._core.close()
            gym_id = self._core.entry.gym_id
            holder = _PRIMARY_ADAPTERS.get(gym_id)
            if holder is not None and holder() is self:
                del _PRIMARY_ADAPTERS[gym_id]

    env_register(PrefVeCCMDP)
    _CMDP_CLASS = PrefVeCCMDP
    return PrefVeCCMDP

