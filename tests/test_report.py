"""`prefvec report` on a hand-made experiment folder whose table is known in advance."""

import json

import numpy as np
import pandas as pd
import pytest

from rllib_prefvec.harness.cli import EXIT_BAD_INPUT, EXIT_OK, main
from rllib_prefvec.harness.report import (curriculum_lines, load_trials, replay_share_table, rounds_table,
                                          summary_table, write_report)
from rllib_prefvec.harness.report_plots import comparison_figure, line_styles, mean_curve, plot_comparison


def write_trial(experiment, algo, seed, at_episodes, success, collision, tasks=None, replayed_collisions=None,
                **params):
    trial = experiment / f"{algo}_seed{seed}"
    trial.mkdir(parents=True)
    (trial / "params.json").write_text(json.dumps({"env": "gridworld", "algo": algo, "seed": seed, **params}))
    columns = {"episodes_total": at_episodes, "eval/at_episodes": at_episodes, "eval/success_rate": success,
               "eval/collision_rate": collision, "time_total_s": [60.0 * (i + 1) for i in range(len(at_episodes))],
               # the training episodes' rates: half the evaluation's, so the two columns cannot be swapped
               "success_rate": [value / 2 for value in success], "collision_rate": [value / 2 for value in collision]}
    if tasks is not None:
        columns["curriculum/task"] = tasks
        columns["curriculum/w/collision"] = [[0.0, -50.0, -1000.0][t] for t in tasks]
        columns["curriculum/w/goal"] = [1.0] * len(tasks)
    if replayed_collisions is not None:
        columns["replay/collision_fraction"] = replayed_collisions
    pd.DataFrame(columns).to_csv(trial / "progress.csv", index=False)


@pytest.fixture
def experiment(tmp_path):
    folder = tmp_path / "compare_gridworld_x"
    write_trial(folder, "dqn", 0, [100, 200], [0.0, 0.0], [0.0, 0.0])
    write_trial(folder, "dqn", 1, [100, 200], [0.0, 0.2], [0.5, 0.0])
    write_trial(folder, "prefvec_d", 0, [100, 200, 300], [0.5, 0.95, 0.9], [0.1, 0.01, 0.0], tasks=[0, 1, 2])
    write_trial(folder, "prefvec_d", 1, [100, 200, 300], [0.0, 0.5, 1.0], [0.0, 0.1, 0.0], tasks=[0, 1, 2])
    (folder / "not_a_trial").mkdir()
    return folder


def test_the_table_holds_the_hand_computed_numbers(experiment):
    table = summary_table(load_trials(experiment)).set_index("algorithm")
    assert table.loc["dqn", "seeds"] == 2
    assert table.loc["dqn", "final eval success"] == "0.100 ± 0.100"  # finals 0.0 and 0.2
    assert table.loc["dqn", "best eval collisions"] == "0.000 ± 0.000"
    assert table.loc["dqn", "episodes to success ≥ 90% & collisions ≤ 2%"] == "never"
    assert table.loc["prefvec_d", "final eval success"] == "0.950 ± 0.050"  # finals 0.9 and 1.0
    assert table.loc["prefvec_d", "best eval success"] == "0.975 ± 0.025"  # bests 0.95 and 1.0
    # seed 0 first meets both thresholds at 200 episodes, seed 1 at 300
    assert table.loc["prefvec_d", "episodes to success ≥ 90% & collisions ≤ 2%"] == "250 ± 50"
    assert table.loc["prefvec_d", "wall time per run"] == "3.0 min"
    assert table.loc["prefvec_d", "final training success"] == "0.475 ± 0.025"  # finals 0.45 and 0.5
    assert table.loc["dqn", "final training collisions"] == "0.000 ± 0.000"


def test_the_rounds_table_has_every_evaluation_round_once_with_its_task_and_w(experiment):
    # a resumed trial repeats the rows between its last checkpoint and the stop: round 200 twice
    write_trial(experiment, "prefvec_s", 0, [100, 200, 200, 300], [0.1, 0.2, 0.2, 0.4], [0.3, 0.2, 0.2, 0.0],
                tasks=[0, 1, 1, 2])
    rounds = rounds_table(load_trials(experiment), "gridworld")
    assert len(rounds) == 2 * 2 + 2 * 3 + 3
    static = rounds[rounds["algorithm"] == "prefvec_s"]
    assert static["training episodes"].tolist() == [100, 200, 300]
    assert static["eval success"].tolist() == [0.1, 0.2, 0.4]
    assert static["eval collisions"].tolist() == [0.3, 0.2, 0.0]
    assert static["training success"].tolist() == [0.05, 0.1, 0.2]  # write_trial: half the evaluation's
    assert static["task"].tolist() == [0, 1, 2]
    assert static["w collision"].tolist() == [0.0, -50.0, -1000.0]
    dqn_seed1 = rounds[(rounds["algorithm"] == "dqn") & (rounds["seed"] == 1)]
    assert dqn_seed1["eval collisions"].tolist() == [0.5, 0.0]
    assert dqn_seed1["task"].isna().all()  # no curriculum
    assert rounds_table(load_trials(experiment), "intersection").empty


