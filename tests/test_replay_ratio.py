"""The replay-ratio bookkeeping of a PrefVeC training step, against steps worked out by hand."""

import pytest

from rllib_prefvec.replay_ratio import updates_to_make


def run(steps, catch_up):
    """Feed ``(owed, can_learn)`` pairs through the bookkeeping; return the updates of each step."""
    credit, allowance, made = 0.0, 0.0, []
    for owed, can_learn in steps:
        updates, credit, allowance = updates_to_make(owed, can_learn, credit, allowance, catch_up)
        made.append(updates)
    return made, credit


def test_catch_up_makes_up_what_was_owed_while_waiting_at_twice_the_rate():
    # 10 updates per episode, one episode per step; learning starts at the fourth step, so 30
    # are owed by then: 40 are due, made 20 a step (twice the rate) until the credit is spent.
    steps = [(10, False)] * 3 + [(10, True)] * 5
    made, credit = run(steps, catch_up=True)
    assert made == [0, 0, 0, 20, 20, 20, 10, 10]
    assert credit == 0 and sum(made) == 10 * len(steps)


def test_without_catch_up_what_is_owed_while_waiting_lapses():
    made, credit = run([(10, False)] * 3 + [(10, True)] * 2, catch_up=False)
    assert made == [0, 0, 0, 10, 10] and credit == 0


@pytest.mark.parametrize("catch_up", [False, True])
def test_fractional_rates_carry_their_fractions_over(catch_up):
    # 0.5 updates per env step with 3 steps per training step: 1.5 owed a step -> 1, 2, 1, 2, ...
    made, credit = run([(1.5, True)] * 6, catch_up=catch_up)
    assert made == [1, 2, 1, 2, 1, 2] and credit == 0


def test_catch_up_caps_each_step_at_twice_what_it_owes_even_with_a_fractional_rate():
    # 2.5 owed while waiting, then 1.5 a step: 4 due, 3 made (the cap); 2.5 due, 2 made;
    # 2 due, 2 made. All 7 owed are made.
    made, credit = run([(2.5, False), (1.5, True), (1.5, True), (1.5, True)], catch_up=True)
    assert made == [0, 3, 2, 2] and credit == 0


def test_the_cap_does_not_save_up_while_the_credit_is_what_limits():
    # Three steps owing 1 each make 1 each (the credit limits, not the cap of 2). Then a new task
    # waits for its fresh buffer for two steps owing 10: 30 are due next, and the cap is 2 x 10
    # (no leftover of the earlier unused cap).
    made, credit = run([(1, True)] * 3 + [(10, False)] * 2 + [(10, True)], catch_up=True)
    assert made == [1, 1, 1, 0, 0, 20] and credit == 10
