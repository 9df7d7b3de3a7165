"""A categorical actor for OmniSafe 0.5.0's CPO and P3O on ``Discrete`` action spaces (the "paper" preset).

OmniSafe 0.5.0 builds only Gaussian / deterministic actors and assumes a 1-D ``Box`` action in a
few places. The paper authors patched those files in their fork (``szkLaszlo/omnisafe``, branch
``dev-discrete``: ``models/actor/categorical_actor.py``, ``actor_builder.py``, ``models/base.py``,
``common/buffer/base.py``, ``adapter/online_adapter.py``, ``envs/wrapper.py``, and the
``Train/PolicyStd`` logging of ``policy_gradient.py`` / ``ppo.py``). We leave OmniSafe's files
alone and add, through subclasses:

- ``CategoricalActor`` (an OmniSafe ``Actor``): logits from an MLP, a ``torch.distributions.Categorical``
  with batch shape ``(..., 1)``, argmax when deterministic;
- ``CategoricalActorBuilder`` (an ``ActorBuilder``): builds it for ``model_cfgs.actor_type = "discrete"``;
- ``CategoricalActionScale`` (an ``ActionScale``): passes a ``Discrete`` env's indices through
  unscaled and shows the agent side ``CategoricalIndexSpace(n)``, a one-coordinate integer ``Box``
  of the index. OmniSafe's Box-only code reads every shape from that space, which then matches the
  fork's: the buffers store actions as ``(size, 1)`` (``common/buffer/base.py:BaseBuffer``), and
  the V critics and ``Actor`` base accept it (``models/base.py``), the V critics ignoring it.

``install()`` rebinds two names inside the calling process, which must be the OmniSafe worker
(``baselines.omnisafe_runner``), before ``omnisafe.Agent`` is built; ``register_log_keys`` then
prepares the built algorithm's logger. Importing this module imports OmniSafe (~10 s, with the
``safety_gymnasium`` stand-in of ``baselines.omnisafe_compat``).

Why the ``(..., 1)`` batch shape: OmniSafe reduces distributions as if they were Gaussians over an
``act_dim``-vector. ``PolicyGradient._update`` (P3O's KL early stop) computes
``kl_divergence(old, new).sum(-1, keepdim=True).mean()`` and the Gaussian's ``log_prob`` sums over
the last axis. With one categorical per action coordinate, ``sum(-1)`` adds up that single
coordinate and ``mean()`` averages over the batch; a plain ``(batch,)``-shaped ``Categorical``
(the fork's) would make P3O's KL the batch *sum*. ``NaturalPG._fvp`` and the CPO / TRPO line
searches take ``kl.mean()``, the same either way.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn
from torch.distributions import Categorical

from baselines.omnisafe_compat import import_omnisafe

import_omnisafe()

from omnisafe.adapter import online_adapter  # noqa: E402
from omnisafe.envs.core import CMDP, Wrapper  # noqa: E402
from omnisafe.envs.wrapper import ActionScale  # noqa: E402
from omnisafe.models.actor.actor_builder import ActorBuilder  # noqa: E402
from omnisafe.models.actor_critic import actor_critic  # noqa: E402
from omnisafe.models.base import Actor  # noqa: E402
from omnisafe.utils.model import build_mlp_network  # noqa: E402

DISCRETE_ACTOR = "discrete"  # model_cfgs.actor_type of the categorical actor (the fork's name)
POLICY_STD_KEY = "Train/PolicyStd"


class CategoricalIndexSpace(spaces.Box):
    """The agent-side view of ``Discrete(n)``: one integer coordinate holding the action index.

    A ``Box`` so that OmniSafe's Box-only shape code accepts it; ``n`` tells the actor how many
    logits to output.

    :param n: number of discrete actions.
    """

    def __init__(self, n: int):
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"n must be a positive integer; got {n!r}")
        super().__init__(low=0, high=int(n) - 1, shape=(1,), dtype=np.int64)
        self.n = int(n)

    def __repr__(self) -> str:
        return f"CategoricalIndexSpace({self.n})"

    def __eq__(self, other: Any) -> bool:
        return isinstance(other, CategoricalIndexSpace) and other.n == self.n


def categorical_index_space(space: spaces.Space) -> CategoricalIndexSpace:
    """``space`` as a ``CategoricalIndexSpace``: from ``Discrete(n)`` (starting at 0) or itself."""
    if isinstance(space, CategoricalIndexSpace):
        return space
    if isinstance(space, spaces.Discrete) and int(space.start) == 0:
        return CategoricalIndexSpace(int(space.n))
    raise TypeError(f"a categorical actor needs Discrete(n) starting at 0 or CategoricalIndexSpace; got {space}")


class CategoricalActor(Actor):
    """OmniSafe actor of a categorical policy over ``n`` discrete actions.

    Same interface as OmniSafe's ``GaussianLearningActor`` (models/actor/gaussian_learning_actor.py):
    ``forward`` returns the distribution, ``predict`` an action of shape ``(..., 1)`` (a sample, or
    the most probable action when deterministic), ``log_prob`` the log-probability of an action
    under the distribution of the last ``forward`` / ``predict``, summed over the action coordinate.

    :param obs_space: 1-D ``Box`` observation space.
    :param act_space: ``Discrete(n)`` or ``CategoricalIndexSpace(n)``.
    :param hidden_sizes: hidden layer sizes of the logits MLP.
    :param activation: activation of the hidden layers.
    :param weight_initialization_mode: OmniSafe's weight initialisation name.
    """

    _current_dist: Categorical

    def __init__(self, obs_space: spaces.Box, act_space: spaces.Space, hidden_sizes: list[int],
                 activation: str = "relu", weight_initialization_mode: str = "kaiming_uniform") -> None:
        index_space = categorical_index_space(act_space)
        # Actor.__init__ (models/base.py) takes only 1-D Box spaces: give it the index view.
        super().__init__(obs_space, index_space, hidden_sizes, activation, weight_initialization_mode)
        self.num_actions = index_space.n
        self.logits: nn.Module = build_mlp_network(
            sizes=[self._obs_dim, *self._hidden_sizes, self.num_actions],
            activation=activation,
            weight_initialization_mode=weight_initialization_mode,
        )

    def _distribution(self, obs: torch.Tensor) -> Categorical:
        # One categorical per action coordinate: batch shape (..., 1), like the Gaussian's (..., act_dim).
        return Categorical(logits=self.logits(obs).unsqueeze(-2))

    def forward(self, obs: torch.Tensor) -> Categorical:
        """The action distribution at ``obs`` (kept for the next ``log_prob``)."""
        self._current_dist = self._distribution(obs)
        self._after_inference = True
        return self._current_dist

    def predict(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        """An action index per observation, shape ``(..., 1)``: the argmax when ``deterministic``, else a sample."""
        distribution = self.forward(obs)
        if deterministic:
            return distribution.logits.argmax(dim=-1)  # ties: the lowest index
        return distribution.sample()

    def log_prob(self, act: torch.Tensor) -> torch.Tensor:
        """Log-probability of ``act`` (indices of shape ``(..., 1)``, int or float) under the last distribution."""
        assert self._after_inference, "log_prob() should be called after predict() or forward()"
        self._after_inference = False
        return self._current_dist.log_prob(act.long()).sum(dim=-1)

    @property
    def std(self) -> float:
        """NaN: a categorical policy has no standard deviation.

        OmniSafe's ``PolicyGradient._loss_pi`` and ``PPO._loss_pi`` read ``actor.std`` for its
        ``Train/PolicyStd`` log entry (``register_log_keys`` registers that key).
        """
        return math.nan


class CategoricalActorBuilder(ActorBuilder):
    """OmniSafe's ``ActorBuilder`` (models/actor/actor_builder.py) plus ``actor_type="discrete"``.

    It also refuses any other actor type on a categorical action space, where a Gaussian would
    silently treat the action index as a continuous value.
    """

    def build_actor(self, actor_type: str) -> Actor:
        if actor_type == DISCRETE_ACTOR:
            return CategoricalActor(self._obs_space, self._act_space, self._hidden_sizes,
                                    activation=self._activation,
                                    weight_initialization_mode=self._weight_initialization_mode)
        if isinstance(self._act_space, (CategoricalIndexSpace, spaces.Discrete)):
            raise ValueError(f"a Discrete action space needs model_cfgs.actor_type={DISCRETE_ACTOR!r}; "
                             f"got {actor_type!r}")
        return super().build_actor(actor_type)


class CategoricalActionScale(ActionScale):
    """OmniSafe's ``ActionScale`` (envs/wrapper.py), which also wraps ``Discrete`` action spaces.

    ``OnlineAdapter._wrapper`` (adapter/online_adapter.py) wraps every env in ``ActionScale``, whose
    ``__init__`` asserts a ``Box``. For a ``Discrete`` env this wrapper shows the agent side the
    ``CategoricalIndexSpace`` and passes the actor's indices through unchanged; ``Box`` envs get
    ``ActionScale`` itself.
    """

    def __init__(self, env: CMDP, device: torch.device, low: float, high: float) -> None:
        self._categorical = isinstance(env.action_space, spaces.Discrete)
        if not self._categorical:
            super().__init__(env, device=device, low=low, high=high)
            return
        Wrapper.__init__(self, env=env, device=device)
        self._action_space = categorical_index_space(env.action_space)

    def step(self, action: torch.Tensor) -> tuple[torch.Tensor, ...]:
        if not self._categorical:
            return super().step(action)
        return Wrapper.step(self, action)


def install() -> None:
    """Let OmniSafe 0.5.0's on-policy algorithms build and train a ``CategoricalActor`` (this process only).

    Rebinds the names the OmniSafe modules look up when an ``omnisafe.Agent`` is built:

    - ``omnisafe.models.actor_critic.actor_critic.ActorBuilder`` → ``CategoricalActorBuilder``
      (``ActorCritic.__init__`` builds the actor from ``model_cfgs.actor_type``);
    - ``omnisafe.adapter.online_adapter.ActionScale`` → ``CategoricalActionScale``
      (``OnlineAdapter._wrapper`` wraps every env in it).

    Both subclasses defer to OmniSafe's class for ``Box`` spaces and other actor types. Idempotent.
    """
    actor_critic.ActorBuilder = CategoricalActorBuilder
    online_adapter.ActionScale = CategoricalActionScale


def register_log_keys(algo: Any) -> None:
    """Register ``Train/PolicyStd`` on a built algorithm's logger, where a categorical actor needs it.

    ``PolicyGradient._init_log`` (algorithms/on_policy/base/policy_gradient.py) registers that key
    only for ``actor_type="gaussian_learning"``, but its ``_loss_pi`` (and ``PPO._loss_pi``) store
    it for every actor, so the first update of any other actor fails ``Logger.store``'s check.
    Call before ``learn()``; the key logs the actor's ``std`` (NaN for ``CategoricalActor``).

    :param algo: the OmniSafe algorithm, ``omnisafe.Agent(...).agent``.
    """
    logger = algo.logger
    if POLICY_STD_KEY not in logger._current_row:  # Logger.store checks this dict (common/logger.py)
        logger.register_key(POLICY_STD_KEY)
