"""PrefVeC end to end on a real local Ray: learning, curriculum switches, checkpoints, Tune, variants."""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from ray import tune
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.core import DEFAULT_MODULE_ID

from rllib_prefvec import PrefVeC, PrefVeCConfig
from rllib_prefvec.constants import PHI
from rllib_prefvec.harness.cli import EXIT_OK, main
from tests.chain_env import CHAIN_ID, LEFT, ONE_STEP_ID, RIGHT, TRADE_OFF_ID, chain_successor_features

pytestmark = pytest.mark.integration


def learner_module(algo):
    return algo.learner_group._learner.module[DEFAULT_MODULE_ID].unwrapped()


def train_until(algo, episodes):
    while True:
        result = algo.train()
        if result["env_runners"]["num_episodes_lifetime"] >= episodes:
            return result


@pytest.mark.single_core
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


@pytest.mark.single_core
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
        frozen = [p.detach().clone() for p in module.task_parameters(0)]
        copied = [p.detach().clone() for p in module.task_parameters(1)]
        assert all(torch.equal(a, b) for a, b in zip(frozen, copied))
        steps = 0
        while steps < 40 and algo.curriculum_state()["task"] == 1:
            algo.training_step()
            steps += 1
        assert steps >= 5
        # The finished head did not move while the active one trained.
        assert all(torch.equal(a, p) for a, p in zip(frozen, module.task_parameters(0)))
        assert not all(torch.equal(a, p) for a, p in zip(copied, module.task_parameters(1)))
        # The env runner acts with the learner's curriculum state after the weight sync.
        runner_module = algo.env_runner.module
        assert int(runner_module.active_task) == int(module.active_task)
        assert torch.equal(runner_module.preferences, module.preferences)
        assert float(runner_module.epsilon) == float(module.epsilon) < 0.5  # decayed since the switch
    finally:
        algo.stop()


@pytest.mark.single_core
def test_checkpoint_mid_curriculum_restores_task_preferences_epsilon_and_frozen_heads(two_cpu_ray, tmp_path):
    algo = static_gridworld_config(budget=900).build_algo()  # tasks long enough for one more iteration
    try:
        while algo.curriculum_state()["task"] == 0:
            algo.train()
        saved_state = algo.curriculum_state()
        module = learner_module(algo)
        saved_heads = [p.detach().clone() for p in module.psi_net.parameters()]
        saved_head_0 = [p.detach().clone() for p in module.task_parameters(0)]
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
        assert all(torch.equal(a, p) for a, p in zip(saved_head_0, module.task_parameters(0)))
    finally:
        restored.stop()


