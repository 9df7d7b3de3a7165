"""runs.jsonl: each start and --resume of an experiment says what ran it."""

import json
import subprocess

from rllib_prefvec.harness.provenance import SOURCE_TREE, machine, read_runs, record_run


def test_each_start_appends_the_command_commit_and_machine(tmp_path):
    experiment = tmp_path / "compare_gridworld_x"
    assert read_runs(experiment) == []
    first = record_run(experiment, resumed=False, argv=["prefvec", "compare", "--env", "gridworld"])
    record_run(experiment, resumed=True, argv=["prefvec", "compare", "--env", "gridworld", "--resume"])
    runs = read_runs(experiment)
    assert runs == [json.loads(line) for line in (experiment / "runs.jsonl").read_text().splitlines()]
    assert [run["resumed"] for run in runs] == [False, True] and runs[0] == first
    assert runs[1]["command"][-1] == "--resume"
    head = subprocess.run(["git", "-C", str(SOURCE_TREE), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:  # the tests run from a checkout (CI: a fresh clone)
        assert runs[0]["commit"] == head.stdout.strip() and len(runs[0]["commit"]) == 40
    assert runs[0]["versions"]["ray"] == "2.61.0" and runs[0]["versions"]["torch"].startswith("2.13.0")
    assert runs[0]["machine"]["logical_cpus"] >= 1 and runs[0]["machine"] == machine()


def test_the_archive_copies_the_runs_beside_each_trial(tmp_path):
    from rllib_prefvec.harness.archive import archive_experiments
    from tests.test_report import write_trial

    experiment = tmp_path / "compare_gridworld_x"
    write_trial(experiment, "dqn", 0, [100, 200], [0.0, 0.0], [0.0, 0.0], episodes=200)
    write_trial(experiment, "dqn", 1, [100, 200], [0.0, 0.2], [0.5, 0.0], episodes=200)
    record_run(experiment, resumed=False, argv=["prefvec", "compare"])
    record_run(experiment, resumed=True, argv=["prefvec", "compare", "--resume"])
    written, _ = archive_experiments([experiment], tmp_path / "archive")
    assert len(written) == 2
    for folder in written:
        assert read_runs(folder) == read_runs(experiment)
