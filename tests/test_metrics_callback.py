"""The outcome bookkeeping and the episode-based evaluation schedule of EpisodeOutcomeMetrics."""

import math

import numpy as np
import pytest

from rllib_prefvec.harness.metrics_callback import (
    OUTCOME_COLLISION,
    OUTCOME_NONE,
    OUTCOME_SUCCESS,
    OUTCOMES_KEY,
    RETURNS_KEY,
    EpisodeOutcomeMetrics,
    episode_outcome,
    outcome_rates,
)


def test_episode_outcome_reads_the_contract_flags():
    assert episode_outcome({"is_collision": True, "is_success": False}) == OUTCOME_COLLISION
    assert episode_outcome({"is_collision": False, "is_success": True}) == OUTCOME_SUCCESS
    assert episode_outcome({"is_collision": False, "is_success": False}) == OUTCOME_NONE
    assert episode_outcome({}) == OUTCOME_NONE


def test_outcome_rates():
    assert outcome_rates([1, 1, 2, 0]) == (0.5, 0.25)
    collision, success = outcome_rates([])
    assert math.isnan(collision) and math.isnan(success)


class FakeAlgorithm:
    """Stands in for an RLlib Algorithm: evaluation returns `eval_outcomes` each call."""

    def __init__(self, eval_outcomes):
        self.eval_env_runner_group = object()
        self.eval_outcomes = eval_outcomes
        self.evaluations = 0

    def evaluate(self):
        self.evaluations += 1
        return {"env_runners": {OUTCOMES_KEY: list(self.eval_outcomes), RETURNS_KEY: returns_of(self.eval_outcomes),
                                "episode_return_mean": 123.0}}


def returns_of(outcomes):
    """GridWorld-like returns: -1000 for a collision, 1 for a success, 0 otherwise."""
    return [{OUTCOME_COLLISION: -1000.0, OUTCOME_SUCCESS: 1.0}.get(o, 0.0) for o in outcomes]


def train_result(outcomes, episodes_lifetime):
    # RLlib's own smoothed return (123) covers other episodes; the callback must not report it.
    return {"env_runners": {OUTCOMES_KEY: list(outcomes), RETURNS_KEY: returns_of(outcomes),
                            "num_episodes_lifetime": episodes_lifetime,
                            "num_env_steps_sampled_lifetime": 10 * episodes_lifetime,
                            "episode_return_mean": 123.0}}


def test_training_rates_cover_exactly_the_last_window_episodes():
    callback = EpisodeOutcomeMetrics(window=4, eval_interval_episodes=None)
    algorithm = FakeAlgorithm([])
    result = train_result([OUTCOME_COLLISION] * 3, 3)
    callback.on_train_result(algorithm=algorithm, result=result)
    assert (result["collision_rate"], result["success_rate"]) == (1.0, 0.0)
    assert OUTCOMES_KEY not in result["env_runners"] and RETURNS_KEY not in result["env_runners"]
    result = train_result([OUTCOME_SUCCESS, OUTCOME_SUCCESS, OUTCOME_NONE], 6)
    callback.on_train_result(algorithm=algorithm, result=result)
    # window of 4: collision, success, success, none
    assert (result["collision_rate"], result["success_rate"]) == (0.25, 0.5)
    assert result["episodes_total"] == 6 and result["env_steps_total"] == 60
    assert result["episode_return_mean"] == (-1000.0 + 1.0 + 1.0 + 0.0) / 4  # the same 4 episodes


def test_evaluation_runs_first_then_every_interval_then_at_the_budget():
    callback = EpisodeOutcomeMetrics(eval_interval_episodes=100, budget_episodes=250)
    algorithm = FakeAlgorithm([OUTCOME_SUCCESS, OUTCOME_COLLISION, OUTCOME_SUCCESS, OUTCOME_SUCCESS])
    evaluated_at = []
    for episodes in [30, 90, 120, 180, 240, 260, 300]:
        before = algorithm.evaluations
        result = train_result([OUTCOME_NONE], episodes)
        callback.on_train_result(algorithm=algorithm, result=result)
        if algorithm.evaluations > before:
            evaluated_at.append(episodes)
        assert result["eval"]["at_episodes"] == evaluated_at[-1]
    assert evaluated_at == [30, 120, 240, 260, 300]  # 260: the budget; 300: the interval again
    assert result["eval"]["collision_rate"] == 0.25 and result["eval"]["success_rate"] == 0.75
    assert result["eval"]["num_episodes"] == 4 and result["eval"]["episode_return_mean"] == (-1000.0 + 3.0) / 4


def test_without_evaluation_runners_eval_keys_are_nan_not_missing():
    callback = EpisodeOutcomeMetrics()
    algorithm = FakeAlgorithm([])
    algorithm.eval_env_runner_group = None
    result = train_result([OUTCOME_NONE], 1)
    callback.on_train_result(algorithm=algorithm, result=result)
    assert np.isnan(result["eval"]["success_rate"]) and algorithm.evaluations == 0


@pytest.mark.parametrize("kwargs", [{"window": 0}, {"eval_interval_episodes": 0}])
def test_bad_arguments_are_rejected(kwargs):
    with pytest.raises(ValueError):
        EpisodeOutcomeMetrics(**kwargs)


@pytest.mark.parametrize("outcomes", [[OUTCOME_SUCCESS], [OUTCOME_COLLISION, OUTCOME_NONE, OUTCOME_SUCCESS]])
def test_outcomes_survive_rllibs_metrics_pipeline_for_one_or_many_episodes(outcomes):
    # RLlib's compile step turns a one-item series into the bare item (long Merge episodes: one
    # episode per iteration); the callback must still count it.
    from ray.rllib.utils.metrics.metrics_logger import MetricsLogger

    runner_logger = MetricsLogger()
    for outcome, episode_return in zip(outcomes, returns_of(outcomes)):
        runner_logger.log_value(OUTCOMES_KEY, outcome, reduce="item_series")
        runner_logger.log_value(RETURNS_KEY, episode_return, reduce="item_series")
    root = MetricsLogger(root=True)
    root.aggregate([runner_logger.reduce()])
    compiled = root.compile()
    callback = EpisodeOutcomeMetrics(window=10, eval_interval_episodes=None)
    result = {"env_runners": {**compiled, "num_episodes_lifetime": len(outcomes)}}
    callback.on_train_result(algorithm=FakeAlgorithm([]), result=result)
    assert (result["collision_rate"], result["success_rate"]) == outcome_rates(outcomes)
    assert result["episode_return_mean"] == pytest.approx(np.mean(returns_of(outcomes)))
