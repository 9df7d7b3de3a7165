"""The IMC and the dynamic rule (Eqs. 7-10) on hand-computed cases; no Ray, milliseconds."""

import math
import subprocess
import sys

import numpy as np
import pytest
import torch

from rllib_prefvec.curriculum import (
    current_group,
    imc_groups,
    initial_preference,
    min_switch_deltas,
    next_preference,
    next_preference_published,
    published_gap_weights,
    published_step,
)


def test_pure_math_modules_do_not_import_ray():
    modules = "rllib_prefvec.curriculum, rllib_prefvec.gpi, rllib_prefvec.replay_ratio"
    probe = f"import sys, {modules}; sys.exit('ray' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", probe], timeout=60).returncode == 0


@pytest.mark.parametrize(
    "w_target, groups",
    [
        ([-1000, 1], [[1], [0]]),
        ([-1000, 1, 1], [[1, 2], [0]]),
        ([1, -20, 50], [[0], [1], [2]]),
        ([-5, 5, 0, 1], [[3], [0, 1]]),  # equal magnitudes, either sign, move together; 0 forms no group
        ([1e6, -1], [[1], [0]]),
    ],
)
def test_imc_groups_ascending_magnitude(w_target, groups):
    assert imc_groups(w_target) == groups


def test_initial_preference_keeps_only_the_smallest_group():
    np.testing.assert_array_equal(initial_preference([-1000, 1]), [0, 1])
    np.testing.assert_array_equal(initial_preference([-1000, 1, 1]), [0, 1, 1])
    np.testing.assert_array_equal(initial_preference([1, -20, 50]), [1, 0, 0])
    result = initial_preference(torch.tensor([-1e6, 1.0]))
    assert isinstance(result, torch.Tensor) and result.tolist() == [0.0, 1.0]
    with pytest.raises(ValueError, match="non-zero"):
        initial_preference([0.0, 0.0])


def test_current_group_is_the_first_not_at_target():
    w_t = np.array([-1000.0, 10.0, 1.0])
    assert current_group(np.array([0.0, 0.0, 1.0]), w_t) == [1]
    assert current_group(np.array([0.0, 10.0, 1.0]), w_t) == [0]
    assert current_group(w_t.copy(), w_t) is None


def test_min_switch_deltas_hand_computed():
    psi = np.array(
        [
            # a_o = 0 (q .9); a1: gap .4, rate .4 -> 1.0; a2: gap .7, rate .5 -> 1.4; min 1.0
            [[0.5, 0.9], [0.1, 0.5], [0.0, 0.2]],
            # a1 has less collision: rate (0.5 - 0)*(-1) < 0 -> never overtakes
            [[0.0, 1.0], [0.5, 0.5], [0.5, 0.4]],
            # equal collision features: zero denominator -> never
            [[0.2, 1.0], [0.2, 0.5], [0.2, 0.1]],
        ]
    )
    deltas = min_switch_deltas(psi, w=[0.0, 1.0], direction=[-1.0, 0.0])
    np.testing.assert_allclose(deltas, [1.0, np.inf, np.inf])
    # At w + (1 + tiny) u the greedy action of state 0 really changes, and not before.
    w_after = np.array([0.0, 1.0]) + (1.0 + 1e-9) * np.array([-1.0, 0.0])
    assert np.argmax(psi[0] @ w_after) == 1
    assert np.argmax(psi[0] @ (np.array([0.0, 1.0]) + 0.99 * np.array([-1.0, 0.0]))) == 0


def test_min_switch_deltas_positive_target_sign():
    psi = np.array([[[0.0, 1.0], [0.5, 0.5]]])  # raising a positive weight favours a1
    np.testing.assert_allclose(min_switch_deltas(psi, [0.0, 1.0], [1.0, 0.0]), [1.0])
    np.testing.assert_allclose(min_switch_deltas(psi, [0.0, 1.0], [-1.0, 0.0]), [np.inf])


def test_min_switch_deltas_tie_gives_zero():
    psi = np.array([[[0.0, 1.0], [-0.5, 1.0]]])  # equal q under w; a1 overtakes for any delta > 0
    np.testing.assert_allclose(min_switch_deltas(psi, [0.0, 1.0], [-1.0, 0.0]), [0.0])


