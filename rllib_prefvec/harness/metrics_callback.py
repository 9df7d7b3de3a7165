"""Collision and success rates for any RLlib algorithm, training and evaluation (docs/design.md, "Result keys").

Env runners log each finished episode's outcome (from the env contract's ``info["is_collision"]``
and ``info["is_success"]``) and return as item series; the algorithm-side half turns those into
exact rates and the mean return over the same last ``window`` training episodes (RLlib's own
``env_runners/episode_return_mean`` smooths over other episodes) and over each evaluation round,
and puts the common result keys at the top of every Tune result:

``episodes_total``, ``env_steps_total``, ``collision_rate``, ``success_rate``,
``episode_return_mean`` and ``eval/{collision_rate, success_rate, episode_return_mean,
num_episodes, at_episodes}``.

Evaluation is scheduled in training episodes, not iterations, so that algorithms with very
different iteration sizes (DQN vs PPO) are evaluated at comparable points: once at the first
iteration, then every ``eval_interval_episodes``, and once more when ``budget_episodes`` is
reached. Between evaluations the ``eval/`` keys repeat the latest round; ``eval/at_episodes``
says when it was measured.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    EPISODE_RETURN_MEAN,
    EVALUATION_RESULTS,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    NUM_EPISODES_LIFETIME,
)

# Per-episode outcome codes and returns, logged by env runners under these keys.
OUTCOMES_KEY = "prefvec_episode_outcomes"
RETURNS_KEY = "prefvec_episode_returns"
OUTCOME_NONE, OUTCOME_COLLISION, OUTCOME_SUCCESS = 0, 1, 2

EPISODES_TOTAL = "episodes_total"
ENV_STEPS_TOTAL = "env_steps_total"
COLLISION_RATE = "collision_rate"
SUCCESS_RATE = "success_rate"
EVAL = "eval"

# RLlib builds its evaluation runners only when an evaluation interval is set. This interval is
# never reached, so evaluation runs only when EpisodeOutcomeMetrics asks for it.
EVALUATE_ON_DEMAND = 2**31 - 1


def episode_outcome(last_info: dict[str, Any]) -> int:
    """The outcome code of an episode from the info of its last step."""
    if last_info.get("is_collision", False):
        return OUTCOME_COLLISION
    if last_info.get("is_success", False):
        return OUTCOME_SUCCESS
    return OUTCOME_NONE


def outcome_rates(outcomes: Any) -> tuple[float, float]:
    """(collision rate, success rate) of a sequence of outcome codes; NaN when it is empty."""
    codes = np.asarray(list(outcomes), dtype=np.int64)
    if codes.size == 0:
        return float("nan"), float("nan")
    return float(np.mean(codes == OUTCOME_COLLISION)), float(np.mean(codes == OUTCOME_SUCCESS))


def _pop_series(env_runner_results: dict[str, Any], key: str) -> list[float]:
    """Remove a per-episode series from an env-runner result dict and return it as a list."""
    items = env_runner_results.pop(key, None)
    if items is None:
        return []
    # A series that holds a single episode's value comes back as that item, not as a list.
    series = [items] if np.isscalar(items) else list(items)
    return [item for item in series if not (isinstance(item, float) and np.isnan(item))]


def _pop_outcomes(env_runner_results: dict[str, Any]) -> tuple[list[int], list[float]]:
    """Remove the outcome and return series from an env-runner result dict; returns both."""
    outcomes = [int(item) for item in _pop_series(env_runner_results, OUTCOMES_KEY)]
    returns = [float(item) for item in _pop_series(env_runner_results, RETURNS_KEY)]
    return outcomes, returns


def _mean(values: Any) -> float:
    values = list(values)
    return float(np.mean(values)) if values else float("nan")


class EpisodeOutcomeMetrics(RLlibCallback):
    """Reports collision/success rates and schedules evaluation by training episodes.

    Use with any RLlib algorithm on an env that follows the contract of docs/design.md ("Env contract"); pass
    arguments with ``functools.partial`` (RLlib instantiates callbacks without arguments).
    For evaluation set ``config.evaluation(evaluation_interval=EVALUATE_ON_DEMAND, ...)``.

    Args:
        window: number of most recent training episodes the training rates are computed over.
        eval_interval_episodes: evaluate every this many training episodes (None: never).
        budget_episodes: the run's episode budget; evaluation also runs once when it is reached.
    """

    def __init__(
        self,
        window: int = 100,
        eval_interval_episodes: int | None = 500,
        budget_episodes: int | None = None,
    ):
        super().__init__()
        if window < 1:
            raise ValueError(f"window must be >= 1; got {window}")
        if eval_interval_episodes is not None and eval_interval_episodes < 1:
            raise ValueError(f"eval_interval_episodes must be >= 1 or None; got {eval_interval_episodes}")
        self.window = window
        self.eval_interval_episodes = eval_interval_episodes
        self.budget_episodes = budget_episodes
        self._recent_outcomes: deque[int] = deque(maxlen=window)
        self._recent_returns: deque[float] = deque(maxlen=window)
        self._next_eval_at = 0
        self._final_eval_done = False
        self._latest_eval: dict[str, float] = {}

    # Checkpoints: RLlib does not checkpoint callbacks, so the harness stores this beside them.
    def get_state(self) -> dict[str, Any]:
        """The training window and the evaluation schedule, as JSON-serialisable values."""
        return {
            "recent_outcomes": list(self._recent_outcomes),
            "recent_returns": list(self._recent_returns),
            "next_eval_at": self._next_eval_at,
            "final_eval_done": self._final_eval_done,
            "latest_eval": dict(self._latest_eval),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Continue from ``get_state()``'s values: the same window, the next evaluation where it was due."""
        self._recent_outcomes = deque(state["recent_outcomes"], maxlen=self.window)
        self._recent_returns = deque(state["recent_returns"], maxlen=self.window)
        self._next_eval_at = int(state["next_eval_at"])
        self._final_eval_done = bool(state["final_eval_done"])
        self._latest_eval = dict(state["latest_eval"])

    # Env-runner side.
    def on_episode_end(self, *, episode, metrics_logger=None, **kwargs) -> None:
        if metrics_logger is None:
            return
        metrics_logger.log_value(
            OUTCOMES_KEY, episode_outcome(episode.get_infos(-1)), reduce="item_series"
        )
        metrics_logger.log_value(RETURNS_KEY, float(episode.get_return()), reduce="item_series")

    # Algorithm side.
    def on_train_result(self, *, algorithm, result: dict[str, Any], **kwargs) -> None:
        runners = result.get(ENV_RUNNER_RESULTS, {})
        outcomes, returns = _pop_outcomes(runners)
        self._recent_outcomes.extend(outcomes)
        self._recent_returns.extend(returns)
        # Evaluation outcomes that an on-demand evaluate() left in the metrics since last time.
        _pop_outcomes(result.get(EVALUATION_RESULTS, {}).get(ENV_RUNNER_RESULTS, {}))

        episodes_total = int(runners.get(NUM_EPISODES_LIFETIME, 0))
        result[EPISODES_TOTAL] = episodes_total
        result[ENV_STEPS_TOTAL] = int(runners.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0))
        result[COLLISION_RATE], result[SUCCESS_RATE] = outcome_rates(self._recent_outcomes)
        result[EPISODE_RETURN_MEAN] = _mean(self._recent_returns)

        if self._evaluation_due(episodes_total, algorithm):
            self._latest_eval = self._evaluate(algorithm, episodes_total)
        result[EVAL] = dict(self._latest_eval) or _empty_eval()

    def _evaluation_due(self, episodes_total: int, algorithm) -> bool:
        if algorithm.eval_env_runner_group is None:
            return False
        reached_budget = self.budget_episodes is not None and episodes_total >= self.budget_episodes
        if reached_budget and not self._final_eval_done:
            self._final_eval_done = True
            return True
        if self.eval_interval_episodes is None or episodes_total < self._next_eval_at:
            return False
        self._next_eval_at = (episodes_total // self.eval_interval_episodes + 1) * self.eval_interval_episodes
        return True

    @staticmethod
    def _evaluate(algorithm, episodes_total: int) -> dict[str, float]:
        runners = algorithm.evaluate().get(ENV_RUNNER_RESULTS, {})
        outcomes, returns = _pop_outcomes(runners)
        collision_rate, success_rate = outcome_rates(outcomes)
        return {
            COLLISION_RATE: collision_rate,
            SUCCESS_RATE: success_rate,
            EPISODE_RETURN_MEAN: _mean(returns),
            "num_episodes": len(outcomes),
            "at_episodes": episodes_total,
        }


def _empty_eval() -> dict[str, float]:
    nan = float("nan")
    return {COLLISION_RATE: nan, SUCCESS_RATE: nan, EPISODE_RETURN_MEAN: nan, "num_episodes": 0, "at_episodes": -1}