@pytest.mark.single_core
def test_the_learning_warm_up_counts_all_tasks_so_short_tasks_still_train(two_cpu_ray):
    # 3 tasks of 100 one-step episodes: no task's own buffer ever reaches the 150-step warm-up, but
    # the run does, during task 1; from then on every task trains once its buffer holds one batch.
    config = (
        PrefVeCConfig()
        .environment(ONE_STEP_ID)
        .curriculum(mode="static", preferences=[[0.0, 1.0], [-10.0, 1.0], [-1000.0, 1.0]], budget_episodes=300)
        .training(num_steps_sampled_before_learning_starts=150, train_batch_size=32, updates_per_episode=1,
                  learning_starts_per_task=False, catch_up_updates=False)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        module = learner_module(algo)
        initial = [p.detach().clone() for p in module.task_parameters(0)]
        largest_task_buffer = 0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            while algo.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"), default=0) < 300:
                algo.training_step()
                largest_task_buffer = max(largest_task_buffer, algo.local_replay_buffer.get_num_timesteps())
                if algo.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"), default=0) < 150:
                    assert all(torch.equal(a, p) for a, p in zip(initial, module.task_parameters(0)))
        assert algo.curriculum_state()["task"] == 2 and largest_task_buffer < 150
        # Task 0 ended untrained, and the run says so once; task 1 trained, so its end is quiet.
        untrained = [str(w.message) for w in caught if "without a gradient update" in str(w.message)]
        assert len(untrained) == 1 and untrained[0].startswith("PrefVeC task 0 ended at ")
        assert "num_steps_sampled_before_learning_starts=150" in untrained[0]
        heads = [[p.detach().clone() for p in module.task_parameters(k)] for k in range(3)]
    finally:
        algo.stop()
    # Head 0 never trained (its task ended before the warm-up); heads 1 and 2 moved off their copies.
    assert all(torch.equal(a, b) for a, b in zip(heads[0], initial))
    assert not all(torch.equal(a, b) for a, b in zip(heads[1], heads[0]))
    assert not all(torch.equal(a, b) for a, b in zip(heads[2], heads[1]))


@pytest.mark.single_core
def test_the_published_schedule_waits_for_each_task_and_then_catches_up_at_twice_the_rate(two_cpu_ray):
    # One-step episodes: every episode is one transition. Each task's own buffer must hold more
    # than 40 before any update; the updates owed meanwhile are made up at most 2 per episode.
    config = (
        PrefVeCConfig()
        .environment(ONE_STEP_ID)
        .curriculum(mode="static", preferences=[[0.0, 1.0], [-1000.0, 1.0]], budget_episodes=240)
        .training(num_steps_sampled_before_learning_starts=40, train_batch_size=8, updates_per_episode=1)
        .env_runners(rollout_fragment_length=4)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    learner = algo.learner_group._learner
    try:
        history = []  # (episodes, task, task's stored transitions, gradient steps) after each step
        while not history or history[-1][0] < 240:
            algo.training_step()
            state = algo.curriculum_state()
            history.append((state["episodes_seen"], state["task"], algo.local_replay_buffer.get_num_timesteps(),
                            learner._gradient_steps))
    finally:
        algo.stop()
    for (episodes_before, _, _, steps_before), (episodes, task, stored, steps) in zip(history, history[1:]):
        assert steps - steps_before <= 2 * (episodes - episodes_before)  # at most twice the rate
    first_update = next(i for i, row in enumerate(history) if row[3] > 0)
    assert history[first_update][2] > 40 and history[first_update - 1][2] <= 40
    switch = next(i for i, row in enumerate(history) if row[1] == 1)
    waiting = [row for row in history[switch:] if row[2] <= 40]
    assert waiting and all(row[3] == history[switch][3] for row in waiting)  # no update while it refills
    episodes, _, _, steps = history[-1]
    assert episodes - 4 <= steps <= episodes  # caught up: one update per episode over the whole run


# 0: the local runner, synced without RLlib's ray.put; 1 is a remote runner beside the trial (both CPUs).
@pytest.mark.parametrize("num_env_runners", [1, pytest.param(0, marks=pytest.mark.single_core)])
def test_a_switch_and_new_epsilons_without_an_update_still_reach_the_env_runners(two_cpu_ray, num_env_runners):
    # Task 0 trains; task 1's fresh buffer must refill before it can. Meanwhile the switch and the
    # decaying ε change only module buffers, and RLlib's runners skip a weight sync whose sequence
    # number did not grow: without the learner's own bump they would act with task 0's head and ε.
    config = static_gridworld_config(budget=300).training(num_steps_sampled_before_learning_starts=100)
    config.env_runners(num_env_runners=num_env_runners, num_cpus_per_env_runner=0.5)
    algo = config.build_algo()
    learner = algo.learner_group._learner
    try:
        while algo.curriculum_state()["task"] == 0:
            algo.training_step()
        assert learner._gradient_steps > 0  # task 0 did learn, so sequence numbers are in use
        updates_at_switch, epsilon_at_switch = learner._gradient_steps, float(learner_module(algo).epsilon)
        while algo.local_replay_buffer.get_num_timesteps() < 40:
            algo.training_step()
        module = learner_module(algo)
        assert learner._gradient_steps == updates_at_switch  # no update in task 1 yet
        expected = (int(module.active_task), module.preferences.tolist(), float(module.epsilon))
        assert expected[0] == 1 and expected[2] < epsilon_at_switch  # ε has decayed since the switch
        runners = algo.env_runner_group.foreach_env_runner(
            lambda runner: (int(runner.module.active_task), runner.module.preferences.tolist(),
                            float(runner.module.epsilon)),
            local_env_runner=num_env_runners == 0,
        )
        if num_env_runners == 0:  # and the weights themselves, the learner's last update
            acting = algo.env_runner_group.local_env_runner.module
            assert acting is not module
            for name, value in module.state_dict().items():
                if not name.startswith("_target"):
                    assert torch.equal(acting.state_dict()[name], value), name
    finally:
        algo.stop()
    assert runners == [expected]


@pytest.mark.single_core
def test_tune_tuner_trains_prefvec_from_its_config_object(two_cpu_ray, tmp_path):
    config = static_gridworld_config(budget=1000)
    results = tune.Tuner(
        PrefVeC,
        param_space=config,
        run_config=tune.RunConfig(storage_path=str(tmp_path), stop={"training_iteration": 2}, verbose=0),
    ).fit()
    assert not results.errors and results[0].metrics["training_iteration"] == 2
    assert results[0].metrics["curriculum"]["task"] == 0
    # `tune.run(PrefVeC, config=<dict>)`, the other way users sweep, is the tuned ρ sweep's
    # (tests/test_tuned_examples.py runs it).


# Two remote env runners for one variant (each costs a worker start); the rest sample in the trial.
@pytest.mark.parametrize("variant, num_env_runners", [
    ("prefvec_d", 2), *(pytest.param(variant, 0, marks=pytest.mark.single_core)
                        for variant in ("prefvec_s", "fastrl", "prefvec_d_per"))])
def test_each_variant_trains_on_gridworld(two_cpu_ray, tmp_path, variant, num_env_runners, capsys):
    code = main(["train", "--env", "gridworld", "--algo", variant, "--episodes", "300",
                 "--num-env-runners", str(num_env_runners), "--storage", str(tmp_path), "--eval-interval", "150",
                 "--eval-episodes", "5"])
    assert code == EXIT_OK, capsys.readouterr().err[-3000:]
    (result_file,) = Path(tmp_path).glob("*/*/result.json")
    last = json.loads(result_file.read_text().splitlines()[-1])
    assert last["episodes_total"] >= 300 and last["config"]["num_env_runners"] == num_env_runners
    curriculum = last["curriculum"]
    assert set(curriculum["w"]) == {"collision", "goal"}
    assert last["config"]["curriculum_mode"] == {"prefvec_s": "static", "fastrl": "none"}.get(variant, "dynamic")
    assert last["config"]["priority"] == ("unweighted" if variant == "prefvec_d_per" else "weighted")
    # 300 episodes over 6 tasks: a switch is due every 50 episodes, and one training step samples
    # 2 × 16 steps (a few episodes), so at the budget the run is in its last task; FastRL has one.
    assert curriculum["task"] == (0 if variant == "fastrl" else 5)
    assert curriculum["w"] == {"collision": -1000.0, "goal": 1.0}  # the last task is always w_T
    if variant == "fastrl":
        assert math.isnan(curriculum["changed_fraction"])


@pytest.mark.parametrize("ratio, per_call", [({"updates_per_episode": 10}, 3), ({"updates_per_env_step": 0.5}, 10)])
@pytest.mark.single_core
def test_updates_follow_the_replay_ratio_in_learner_calls_of_at_most_the_set_size(two_cpu_ray, ratio, per_call):
    # One-step episodes: an episode is one env step. Learning starts once over the run (not per
    # task) and nothing is caught up, so each training step does exactly what its new data owes.
    config = (
        PrefVeCConfig()
        .environment(ONE_STEP_ID)
        .curriculum(mode="none", budget_episodes=400)
        .training(num_steps_sampled_before_learning_starts=16, train_batch_size=8, learning_starts_per_task=False,
                  catch_up_updates=False, updates_per_learner_call=per_call, **ratio)
        .env_runners(rollout_fragment_length=4)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    calls = []
    learn = algo._learn
    algo._learn = lambda num_updates, env_steps: (calls.append(num_updates), learn(num_updates, env_steps))
    learner = algo.learner_group._learner
    try:
        history = []
        for _ in range(12):
            calls.clear()
            algo.training_step()
            state = algo.curriculum_state()
            history.append((state["env_steps_seen"], learner._gradient_steps, list(calls)))
    finally:
        algo.stop()
    owed_per_step = 10 if "updates_per_episode" in ratio else 0.5
    for (steps_before, updates_before, _), (steps, updates, made) in zip(history, history[1:]):
        assert all(0 < n <= per_call for n in made)
        if steps_before >= 16:  # learning had started before this step's data came in
            assert updates - updates_before == pytest.approx(owed_per_step * (steps - steps_before), abs=1)
    assert history[-1][1] > 0


@pytest.mark.single_core
def test_a_learning_step_writes_the_learners_priorities_back_to_the_sampled_transitions(two_cpu_ray):
    config = (
        PrefVeCConfig()
        .environment(CHAIN_ID)
        .curriculum(mode="none", budget_episodes=400)
        .training(num_steps_sampled_before_learning_starts=32, train_batch_size=8, updates_per_learner_call=2)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    buffer = algo.local_replay_buffer
    written = []
    update = buffer.update_priorities

    def spy(priorities, *args, **kwargs):
        written.append((list(buffer._last_sampled_indices), np.asarray(priorities, dtype=float).copy()))
        return update(priorities, *args, **kwargs)

    buffer.update_priorities = spy
    try:
        for _ in range(200):  # 32 transitions to learning start, then every step learns
            algo.training_step()
            if written:
                break
    finally:
        algo.stop()
    assert written, "no learning step wrote priorities back"
    alpha = config.replay_buffer_config["alpha"]
    indices, priorities = written[-1]
    assert len(indices) == len(priorities) in (8, 16)  # one learner call: 1 or 2 minibatches of 8
    assert len(set(np.round(priorities, 6))) > 1  # TD errors, not one constant
    last = dict(zip(indices, priorities))  # a transition drawn twice keeps its last priority
    for index, priority in last.items():
        assert buffer._sum_segment[index] == pytest.approx(priority ** alpha)


@pytest.mark.single_core
def test_each_iteration_logs_the_share_of_replayed_transitions_per_reward_feature(two_cpu_ray):
    algo = static_gridworld_config().build_algo()
    buffer = algo.local_replay_buffer
    sampled = []
    sample = buffer.sample_transitions

    def spy(*args, **kwargs):
        columns = sample(*args, **kwargs)
        sampled.append(np.asarray(columns[PHI]).copy())
        return columns

    buffer.sample_transitions = spy
    try:
        for _ in range(50):
            sampled.clear()
            result = algo.train()
            if sampled:
                break
            assert math.isnan(result["replay"]["collision_fraction"])  # nothing trained on yet
    finally:
        algo.stop()
    phi = np.concatenate(sampled)  # every transition this iteration's updates trained on
    assert len(phi) >= 64 and 0 < np.mean(phi[:, 0] != 0) < 1  # a mix: random GridWorld play crashes often
    assert result["replay"]["collision_fraction"] == pytest.approx(np.mean(phi[:, 0] != 0))
    assert result["replay"]["goal_fraction"] == pytest.approx(np.mean(phi[:, 1] != 0))


@pytest.mark.single_core
def test_a_dynamic_switch_takes_the_published_rules_step_on_the_finished_heads_successor_features(
    two_cpu_ray, monkeypatch
):
    import rllib_prefvec.algorithm.prefvec as prefvec_algorithm
    from rllib_prefvec.curriculum import next_preference_published

    config = (
        PrefVeCConfig()
        .environment(TRADE_OFF_ID)
        .curriculum(mode="dynamic", budget_episodes=450, max_tasks=3, state_sampling="uniform", num_states=10**6)
        .training(num_steps_sampled_before_learning_starts=32, train_batch_size=8)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    states = []
    sample = prefvec_algorithm.uniform_observations
    monkeypatch.setattr(prefvec_algorithm, "uniform_observations",
                        lambda *args: states.append(sample(*args)) or states[-1])
    try:
        while algo.curriculum_state()["task"] == 0:
            algo.training_step()
        module = learner_module(algo)
        with torch.no_grad():  # head 0 is frozen since the switch: the ψ the rule saw
            psi = module.psi(torch.as_tensor(states[-1]))[0].numpy()
        expected = next_preference_published(psi, np.array([0.0, 1.0]), np.array([-5.0, 1.0]), config.rho)
        assert algo.curriculum_state()["preferences"][1] == pytest.approx(expected.tolist())
        assert module.preferences[1].tolist() == pytest.approx(expected.tolist())
        assert len(states[-1]) == algo.curriculum_state()["env_steps_seen"]  # every stored transition
        # ψ(risky) ≈ [1, 1], ψ(safe) ≈ [0, 0]: the two actions tie at w_collision = -1.
        assert expected[0] == pytest.approx(-1.0, abs=0.15) and expected[1] == 1.0
    finally:
        algo.stop()


RESUME_SCRIPT = """
import sys, torch
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.core import DEFAULT_MODULE_ID
algo = Algorithm.from_checkpoint(sys.argv[1])
for _ in range(int(sys.argv[2])):
    algo.train()
module = algo.learner_group._learner.module[DEFAULT_MODULE_ID].unwrapped()
torch.save({"state": module.state_dict(), "curriculum": algo.curriculum_state(),
            "stored": algo.local_replay_buffer.get_num_timesteps()}, sys.argv[3])
algo.stop()
"""


@pytest.mark.single_core
def test_a_run_resumed_in_a_fresh_process_learns_exactly_what_an_uninterrupted_one_does(two_cpu_ray, tmp_path):
    import subprocess
    import sys

    # Tasks of 150 episodes: the first switch falls between the checkpoint (4 iterations, ~130
    # episodes) and the end (8 iterations, ~190), so the resumed part also switches task.
    def build():
        return static_gridworld_config(budget=450).build_algo()

    uninterrupted = build()
    try:
        for _ in range(8):
            uninterrupted.train()
        expected = {name: value.clone() for name, value in learner_module(uninterrupted).state_dict().items()}
        expected_curriculum = uninterrupted.curriculum_state()
        expected_stored = uninterrupted.local_replay_buffer.get_num_timesteps()
    finally:
        uninterrupted.stop()
    assert expected_curriculum["task"] >= 1  # the resumed part did switch

    interrupted = build()
    try:
        for _ in range(4):
            interrupted.train()
        assert interrupted.curriculum_state()["task"] == 0
        interrupted.save_to_path(str(tmp_path / "checkpoint"))
    finally:
        interrupted.stop()
    subprocess.run([sys.executable, "-c", RESUME_SCRIPT, str(tmp_path / "checkpoint"), "4", str(tmp_path / "resumed.pt")],
                   check=True, cwd=Path(__file__).resolve().parent.parent)
    resumed = torch.load(tmp_path / "resumed.pt", weights_only=False)

    assert resumed["curriculum"] == expected_curriculum
    assert resumed["stored"] == expected_stored
    assert resumed["state"].keys() == expected.keys()
    different = [name for name, value in expected.items() if not torch.equal(value, resumed["state"][name])]
    assert different == []
