"""Reading evaluation rounds and thresholds back from progress.csv."""

import math

import pandas as pd

from rllib_prefvec.harness.results import episodes_to_threshold, evaluation_rounds, load_progress, mean_std


def test_evaluation_rounds_keep_one_row_per_round_and_thresholds_find_the_first(tmp_path):
    pd.DataFrame(
        {
            "episodes_total": [100, 250, 480, 700, 950],
            "eval/at_episodes": [100, 100, 480, 480, 950],
            "eval/success_rate": [0.0, 0.0, 0.95, 0.95, 1.0],
            "eval/collision_rate": [0.5, 0.5, 0.03, 0.03, 0.0],
        }
    ).to_csv(tmp_path / "progress.csv", index=False)
    rounds = evaluation_rounds(load_progress(tmp_path))
    assert rounds["at_episodes"].tolist() == [100, 480, 950]
    assert episodes_to_threshold(rounds) == 950  # 480 has 3% collisions > 2%
    assert math.isnan(episodes_to_threshold(rounds, success=1.01))


def test_mean_std_ignores_nan_and_says_na_when_empty():
    assert mean_std([1.0, 0.0]) == "0.500 ± 0.500"
    assert mean_std([float("nan"), 2.0]) == "2.000 ± 0.000"
    assert mean_std([]) == "n/a"
    assert mean_std([2200.0, 1500.0], decimals=0) == "1850 ± 350"


def test_results_are_read_by_name_from_result_json_where_a_resumed_progress_csv_is_misaligned(tmp_path):
    import json

    from rllib_prefvec.harness.results import load_progress

    rows = [{"episodes_total": 10, "curriculum": {"task": 0, "w": {"collision": 0.0, "goal": 1.0}},
             "eval": {"success_rate": 0.5, "collision_rate": 0.1, "at_episodes": 10}, "config": {"x": 1}},
            {"episodes_total": 20, "curriculum": {"task": 1, "w": {"goal": 1.0, "collision": -5.0}},
             "eval": {"success_rate": 0.7, "collision_rate": 0.0, "at_episodes": 20}, "config": {"x": 1}}]
    (tmp_path / "result.json").write_text("\n".join(json.dumps(row) for row in rows) + "\n")
    # What Tune appends after a restore: the second row in its own key order under the first header.
    (tmp_path / "progress.csv").write_text("episodes_total,curriculum/w/collision,curriculum/w/goal\n"
                                           "10,0.0,1.0\n20,1.0,-5.0\n")
    progress = load_progress(tmp_path)
    assert progress["curriculum/w/collision"].tolist() == [0.0, -5.0]
    assert progress["eval/success_rate"].tolist() == [0.5, 0.7] and "config/x" not in progress
    (tmp_path / "result.json").unlink()  # without it, the CSV as it is
    assert load_progress(tmp_path)["curriculum/w/collision"].tolist() == [0.0, 1.0]


def test_a_resumed_trial_keeps_only_the_rows_of_the_run_that_went_on(tmp_path):
    # Stopped after iteration 4, resumed from the checkpoint after iteration 2: iterations 3 and 4
    # are reported twice, and the first time (task 1 at w -11) is the run the stop abandoned. A
    # second stop after 6 goes back to 5. Iteration numbers, not episode counts, say which rows those are.
    pd.DataFrame(
        {
            "training_iteration": [1, 2, 3, 4, 3, 4, 5, 6, 5, 6],
            "episodes_total": [10, 20, 30, 40, 30, 41, 50, 60, 50, 61],
            "curriculum/task": [0, 0, 1, 1, 1, 1, 1, 1, 1, 2],
            "curriculum/w/collision": [0.0, 0.0, -11.0, -11.0, -1.0, -1.0, -1.0, -1.0, -1.0, -7.0],
            "eval/at_episodes": [10, 10, 30, 40, 30, 41, 41, 60, 41, 61],
            "eval/success_rate": [0.0, 0.0, 0.2, 0.3, 0.1, 0.4, 0.4, 0.9, 0.4, 0.5],
            "eval/collision_rate": [0.0] * 10,
        }
    ).to_csv(tmp_path / "progress.csv", index=False)
    progress = load_progress(tmp_path)
    assert progress["training_iteration"].tolist() == [1, 2, 3, 4, 5, 6]
    assert progress["curriculum/w/collision"].tolist() == [0.0, 0.0, -1.0, -1.0, -1.0, -7.0]
    rounds = evaluation_rounds(progress)
    assert rounds["at_episodes"].tolist() == [10, 30, 41, 61]
    assert rounds["success_rate"].tolist() == [0.0, 0.1, 0.4, 0.5]  # not the abandoned 0.2, 0.3 and 0.9
