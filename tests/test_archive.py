"""`prefvec archive`: a report read from the archive equals the report read from the experiment."""

import json

import pandas as pd
import pytest

from rllib_prefvec.harness.archive import archive_experiments
from rllib_prefvec.harness.cli import EXIT_BAD_INPUT, EXIT_OK, main
from rllib_prefvec.harness.report import load_trials, replay_share_table, rounds_table, summary_table
from tests.test_report import write_trial


def write_result_json_trial(experiment, algo, seed, rows, **params):
    """A trial as Tune writes it: nested results, one JSON line per iteration, plus keys no report reads."""
    trial = experiment / f"{algo}_seed{seed}"
    trial.mkdir(parents=True)
    (trial / "params.json").write_text(json.dumps({"env": "gridworld", "algo": algo, "seed": seed, **params}))
    lines = []
    for i, (episodes, success, collision, task) in enumerate(rows):
        lines.append(json.dumps({
            "episodes_total": episodes, "time_total_s": 10.0 * (i + 1), "success_rate": success / 3,
            "collision_rate": collision / 3, "training_iteration": i + 1,
            "eval": {"success_rate": success, "collision_rate": collision, "at_episodes": episodes},
            "curriculum": {"task": task, "w": {"collision": [0.0, -3.89, -1000.0][task], "goal": 1.0}},
            "replay": {"collision_fraction": 0.1 * (task + 1) / 3},
            "learners": {"default_policy": {"loss": 1.23456789}}, "config": {"lr": 1e-3}, "hostname": "vm"}))
    (trial / "result.json").write_text("\n".join(lines) + "\n")
    (trial / "progress.csv").write_text("stale,columns\n1,2\n")  # result.json is what is read


@pytest.fixture
def experiment(tmp_path):
    folder = tmp_path / "compare_gridworld_x"
    write_trial(folder, "dqn", 0, [100, 200], [0.0, 0.0], [0.0, 0.0], episodes=200)
    write_trial(folder, "dqn", 1, [100, 200], [0.0, 0.2], [0.5, 0.0], episodes=200)
    write_result_json_trial(folder, "prefvec_d", 0, [(100, 0.5, 0.1, 0), (200, 0.97, 0.01, 1), (200, 0.97, 0.01, 1),
                                                     (300, 0.93, 0.0, 2)], episodes=300)
    write_result_json_trial(folder, "prefvec_d", 1, [(100, 0.0, 0.0, 0), (300, 1.0, 0.0, 2)], episodes=300)
    write_trial(folder, "dqn", 2, [100], [0.3], [0.0], episodes=200)  # unfinished: 100 of 200 episodes
    return folder


def test_the_archive_reports_as_the_experiment_does_and_leaves_unfinished_trials_behind(experiment, tmp_path):
    archive = tmp_path / "archive"
    written, unfinished = archive_experiments([experiment], archive)
    assert sorted(path.name for path in written) == ["gridworld-dqn-seed0", "gridworld-dqn-seed1",
                                                     "gridworld-prefvec-d-seed0", "gridworld-prefvec-d-seed1"]
    assert [(t.algo, t.seed, t.episodes_reached) for t in unfinished] == [("dqn", 2, 100)]
    source = [t for t in load_trials(experiment) if t.finished]
    copy = load_trials(archive)
    pd.testing.assert_frame_equal(summary_table(copy), summary_table(source))
    pd.testing.assert_frame_equal(rounds_table(copy, "gridworld"), rounds_table(source, "gridworld"))
    pd.testing.assert_frame_equal(replay_share_table(copy, "gridworld"), replay_share_table(source, "gridworld"))
    kept = pd.read_csv(archive / "gridworld-prefvec-d-seed0" / "progress.csv")
    assert "learners/default_policy/loss" not in kept and "hostname" not in kept and "config/lr" not in kept
    assert kept["curriculum/w/collision"].tolist() == [0.0, -3.89, -3.89, -1000.0]


def test_a_second_archive_run_adds_only_the_trials_finished_since(experiment, tmp_path):
    archive = tmp_path / "archive"
    archive_experiments([experiment], archive)
    write_trial(experiment, "dqn", 3, [100, 200], [1.0, 1.0], [0.0, 0.0], episodes=200)
    written, _ = archive_experiments([experiment], archive)
    assert [path.name for path in written] == ["gridworld-dqn-seed3"]
    assert summary_table(load_trials(archive)).set_index("algorithm").loc["dqn", "seeds"] == 3
    # The same seed from another experiment would be averaged twice: refused, nothing written.
    other = tmp_path / "compare_gridworld_y"
    write_trial(other, "dqn", 0, [100, 200], [1.0, 1.0], [0.0, 0.0], episodes=200)
    write_trial(other, "dqn", 4, [100, 200], [1.0, 1.0], [0.0, 0.0], episodes=200)
    with pytest.raises(ValueError, match="dqn seed 0 on gridworld is in both"):
        archive_experiments([other], archive)
    assert not (archive / "gridworld-dqn-seed4").exists()


def test_the_command_archives_and_refuses_seeds_that_ran_otherwise(experiment, tmp_path, capsys):
    archive = tmp_path / "archive"
    assert main(["archive", str(experiment), "--out", str(archive)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "wrote 4 trials" in out and "left behind dqn seed 2 on gridworld: unfinished at 100 episodes" in out
    assert main(["report", str(archive), "--out", str(tmp_path / "report")]) == EXIT_OK
    other = tmp_path / "compare_gridworld_z"
    write_trial(other, "dqn", 5, [100, 400], [0.0, 0.0], [0.0, 0.0], episodes=400)
    capsys.readouterr()
    assert main(["archive", str(other), "--out", str(archive)]) == EXIT_BAD_INPUT
    assert "dqn on gridworld ran with other episodes" in capsys.readouterr().err


def test_an_out_path_that_is_a_file_is_refused_in_one_line(experiment, tmp_path, capsys):
    taken = tmp_path / "archive.txt"
    taken.write_text("not an archive\n")
    assert main(["archive", str(experiment), "--out", str(taken)]) == EXIT_BAD_INPUT
    assert capsys.readouterr().err.strip() == f"prefvec archive: error: --out {taken} is a file: pass a folder " \
                                              "(new, or an archive to add to)"
    assert taken.read_text() == "not an archive\n"