def test_curricula_are_one_panel_per_algorithm_with_each_seeds_moving_weight_and_switches(experiment):
    write_trial(experiment, "prefvec_s", 0, [100, 200, 300], [0.0] * 3, [0.0] * 3, tasks=[0, 0, 1])
    lines = curriculum_lines(load_trials(experiment), "gridworld")
    assert list(lines) == ["prefvec_d", "prefvec_s"]  # DQN has no curriculum
    assert [(line.seed, line.component) for line in lines["prefvec_d"]] == [(0, "collision"), (1, "collision")]
    np.testing.assert_array_equal(lines["prefvec_d"][0].switch_episodes, [200, 300])
    np.testing.assert_array_equal(lines["prefvec_d"][0].values, [0.0, -50.0, -1000.0])
    np.testing.assert_array_equal(lines["prefvec_s"][0].switch_episodes, [300])


def test_the_replayed_collision_share_is_averaged_per_task_then_over_seeds(experiment, tmp_path):
    folder = tmp_path / "compare_gridworld_y"
    nan = float("nan")
    at = [100, 200, 300, 400]
    write_trial(folder, "prefvec_d", 0, at, [0.0] * 4, [0.0] * 4, tasks=[0, 0, 1, 1], replayed_collisions=[nan, 0.2, 0.4, 0.6])
    write_trial(folder, "prefvec_d", 1, at, [0.0] * 4, [0.0] * 4, tasks=[0, 0, 1, 1], replayed_collisions=[0.1, 0.3, 0.2, 0.2])
    write_trial(folder, "prefvec_d_per", 0, at, [0.0] * 4, [0.0] * 4, tasks=[0, 1, 1, 1], replayed_collisions=[0.1, 0.1, 0.1, 0.4])
    write_trial(folder, "dqn", 0, at, [0.0] * 4, [0.0] * 4)
    table = replay_share_table(load_trials(folder), "gridworld").set_index(["algorithm", "task"])
    # prefvec_d task 0: seed 0 0.2 (NaN left out), seed 1 0.2; task 1: seeds 0.5 and 0.2
    assert table.loc[("prefvec_d", 0), "replayed collision share"] == "0.200 ± 0.000"
    assert table.loc[("prefvec_d", 1), "replayed collision share"] == "0.350 ± 0.150"
    assert table.loc[("prefvec_d_per", 1), "replayed collision share"] == "0.200 ± 0.000"
    assert table.loc[("prefvec_d_per", 1), "seeds"] == 1 and len(table) == 4  # no row for DQN
    assert replay_share_table(load_trials(experiment), "gridworld").empty  # nothing logged, no table
    written = write_report(folder, tmp_path / "report")
    assert tmp_path / "report" / "gridworld_replay.png" in written
    assert "| prefvec_d | 1 | 2 | 0.350 ± 0.150 |" in (tmp_path / "report" / "gridworld.md").read_text()


def test_mean_curve_interpolates_seeds_onto_the_episodes_they_share():
    rounds = [pd.DataFrame({"at_episodes": [0, 100], "success_rate": [0.0, 1.0]}),
              pd.DataFrame({"at_episodes": [0, 50, 100], "success_rate": [0.0, 0.0, 0.0]})]
    episodes, mean, std = mean_curve(rounds, "success_rate", points=3)
    np.testing.assert_allclose(episodes, [0, 50, 100])
    np.testing.assert_allclose(mean, [0.0, 0.25, 0.5])
    np.testing.assert_allclose(std, [0.0, 0.25, 0.5])