def states_with_deltas(gaps):
    """States whose delta* along u = [-1, 0] from w = [0, 1] is exactly `gap` (inf for None)."""
    psi = []
    for gap in gaps:
        if gap is None:
            psi.append([[0.0, 1.0], [0.0, 0.5]])  # same collision feature: never switches
        else:
            psi.append([[1.0, 1.0], [0.0, 1.0 - gap]])  # gap g, rate 1 -> delta g
    return np.array(psi)


def test_states_with_deltas_helper_is_right():
    np.testing.assert_allclose(min_switch_deltas(states_with_deltas([0.3, None]), [0, 1], [-1, 0]), [0.3, np.inf])


@pytest.mark.parametrize("rho, expected_w0", [(0.1, -0.101), (0.25, -0.301), (1.0, -1.001)])
def test_next_preference_picks_the_rho_quantile_plus_epsilon(rho, expected_w0):
    psi = states_with_deltas([0.5, 0.1, 0.9, 0.3, 0.7, 0.2, 0.6, 1.0, 0.4, 0.8])  # shuffled 0.1..1.0
    w_next = next_preference(psi, [0.0, 1.0], [-1000.0, 1.0], rho=rho)
    np.testing.assert_allclose(w_next, [expected_w0, 1.0])


def test_next_preference_counts_never_switching_states_in_n():
    # N = 10, rho = 0.2 -> n = 2; finite deltas [0.1, 0.4] -> delta = 0.4 + 1e-3
    psi = states_with_deltas([0.1, None, None, 0.4, None, None, None, None, None, None])
    np.testing.assert_allclose(next_preference(psi, [0.0, 1.0], [-1000.0, 1.0], rho=0.2), [-0.401, 1.0])


def test_next_preference_jumps_to_target_when_too_few_states_can_switch():
    psi = states_with_deltas([0.1, None, None, None, None, None, None, None, None, None])
    np.testing.assert_array_equal(next_preference(psi, [0.0, 1.0], [-1000.0, 1.0], rho=0.3), [-1000.0, 1.0])


def test_next_preference_clamps_at_the_target_magnitude():
    psi = states_with_deltas([2000.0] * 4)
    np.testing.assert_array_equal(next_preference(psi, [-3.0, 1.0], [-1000.0, 1.0], rho=0.5), [-1000.0, 1.0])


def test_next_preference_moves_an_equal_magnitude_group_together():
    # w_T = [-5, -5, 1]: groups [[2], [0, 1]]; u = [-1, -1, 0]; gap g = 1, rate 2 -> delta 0.5
    psi = np.array([[[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]]])
    np.testing.assert_allclose(next_preference(psi, [0.0, 0.0, 1.0], [-5.0, -5.0, 1.0], rho=1.0), [-0.501, -0.501, 1.0])


def test_next_preference_raises_groups_in_order_and_ends_at_target():
    w_t = [-1000.0, 10.0, 1.0]
    # group [1] first (positive sign): a1 has more of feature 1, gap 2, rate 1 -> delta 2
    psi = np.array([[[0.0, 0.0, 3.0], [0.0, 1.0, 1.0]]])
    np.testing.assert_allclose(next_preference(psi, [0.0, 0.0, 1.0], w_t, rho=1.0), [0.0, 2.001, 1.0])
    np.testing.assert_array_equal(next_preference(psi, w_t, w_t, rho=0.1), w_t)


def test_next_preference_torch_in_torch_out():
    psi = torch.tensor(states_with_deltas([0.1, 0.2]), dtype=torch.float32)
    w_next = next_preference(psi, torch.tensor([0.0, 1.0]), torch.tensor([-1000.0, 1.0]), rho=0.5)
    assert isinstance(w_next, torch.Tensor) and w_next.dtype == torch.float32
    np.testing.assert_allclose(w_next.numpy(), [-0.101, 1.0], rtol=1e-6)
    deltas = min_switch_deltas(psi, torch.tensor([0.0, 1.0]), torch.tensor([-1.0, 0.0]))
    assert isinstance(deltas, torch.Tensor)


@pytest.mark.parametrize("rho", [0.0, -0.1, 1.5, float("nan"), float("inf")])
def test_rho_outside_unit_interval_is_rejected(rho):
    with pytest.raises(ValueError, match=r"rho must be in \(0, 1\]"):
        next_preference(states_with_deltas([0.1]), [0.0, 1.0], [-1000.0, 1.0], rho=rho)


