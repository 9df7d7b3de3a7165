"""The task schedule: budget split, switch points, next preferences and ε, hand-computed."""

import math

import numpy as np
import pytest

from rllib_prefvec.curriculum.schedule import CurriculumSchedule, changed_action_fraction

W_T = np.array([-1000.0, 1.0])


def schedule(mode="dynamic", num_tasks=3, budget=900, preferences=None, rule="rho_fraction", after_target="stop"):
    return CurriculumSchedule(mode=mode, target=W_T, num_tasks=num_tasks, budget_episodes=budget,
                              preferences=preferences or [[0.0, 1.0]], rho=0.5, rule=rule, after_target=after_target)


def test_budget_is_split_evenly_and_the_final_task_never_ends():
    s = schedule(num_tasks=4, budget=1000)
    assert [s.task_end_episode(t) for t in range(4)] == [250, 500, 750, math.inf]
    assert not s.due(249) and s.due(250)


def test_dynamic_steps_by_the_rule_then_the_last_task_is_w_T():
    s = schedule()
    psi = np.array([[[1.0, 1.0], [0.0, 1.0 - 0.2]], [[1.0, 1.0], [0.0, 1.0 - 0.6]]])  # deltas 0.2, 0.6
    w1 = s.next_preference(psi)  # rho 0.5 of N=2 -> n=1 -> delta 0.2 + 1e-3
    np.testing.assert_allclose(w1, [-0.201, 1.0])
    assert s.advance(w1, 300, changed_action_fraction(psi, s.preference, w1)) == 1
    assert s.changed_fraction == 0.5 and s.switch_episodes == [300] and s.task_start_episode == 300
    np.testing.assert_array_equal(s.next_preference(psi), W_T)  # task 2 = K - 1
    s.advance(W_T, 600, 0.0)
    assert not s.due(10**9)  # w_T reached: it keeps the rest of the budget


def test_a_dynamic_curriculum_at_w_T_early_stops_switching():
    s = schedule(num_tasks=6, budget=600)
    s.advance(W_T, 100, 1.0)  # e.g. the rule jumped
    assert s.task == 1 and not s.due(500)


def test_after_target_repeat_trains_w_T_again_at_every_remaining_switch():
    s = schedule(num_tasks=4, budget=400, rule="published", after_target="repeat")
    s.advance(W_T, 100, 1.0)  # the rule jumped to w_T at the first switch
    assert s.due(200) and not s.due(199)
    np.testing.assert_array_equal(s.next_preference(None), W_T)
    s.advance(s.next_preference(None), 200, 0.0)
    s.advance(W_T, 300, 0.0)
    assert s.task == 3 and not s.due(10**9)  # the last task never ends
    assert s.preferences == [[0.0, 1.0]] + [list(W_T)] * 3


def test_the_published_rule_drives_the_schedule_and_a_non_positive_step_repeats_the_task():
    s = schedule(num_tasks=6, budget=600, rule="published", after_target="repeat")
    # 4 states, a_o = 0 everywhere; the other action ties at delta 0.5, 1, 2, 4 (gap/rate).
    psi = np.array([[[0.0, 1.0], [-1.0 / d, 0.0]] for d in (0.5, 1.0, 2.0, 4.0)])
    # published index int(4 * 0.5) + 1 = 3 of the descending list [4, 2, 1, 0.5] -> 0.5
    np.testing.assert_allclose(s.next_preference(psi), [-0.5, 1.0])
    s.advance([-0.5, 1.0], 100, 0.25)
    never = np.array([[[0.0, 1.0], [0.0, 0.5]]] * 4)  # rate 0, gap > 0: infinite step -> w_T
    np.testing.assert_array_equal(s.next_preference(never), W_T)
    # a_o is the safe action already: a more negative w_collision can never change it (steps < 0).
    already_safe = np.array([[[0.0, 1.0], [1.0, 0.9]]] * 4)
    np.testing.assert_array_equal(s.next_preference(already_safe), [-0.5, 1.0])  # repeat the task


def test_the_schedule_hands_the_published_rule_its_gap():
    # Three features; a_o = 0 in every state (it collides, feature 0, and arrives, feature 2), the
    # other action is safe and faster (feature 1).
    target = np.array([-1000.0, 1.0, 1.0])
    psi = np.array([[[0.2 * d, 0.0, 1.0], [0.0, 0.5, 0.0]] for d in (1.0, 2.0, 4.0, 8.0)])
    steps = {}
    for gap in ("all_features", "first_two_features"):
        s = CurriculumSchedule(mode="dynamic", target=target, num_tasks=6, budget_episodes=600,
                               preferences=[[0.0, 1.0, 1.0]], rho=0.5, rule="published", gap=gap)
        steps[gap] = s.next_preference(psi)[0]
    # All features: gap 1 - 0.5 = 0.5 over rate 0.2 d, steps [2.5, 1.25, 0.625, 0.3125]; the
    # published index int(4 * 0.5) + 1 = 3 takes 0.3125. The first two: gap 0 - 0.5 = -0.5, every
    # step negative and none non-negative to fall back to: the task repeats.
    assert steps["all_features"] == pytest.approx(-0.3125)
    assert steps["first_two_features"] == 0.0


def test_without_states_the_group_jumps_to_its_target():
    np.testing.assert_array_equal(schedule(num_tasks=6).next_preference(None), W_T)


def test_static_follows_the_list():
    s = schedule(mode="static", preferences=[[0.0, 1.0], [-50.0, 1.0], [-1000.0, 1.0]])
    np.testing.assert_array_equal(s.next_preference(None), [-50.0, 1.0])
    s.advance([-50.0, 1.0], 300, float("nan"))
    assert len(s.preferences) == 3 and s.preference.tolist() == [-50.0, 1.0]


def test_epsilon_restarts_each_task_and_decays_over_its_first_40_percent():
    s = schedule(num_tasks=3, budget=900)  # 300 episodes a task: decay over 120
    assert s.exploration_epsilon(0) == 0.5
    assert s.exploration_epsilon(60) == pytest.approx(0.5 + (0.01 - 0.5) * 0.5)
    assert s.exploration_epsilon(120) == pytest.approx(0.01) and s.exploration_epsilon(299) == pytest.approx(0.01)
    s.advance([-1.0, 1.0], 300, 0.1)
    assert s.exploration_epsilon(300) == 0.5


def test_state_round_trip():
    s = schedule()
    s.advance([-3.0, 1.0], 300, 0.25)
    restored = schedule()
    restored.load_state(s.state())
    assert restored.state() == s.state() and restored.task == 1