def test_the_command_writes_tables_and_plots(experiment, tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["report", str(experiment), "--out", str(out)]) == EXIT_OK
    assert "| prefvec_d | 2 |" in capsys.readouterr().out
    for name in ("gridworld.md", "gridworld.csv", "gridworld_rounds.csv", "gridworld_comparison.png",
                 "gridworld_curricula.png"):
        assert (out / name).stat().st_size > 0
    assert (out / "gridworld_comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(pd.read_csv(out / "gridworld.csv")) == 2
    assert len(pd.read_csv(out / "gridworld_rounds.csv")) == 2 * 2 + 2 * 3
    assert not (out / "gridworld_replay.png").exists()  # no replay metrics in this experiment


def test_a_folder_without_trials_is_a_clear_error(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == EXIT_BAD_INPUT
    assert "holds no comparison trials" in capsys.readouterr().err


def test_several_experiments_are_reported_as_one_and_a_trial_in_two_is_refused(tmp_path, capsys):
    # seed 0 in one experiment, seed 1 in another (`compare --seeds 1 --first-seed 1`): the table of
    # the two is the hand-computed table of test_the_table_holds_the_hand_computed_numbers.
    first, second = tmp_path / "compare_gridworld_a", tmp_path / "compare_gridworld_b"
    write_trial(first, "prefvec_d", 0, [100, 200, 300], [0.5, 0.95, 0.9], [0.1, 0.01, 0.0], tasks=[0, 1, 2])
    write_trial(second, "prefvec_d", 1, [100, 200, 300], [0.0, 0.5, 1.0], [0.0, 0.1, 0.0], tasks=[0, 1, 2])
    out = tmp_path / "report"
    assert main(["report", str(first), str(second), "--out", str(out)]) == EXIT_OK
    table = pd.read_csv(out / "gridworld.csv").set_index("algorithm")
    assert table.loc["prefvec_d", "seeds"] == 2
    assert table.loc["prefvec_d", "final eval success"] == "0.950 ± 0.050"
    assert table.loc["prefvec_d", "episodes to success ≥ 90% & collisions ≤ 2%"] == "250 ± 50"
    capsys.readouterr()
    assert main(["report", str(first), str(second)]) == EXIT_BAD_INPUT  # where should one report go?
    assert "--out" in capsys.readouterr().err
    write_trial(second, "prefvec_d", 0, [100], [0.0], [0.0])
    assert main(["report", str(first), str(second), "--out", str(out)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "prefvec_d seed 0 on gridworld is in both" in err and err.count("\n") == 1
    # Seeds that ran with another w_T are not one row.
    other = tmp_path / "compare_gridworld_c"
    write_trial(other, "prefvec_d", 2, [100], [0.0], [0.0], env_options={"target_preference": [-100.0, 1.0]})
    assert main(["report", str(first), str(other), "--out", str(out)]) == EXIT_BAD_INPUT
    assert "prefvec_d on gridworld ran with other env_options in" in capsys.readouterr().err


def test_a_trial_short_of_its_budget_is_left_out_while_other_seeds_have_finished(tmp_path):
    # dqn seed 2 stopped at 150 of its 300 episodes: the row is seeds 0 and 1 alone, and says so;
    # ppo has no finished seed, so its row is its unfinished one, labelled.
    folder = tmp_path / "compare_gridworld_x"
    write_trial(folder, "dqn", 0, [100, 300], [0.0, 0.4], [0.0, 0.0], episodes=300)
    write_trial(folder, "dqn", 1, [100, 300], [0.0, 0.2], [0.5, 0.0], episodes=300)
    write_trial(folder, "dqn", 2, [100, 150], [0.0, 1.0], [0.0, 0.0], episodes=300)
    write_trial(folder, "ppo", 0, [100], [0.5], [0.0], episodes=300)
    written = write_report(folder)
    table = pd.read_csv(folder / "report" / "gridworld.csv").set_index("algorithm")
    assert table.loc["dqn", "seeds"] == 2
    assert table.loc["dqn", "final eval success"] == "0.300 ± 0.100"  # not 0.533: seed 2's 1.0 at 150 is out
    assert table.loc["ppo (matched), unfinished", "seeds"] == 1
    assert "dqn seed 2 (at 150 episodes)" in (folder / "report" / "gridworld.md").read_text()
    rounds = pd.read_csv(folder / "report" / "gridworld_rounds.csv")
    assert len(rounds) == 7  # the rounds file keeps every trial, with whether it finished
    finished = rounds.groupby(["algorithm", "seed"])["finished"].all().to_dict()
    assert finished == {("dqn", 0): True, ("dqn", 1): True, ("dqn", 2): False, ("ppo (matched)", 0): False}
    assert folder / "report" / "gridworld_comparison.png" in written


def test_the_figure_draws_both_presets_of_a_baseline_in_its_colour_and_the_matched_one_dashed():
    styles = line_styles(["dqn", "ppo (paper)", "ppo (matched)", "ppo (matched), unfinished", "prefvec_d"])
    assert styles["ppo (paper)"]["color"] == styles["ppo (matched)"]["color"] == \
        styles["ppo (matched), unfinished"]["color"]
    assert (styles["ppo (paper)"]["linestyle"], styles["ppo (matched)"]["linestyle"]) == ("-", "--")
    assert len({styles[label]["color"] for label in ("dqn", "ppo (paper)", "prefvec_d")}) == 3


def test_label_by_makes_experiments_at_other_settings_rows_side_by_side(tmp_path, capsys):
    # The paper's Fig. 2c: DQN at w_collision -1000 and -1e6, seed 0 each, and the ego at rest at -1e6.
    at_1000, at_1e6, at_rest = (tmp_path / f"compare_gridworld_{name}" for name in ("a", "b", "c"))
    write_trial(at_1000, "dqn", 0, [100, 200], [0.0, 0.4], [0.0, 0.2], env_options={"target_preference": [-1000, 1]})
    write_trial(at_1000, "dqn", 1, [100, 200], [0.0, 0.6], [0.0, 0.0], env_options={"target_preference": [-1000, 1]})
    write_trial(at_1e6, "dqn", 0, [100, 200], [0.0, 0.1], [0.0, 0.0], env_options={"target_preference": [-1e6, 1.0]})
    write_trial(at_rest, "dqn", 0, [100, 200], [0.0, 0.0], [0.0, 0.0],
                env_options={"target_preference": [-1000000, 1], "initial_ego_speed_ms": 0})
    out = tmp_path / "report"
    dirs = [str(at_1000), str(at_1e6), str(at_rest)]
    assert main(["report", *dirs, "--out", str(out), "--label-by", "target_preference",
                 "--label-by", "initial_ego_speed_ms"]) == EXIT_OK
    table = pd.read_csv(out / "gridworld.csv").set_index("algorithm")
    assert table["final eval success"].to_dict() == {
        "dqn, target_preference=[-1000, 1], initial_ego_speed_ms=default": "0.500 ± 0.100",
        "dqn, target_preference=[-1e6, 1], initial_ego_speed_ms=default": "0.100 ± 0.000",
        "dqn, target_preference=[-1e6, 1], initial_ego_speed_ms=0": "0.000 ± 0.000"}
    rounds = pd.read_csv(out / "gridworld_rounds.csv")
    assert rounds.groupby("algorithm").size().to_dict() == {label: n for label, n in zip(table.index, (4, 2, 2))}
    capsys.readouterr()
    # Without the setting that differs they are still refused, and the error names the way out.
    assert main(["report", *dirs, "--out", str(out), "--label-by", "initial_ego_speed_ms"]) == EXIT_BAD_INPUT
    assert "--label-by the setting that differs" in capsys.readouterr().err
    assert main(["report", *dirs, "--out", str(out), "--label-by", "target_preferences"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "--label-by target_preferences: no trial sets target_preferences" in err and err.count("\n") == 1


def test_label_by_rows_get_their_own_colours_while_presets_share_one():
    styles = line_styles(["dqn, target_preference=[-100, 1]", "dqn, target_preference=[-1e6, 1]",
                          "ppo (paper), rho=0.1", "ppo (matched), rho=0.1", "ppo (matched), rho=0.1, unfinished"])
    assert styles["dqn, target_preference=[-100, 1]"]["color"] != styles["dqn, target_preference=[-1e6, 1]"]["color"]
    assert styles["ppo (paper), rho=0.1"]["color"] == styles["ppo (matched), rho=0.1, unfinished"]["color"]
    assert styles["ppo (matched), rho=0.1"]["linestyle"] == "--"


def test_long_row_labels_widen_the_figure_and_leave_the_axes_their_width(tmp_path):
    # Seven --label-by rows as long as Fig. 2c's: the legend beside the axes must not squeeze them.
    rounds = pd.DataFrame({"at_episodes": [0, 500], "success_rate": [0.0, 0.5], "collision_rate": [0.2, 0.1]})
    labels = [f"prefvec_d, target_preference=[-{10 ** k}, 1], initial_ego_speed_ms=default" for k in range(7)]
    figure = comparison_figure({label: [rounds] for label in labels}, "merge")
    width = figure.get_size_inches()[0]
    top, bottom = figure.axes
    assert min(top.get_position().width, bottom.get_position().width) * width > 5.5  # of the figure's 7 in
    assert len(top.get_legend().get_texts()) == 7
    # The saved image holds the legend: wider than the 7-inch figure at 120 dpi.
    plot_comparison({label: [rounds] for label in labels}, "merge", tmp_path / "merge_comparison.png")
    png = (tmp_path / "merge_comparison.png").read_bytes()
    assert int.from_bytes(png[16:20], "big") > 1.5 * 7 * 120  # the IHDR width in pixels