@pytest.mark.parametrize(
    "psi, w, w_target, match",
    [
        (np.zeros((2, 2)), [0, 1], [-1000, 1], "psi must have 3 dimension"),
        (np.zeros((2, 2, 3)), [0, 1], [-1000, 1], r"w must have shape \(3,\)"),
        (np.zeros((2, 2, 2)), [0, 1], [-1000, 1, 1], r"w_target must have shape \(2,\)"),
        (np.full((2, 2, 2), np.nan), [0, 1], [-1000, 1], "psi must be finite"),
        (np.zeros((2, 2, 2)), [np.nan, 1], [-1000, 1], "w must be finite"),
        (np.zeros((0, 2, 2)), [0, 1], [-1000, 1], "at least one state"),
    ],
)
def test_bad_shapes_and_nan_are_rejected(psi, w, w_target, match):
    with pytest.raises(ValueError, match=match):
        next_preference(psi, w, w_target, rho=0.1)


def test_min_switch_deltas_rejects_bad_direction():
    with pytest.raises(ValueError, match=r"direction must have shape \(2,\)"):
        min_switch_deltas(np.zeros((1, 2, 2)), [0, 1], [1, 0, 0])
    assert math.isinf(float(min_switch_deltas(np.zeros((1, 1, 2)), [0, 1], [1, 0])[0]))  # one action: never


def published_reference(psi, w, w_target0, rho):
    """A literal transcription of the authors' code, w = [w0, 1, ...] (independent of ours).

    model_prefvec/model.py FastRLWrapper.calculate_min_changes and select_min_value_from_list,
    then model_prefvec/preferences.py CLPreferenceSelector.set_new_value; None means "repeat".
    The greedy action is taken under the whole w, the change from features 0 and 1 alone.
    """
    w0 = w[0]
    q = psi @ np.asarray(w)
    x_idx = q.argmax(-1)
    rows = np.arange(len(psi))
    sf_11, sf_12 = psi[rows, x_idx, 0], psi[rows, x_idx, 1]
    sf_21, sf_22 = psi[:, :, 0], psi[:, :, 1]
    kl = sf_11[:, None] - sf_21
    with np.errstate(divide="ignore", invalid="ignore"):
        z = (kl * w0 + sf_12[:, None] - sf_22) / -kl
    z[np.isnan(z)] = np.inf
    diffs = sorted(z.min(-1).tolist())
    change = diffs[min(int(len(diffs) * rho) + 1, len(diffs) - 1)]
    if change > 0:
        idx = 1
        for idx, value in enumerate(diffs):
            if value > 0:
                break
        change = diffs[idx - 1]
    return max(w0 + change, w_target0) if change < 0 else None


def random_successor_features(rng, features):
    n, actions = int(rng.integers(3, 60)), 5
    # sigmoid-like values; some collision features saturated at exactly 1 (kl = 0 between actions),
    # as in a trained sigmoid head
    psi = rng.random((n, actions, features))
    psi[rng.random((n, actions)) < 0.3, 0] = 1.0
    return psi, float(-rng.choice([0.0, 3.0, 150.0])), float(rng.choice([0.1, 0.3, 1.0]))


@pytest.mark.parametrize("seed", range(20))
def test_published_rule_equals_a_transcription_of_the_authors_code(seed):
    psi, w0, rho = random_successor_features(np.random.default_rng(seed), 2)
    expected = published_reference(psi, [w0, 1.0], -1000.0, rho)
    ours = next_preference_published(psi, [w0, 1.0], [-1000.0, 1.0], rho)
    if expected is None:
        np.testing.assert_array_equal(ours, [w0, 1.0])
    else:
        np.testing.assert_allclose(ours, [expected, 1.0])
    # With two features and w_1 = 1 the authors' two-feature gap is w itself: the same bits.
    np.testing.assert_array_equal(next_preference_published(psi, [w0, 1.0], [-1000.0, 1.0], rho, "first_two_features"),
                                  ours)


@pytest.mark.parametrize("seed", range(20))
def test_the_first_two_features_gap_equals_the_authors_code_with_three_features(seed):
    # Intersection: w = [w_collision, 1, 1]; the authors' code leaves the third feature out of the gap.
    psi, w0, rho = random_successor_features(np.random.default_rng(100 + seed), 3)
    psi[..., 2] *= 3.0  # an arrival-like feature that matters to the greedy action
    w, target = [w0, 1.0, 1.0], [-1000.0, 1.0, 1.0]
    expected = published_reference(psi, w, -1000.0, rho)
    ours = next_preference_published(psi, w, target, rho, "first_two_features")
    if expected is None:
        np.testing.assert_array_equal(ours, w)
    else:
        np.testing.assert_allclose(ours, [expected, 1.0, 1.0])


