"""PrefVeC end to end on a real local Ray: learning, curriculum switches, checkpoints, Tune, variants."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from ray import tune
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.core import DEFAULT_MODULE_ID

from rllib_prefvec import PrefVeC, PrefVeCConfig
from rllib_prefvec.cli import EXIT_OK, main
from tests.chain_env import CHAIN_ID, LEFT, ONE_STEP_ID, RIGHT, chain_successor_features

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def two_cpu_ray():
    import ray

    ray.init(num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()


def learner_module(algo):
    return algo.learner_group._learner.module[DEFAULT_MODULE_ID].unwrapped()


def train_until(algo, episodes):
    while True:
        result = algo.train()
        if result["env_runners"]["num_episodes_lifetime"] >= episodes:
            return result


def test_learned_successor_features_match_the_closed_form_on_a_chain(two_cpu_ray):
    gamma = 0.9
    config = (
        PrefVeCConfig()
        .environment(CHAIN_ID)
        .curriculum(mode="none", budget_episodes=250)
        .training(gamma=gamma, num_steps_sampled_before_learning_starts=100)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        train_until(algo, 250)
        psi = learner_module(algo).psi(torch.eye(4))[0].detach().numpy()  # (state, action, feature)
    finally:
        algo.stop()
    truth = chain_successor_features(gamma)  # psi of the optimal always-right policy
    assert np.abs(psi - truth).max() < 0.1, np.round(psi - truth, 3)
    greedy = (psi @ np.array([-1.0, 1.0])).argmax(axis=-1)
    assert greedy.tolist() == [RIGHT] * 4
    assert abs(truth[0, LEFT, 0] - 1.0) < 1e-12  # the collision pair really is in the truth


def static_gridworld_config(budget=240, tasks=((0.0, 1.0), (-2.0, 1.0), (-1000.0, 1.0))):
    return (
        PrefVeCConfig()
        .environment("prefvec/GridWorld-v0")
        .curriculum(mode="static", preferences=[list(t) for t in tasks], budget_episodes=budget)
        .training(num_steps_sampled_before_learning_starts=64, updates_per_episode=1)
        .debugging(seed=1)
    )


def test_a_task_switch_restarts_epsilon_clears_the_buffer_and_freezes_the_head(two_cpu_ray):
    algo = static_gridworld_config().build_algo()
    try:
        module = learner_module(algo)
        while algo.curriculum_state()["task"] == 0:
            before = algo.local_replay_buffer.get_num_timesteps()
            epsilon_before = float(module.epsilon)
            algo.training_step()
        # Right after the switching training_step:
        assert algo.local_replay_buffer.get_num_timesteps() == 0 < before
        assert float(module.epsilon) == pytest.approx(0.5) and epsilon_before < 0.5
        assert int(module.active_task) == 1
        frozen = [p[0].detach().clone() for p in module.psi_net.parameters()]
        copied = [p[1].detach().clone() for p in module.psi_net.parameters()]
        assert all(torch.equal(a, b) for a, b in zip(frozen, copied))
        steps = 0
        while steps < 40 and algo.curriculum_state()["task"] == 1:
            algo.training_step()
            steps += 1
        assert steps >= 5
        # The finished head did not move while the active one trained.
        assert all(torch.equal(a, p[0]) for a, p in zip(frozen, module.psi_net.parameters()))
        assert not all(torch.equal(a, p[1]) for a, p in zip(copied, module.psi_net.parameters()))
        # The env runner acts with the learner's curriculum state after the weight sync.
        runner_module = algo.env_runner.module
        assert int(runner_module.active_task) == int(module.active_task)
        assert torch.equal(runner_module.preferences, module.preferences)
    finally:
        algo.stop()


def test_checkpoint_mid_curriculum_restores_task_preferences_epsilon_and_frozen_heads(two_cpu_ray, tmp_path):
    algo = static_gridworld_config(budget=900).build_algo()  # tasks long enough for one more iteration
    try:
        while algo.curriculum_state()["task"] == 0:
            algo.train()
        saved_state = algo.curriculum_state()
        module = learner_module(algo)
        saved_heads = [p.detach().clone() for p in module.psi_net.parameters()]
        saved_epsilon = float(module.epsilon)
        algo.save_to_path(str(tmp_path / "checkpoint"))
    finally:
        algo.stop()

    restored = Algorithm.from_checkpoint(str(tmp_path / "checkpoint"))
    try:
        assert restored.curriculum_state() == saved_state
        module = learner_module(restored)
        assert int(module.active_task) == saved_state["task"] == 1
        assert float(module.epsilon) == saved_epsilon
        assert all(torch.equal(a, b) for a, b in zip(saved_heads, module.psi_net.parameters()))
        restored.train()  # continues on the same task; the finished head does not move
        assert restored.curriculum_state()["task"] == 1
        assert all(torch.equal(a[0], p[0]) for a, p in zip(saved_heads, module.psi_net.parameters()))
    finally:
        restored.stop()


def test_the_learning_warm_up_counts_all_tasks_so_short_tasks_still_train(two_cpu_ray):
    # 3 tasks of 100 one-step episodes: no task's own buffer ever reaches the 150-step warm-up, but
    # the run does, during task 1; from then on every task trains once its buffer holds one batch.
    config = (
        PrefVeCConfig()
        .environment(ONE_STEP_ID)
        .curriculum(mode="static", preferences=[[0.0, 1.0], [-10.0, 1.0], [-1000.0, 1.0]], budget_episodes=300)
        .training(num_steps_sampled_before_learning_starts=150, train_batch_size=32, updates_per_episode=1)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        module = learner_module(algo)
        initial = [p.detach().clone() for p in module.psi_net.parameters()]
        largest_task_buffer = 0
        while algo.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"), default=0) < 300:
            algo.training_step()
            largest_task_buffer = max(largest_task_buffer, algo.local_replay_buffer.get_num_timesteps())
            if algo.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"), default=0) < 150:
                assert all(torch.equal(a[0], p[0]) for a, p in zip(initial, module.psi_net.parameters()))
        assert algo.curriculum_state()["task"] == 2 and largest_task_buffer < 150
        heads = [[p[k] for p in module.psi_net.parameters()] for k in range(3)]
    finally:
        algo.stop()
    # Head 0 never trained (its task ended before the warm-up); heads 1 and 2 moved off their copies.
    assert all(torch.equal(a, b) for a, b in zip(heads[0], [p[0] for p in initial]))
    assert not all(torch.equal(a, b) for a, b in zip(heads[1], heads[0]))
    assert not all(torch.equal(a, b) for a, b in zip(heads[2], heads[1]))


def test_tune_tuner_and_tune_run_both_train_prefvec(two_cpu_ray, tmp_path):
    config = static_gridworld_config(budget=1000)
    results = tune.Tuner(
        PrefVeC,
        param_space=config,
        run_config=tune.RunConfig(storage_path=str(tmp_path), stop={"training_iteration": 2}, verbose=0),
    ).fit()
    assert not results.errors and results[0].metrics["training_iteration"] == 2
    assert results[0].metrics["curriculum"]["task"] == 0

    analysis = tune.run(PrefVeC, config=config.to_dict(), stop={"training_iteration": 2},
                        storage_path=str(tmp_path), verbose=0)
    (trial,) = analysis.trials
    assert trial.status == "TERMINATED" and trial.last_result["training_iteration"] == 2


@pytest.mark.parametrize("variant", ["prefvec_d", "prefvec_s", "fastrl", "prefvec_d_per"])
def test_each_variant_trains_on_gridworld_with_two_env_runners(two_cpu_ray, tmp_path, variant, capsys):
    code = main(["train", "--env", "gridworld", "--algo", variant, "--episodes", "300", "--num-env-runners", "2",
                 "--storage", str(tmp_path), "--eval-interval", "150", "--eval-episodes", "5"])
    assert code == EXIT_OK, capsys.readouterr().err[-3000:]
    (result_file,) = Path(tmp_path).glob("*/*/result.json")
    last = json.loads(result_file.read_text().splitlines()[-1])
    assert last["episodes_total"] >= 300 and last["config"]["num_env_runners"] == 2
    curriculum = last["curriculum"]
    assert set(curriculum["w"]) == {"collision", "goal"}
    expected_tasks = {"prefvec_d": 6, "prefvec_s": 6, "fastrl": 1, "prefvec_d_per": 6}[variant]
    assert last["config"]["curriculum_mode"] == {"prefvec_s": "static", "fastrl": "none"}.get(variant, "dynamic")
    assert last["config"]["priority"] == ("unweighted" if variant == "prefvec_d_per" else "weighted")
    assert 0 <= curriculum["task"] < expected_tasks
    if variant == "fastrl":
        assert curriculum["w"] == {"collision": -1000.0, "goal": 1.0} and math.isnan(curriculum["changed_fraction"])