def test_the_two_gaps_differ_when_a_third_feature_matters():
    rng = np.random.default_rng(7)
    differ = 0
    for _ in range(20):
        psi, w0, rho = random_successor_features(rng, 3)
        psi[..., 2] *= 3.0
        w, target = [w0, 1.0, 1.0], [-1000.0, 1.0, 1.0]
        all_features = next_preference_published(psi, w, target, rho)
        differ += not np.array_equal(all_features, next_preference_published(psi, w, target, rho, "first_two_features"))
    assert differ >= 10


def test_published_gap_weights_name_what_the_gap_reads():
    assert published_gap_weights([-3.0, 1.0]) is None and published_gap_weights([-3.0, 1.0], "first_two_features") is None
    np.testing.assert_array_equal(published_gap_weights([-3.0, 1.0, 1.0], "first_two_features"), [-3.0, 1.0, 0.0])
    np.testing.assert_array_equal(published_gap_weights([-3.0, 0.5], "first_two_features"), [-3.0, 1.0])
    with pytest.raises(ValueError, match="gap must be one of"):
        published_gap_weights([0.0, 1.0], "second")


def test_published_step_keeps_the_largest_step_per_state_and_the_rho_index_from_the_top():
    # One state, a_o = 0; a1 ties at step 1 (gap 1, rate 1), a2 at step 3 (gap 1.5, rate 0.5):
    # the published per-state value is the larger, 3 (the rho-fraction rule would take 1).
    state = [[1.0, 2.0], [0.0, 1.0], [0.5, 0.5]]
    psi = np.array([state])
    assert published_step(psi, [0.0, 1.0], [-1.0, 0.0], rho=0.1) == pytest.approx(3.0)
    assert min_switch_deltas(psi, [0.0, 1.0], [-1.0, 0.0])[0] == pytest.approx(1.0)
    # Ten states with steps 1..10: index int(10 * 0.1) + 1 = 2 of [10, 9, 8, ...] -> 8.
    psi = np.array([[[1.0, 1.0], [0.0, 1.0 - k]] for k in range(1, 11)])
    assert published_step(psi, [0.0, 1.0], [-1.0, 0.0], rho=0.1) == pytest.approx(8.0)
    np.testing.assert_allclose(next_preference_published(psi, [0.0, 1.0], [-1000.0, 1.0], 0.1), [-8.0, 1.0])
    far = np.array([[[1.0, 1.0], [0.0, -2000.0]]])  # a step of 2001 overshoots w_T: clamped there
    np.testing.assert_allclose(next_preference_published(far, [0.0, 1.0], [-1000.0, 1.0], 0.1), [-1000.0, 1.0])


def test_published_step_falls_back_to_the_smallest_positive_step_then_repeats():
    # Steps: 0.2 and 0.4 (a_o riskier), and eight states where a_o is already the safer action.
    moving = [[[1.0, 1.0], [0.0, 1.0 - g]] for g in (0.2, 0.4)]
    safe = [[[0.0, 1.0], [1.0, 0.9]]] * 8
    psi = np.array(moving + safe)
    assert published_step(psi, [0.0, 1.0], [-1.0, 0.0], rho=0.1) == pytest.approx(0.2)
    assert published_step(np.array(safe), [0.0, 1.0], [-1.0, 0.0], rho=0.1) < 0
    np.testing.assert_array_equal(next_preference_published(np.array(safe), [-3.0, 1.0], [-1000.0, 1.0], 0.1),
                                  [-3.0, 1.0])


def test_published_step_rejects_bad_input():
    with pytest.raises(ValueError, match=r"rho must be in \(0, 1\]"):
        published_step(np.zeros((1, 2, 2)), [0, 1], [-1, 0], rho=0.0)
    with pytest.raises(ValueError, match="psi must be finite"):
        published_step(np.full((1, 2, 2), np.nan), [0, 1], [-1, 0], rho=0.1)
    with pytest.raises(ValueError, match="at least one state"):
        published_step(np.zeros((0, 2, 2)), [0, 1], [-1, 0], rho=0.1)
