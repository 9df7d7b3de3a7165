"""`prefvec compare`: one Tune run over algorithms x seeds, common keys, and resuming an interrupted run."""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from rllib_prefvec.harness.cli import EXIT_BAD_INPUT, EXIT_OK, main
from rllib_prefvec.harness.compare import outcome_of, trial_metrics
from rllib_prefvec.harness.experiments import latest_experiment
from rllib_prefvec.harness.provenance import read_runs
from rllib_prefvec.envs.gridworld import GridWorldEnv

REPOSITORY = Path(__file__).resolve().parents[1]
GRID_W_T = GridWorldEnv.target_preference


def test_trial_metrics_keep_the_common_keys_the_curriculum_and_the_replay_share():
    result = {"episodes_total": 12, "env_steps_total": 99, "collision_rate": 0.5, "success_rate": 0.25,
              "episode_return_mean": -3.0, "eval": {"success_rate": 1.0, "num_episodes": 5},
              "curriculum": {"task": 1, "w": {"collision": -2.0, "goal": 1.0}, "switched_at_episodes": [6]},
              "replay": {"collision_fraction": 0.3, "goal_fraction": 0.1}, "learners": {"huge": "nested"}}
    metrics = trial_metrics(result)
    assert metrics["episodes_total"] == 12 and metrics["eval"]["success_rate"] == 1.0
    assert metrics["eval"]["collision_rate"] != metrics["eval"]["collision_rate"]  # NaN: not measured
    assert metrics["curriculum"] == {"task": 1, "w": {"collision": -2.0, "goal": 1.0}}
    assert metrics["replay"] == {"collision_fraction": 0.3, "goal_fraction": 0.1}
    assert "learners" not in metrics
    assert "replay" not in trial_metrics({"episodes_total": 1})  # baselines have none


@pytest.mark.parametrize("argv, message", [
    (["--algos", "dqn,nope"], "unknown algorithm 'nope'"),
    (["--algos", "dqn,dqn"], "names an algorithm twice"),
    (["--algos", ","], "at least one algorithm"),
])
def test_bad_algorithm_lists_are_refused_before_ray_starts(argv, message, capsys):
    code = main(["compare", "--env", "gridworld", "--episodes", "10", *argv])
    assert code == EXIT_BAD_INPUT and message in capsys.readouterr().err


@pytest.mark.integration
def test_resume_with_nothing_to_resume_says_so(tmp_path, capsys):
    code = main(["compare", "--env", "gridworld", "--algos", "dqn", "--episodes", "10", "--resume",
                 "--storage", str(tmp_path)])
    assert code == EXIT_BAD_INPUT and "no comparison of 'gridworld' to continue" in capsys.readouterr().err


def progress_rows(trial_dir: Path) -> list[dict]:
    path = trial_dir / "progress.csv"
    if not path.exists():
        return []
    with open(path) as handle:
        return list(csv.DictReader(handle))


@pytest.mark.integration
def test_rllib_prefvec_and_omnisafe_trials_run_in_one_experiment_with_the_common_keys(tmp_path, capsys):
    # --set / --curriculum reach the PrefVeC trial alone (DQN has no psi_network to take), --rllib-set
    # the RLlib baseline alone (test_rllib_settings_reach_the_rllib_baselines_alone).
    code = main(["compare", "--env", "gridworld", "--algos", "prefvec_d,dqn,cpo", "--seeds", "1", "--episodes", "40",
                 "--eval-episodes", "4", "--storage", str(tmp_path), "--set", "psi_network=shared",
                 "--curriculum", "max_tasks=2", "--omnisafe-set", "algo_cfgs.update_iters=2",
                 "--rllib-set", "lr=0.0005"])
    assert code == EXIT_OK, capsys.readouterr().err[-3000:]
    (experiment,) = tmp_path.iterdir()
    trials = {path.name: path for path in experiment.iterdir() if (path / "progress.csv").exists()}
    assert set(trials) == {"prefvec_d_seed0", "dqn_seed0", "cpo_seed0"}
    for name, trial in trials.items():
        last = progress_rows(trial)[-1]
        assert int(last["episodes_total"]) >= 40 and int(float(last["eval/num_episodes"])) == 4
        # GridWorld's return under w_T is -1000 for a collision, 1 for the goal, 0 otherwise: the
        # return each trial reports and its outcome rates are counted apart and must agree.
        for prefix in ("", "eval/"):
            assert float(last[f"{prefix}episode_return_mean"]) == pytest.approx(
                GRID_W_T[0] * float(last[f"{prefix}collision_rate"]) + GRID_W_T[1] * float(last[f"{prefix}success_rate"]))
        assert ("curriculum/task" in last) == name.startswith("prefvec")
        params = json.loads((trial / "params.json").read_text())
        assert params["algo"] == name.split("_seed")[0]
        assert params["prefvec_training"] == {"psi_network": "shared"} and params["prefvec_curriculum"] == {"max_tasks": 2}
        assert params["omnisafe_settings"] == {"algo_cfgs": {"update_iters": 2}}
        assert params["rllib_settings"] == {"lr": 0.0005}
    # --omnisafe-set reached OmniSafe's own config (its default update_iters is 10).
    (omnisafe_config,) = (trials["cpo_seed0"] / "omnisafe").glob("*/*/config.json")
    assert json.loads(omnisafe_config.read_text())["algo_cfgs"]["update_iters"] == 2
    # Two tasks (the default is 6): the curriculum ends in task 1, never beyond.
    prefvec_rows = progress_rows(trials["prefvec_d_seed0"])
    assert max(int(float(row["curriculum/task"])) for row in prefvec_rows) == 1
    # The report reads this real experiment back.
    assert main(["report", str(experiment)]) == EXIT_OK
    report = (experiment / "report" / "gridworld.md").read_text()
    assert "| dqn | 1 |" in report and "| prefvec_d | 1 |" in report and "| cpo (matched) | 1 |" in report
    assert (experiment / "report" / "gridworld_comparison.png").stat().st_size > 0
    assert (experiment / "report" / "gridworld_curricula.png").stat().st_size > 0


def test_the_outcome_lists_trials_stopped_before_their_first_report_as_unfinished(tmp_path):
    from ray.tune import Result

    def result(name, metrics=None, error=None):
        return Result(metrics=metrics, checkpoint=None, error=error, path=str(tmp_path / name))

    config = {"algo": "dqn", "episodes": 100, "stop_at_episodes": 50}
    outcome = outcome_of([
        result("dqn_seed0", {"config": config, "episodes_total": 51}),  # past --stop-at: done
        result("dqn_seed1", {"config": config, "episodes_total": 49}),
        result("dqn_seed2"),  # Ctrl+C while it was being built: no report at all
        result("dqn_seed3", {"config": config, "episodes_total": 10}, error=RuntimeError("env broke")),
    ], str(tmp_path), episodes=100)
    assert outcome.unfinished == ["dqn_seed1", "dqn_seed2"]
    assert outcome.errors == {"dqn_seed3": "env broke"}
    assert set(outcome.trial_paths) == {f"dqn_seed{seed}" for seed in range(4)}


RUN_ON_ONE_CPU = textwrap.dedent("""
    import json, sys, ray
    from rllib_prefvec.harness.compare import run_comparison
    ray.init(num_cpus=1, include_dashboard=False)  # one trial at a time: a known order
    # No updates (learning never starts), so each trial only samples and is done in seconds.
    outcome = run_comparison(env="gridworld", algos=["prefvec_d"], seeds=[0, 1], episodes=int(sys.argv[2]),
                             storage=sys.argv[1], eval_episodes=2, resume=sys.argv[3] == "resume",
                             progress_interval_s=1,
                             prefvec_training={"num_steps_sampled_before_learning_starts": 10**9})
    # Ray echoes the trials' output from a thread of its own until it shuts down; under load its
    # last lines (a trial worker's exit) came between print()'s separate writes and split the line.
    ray.shutdown()
    sys.stdout.write("UNFINISHED " + json.dumps(outcome.unfinished) + "\\n")
""")


def run_comparison_process(storage: Path, episodes: int, mode: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-u", "-c", RUN_ON_ONE_CPU, str(storage), str(episodes), mode],
                            cwd=REPOSITORY, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def unfinished_trials(output: str) -> list[str]:
    (listed,) = re.findall(r"UNFINISHED (\[.*?\])", output)
    return json.loads(listed)


@pytest.mark.integration
def test_a_comparison_stopped_by_sigterm_resumes_without_redoing_finished_trials(tmp_path):
    # SIGTERM (`kill PID`) must stop the run as Ctrl+C does: the driver reports which trials are
    # unfinished and exits; Ray's own SIGTERM handler would kill it on the spot.
    # On one CPU the second trial starts once the first is done. The signal goes at the second
    # trial's first progress line on the driver's output (the trial folders on disk are written
    # late and at varying times, so waiting for them let the trial finish first on a fast machine).
    # Unloaded, the trial went from ~130 episodes at its first line to ~770 at its stop.
    episodes = 2000
    process = run_comparison_process(tmp_path, episodes, "fresh")
    lines = []
    try:
        for line in process.stdout:  # ends when the driver exits
            lines.append(line)
            if line.startswith("[prefvec_d_seed1] episodes"):
                break
        else:
            pytest.fail("the second trial never reported:\n" + "".join(lines)[-3000:])
        os.kill(process.pid, signal.SIGTERM)  # the driver alone, as `kill PID` does
        rest, _ = process.communicate(timeout=120)
        output = "".join(lines) + rest
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 0, output[-3000:]
    assert unfinished_trials(output) == ["prefvec_d_seed1"]
    (experiment,) = tmp_path.glob("compare_gridworld_*")
    assert int(progress_rows(experiment / "prefvec_d_seed0")[-1]["episodes_total"]) >= episodes
    assert int(progress_rows(experiment / "prefvec_d_seed1")[-1]["episodes_total"]) < episodes
    finished_mtime = (experiment / "prefvec_d_seed0" / "progress.csv").stat().st_mtime_ns

    resumed = run_comparison_process(tmp_path, episodes, "resume")
    output, _ = resumed.communicate(timeout=400)
    assert resumed.returncode == 0, output[-3000:]
    assert unfinished_trials(output) == []
    assert list(tmp_path.glob("compare_gridworld_*")) == [experiment]  # the same experiment, continued
    assert (experiment / "prefvec_d_seed0" / "progress.csv").stat().st_mtime_ns == finished_mtime  # not redone
    assert int(progress_rows(experiment / "prefvec_d_seed1")[-1]["episodes_total"]) >= episodes
    runs = read_runs(experiment)  # the start and the continuation, each with its command
    assert [(run["resumed"], run["command"][-1]) for run in runs] == [(False, "fresh"), (True, "resume")]


@pytest.mark.integration
@pytest.mark.single_core
def test_a_resumed_prefvec_trial_continues_its_task_epsilon_buffer_and_evaluation_schedule(two_cpu_ray, tmp_path):
    import numpy as np
    from ray.rllib.core import DEFAULT_MODULE_ID

    from rllib_prefvec.harness.checkpoints import restore_trial, save_trial
    from rllib_prefvec.harness.registry import get_env
    from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config

    settings = TrialSettings(env=get_env("gridworld"), episodes=300, seed=0, eval_interval_episodes=40, eval_episodes=5)

    def build():
        return build_algorithm_config("prefvec_d", settings).build_algo()

    def snapshot(algo):
        module = algo.learner_group._learner.module[DEFAULT_MODULE_ID].unwrapped()
        (metrics,) = [c for c in algo.callbacks if c.__class__.__name__ == "EpisodeOutcomeMetrics"]
        buffer = algo.local_replay_buffer
        return {
            "curriculum": algo.curriculum_state(),
            "module": (int(module.active_task), module.preferences.tolist(), float(module.epsilon)),
            "stored": buffer.get_num_timesteps(),
            "observations": np.concatenate([episode.get_observations() for episode in buffer.episodes]),
            "metrics": metrics.get_state(),
        }

    algo = build()
    try:
        while algo.curriculum_state()["task"] == 0:  # into task 1, past an evaluation round
            algo.train()
        algo.train()
        saved = snapshot(algo)
        save_trial(algo, str(tmp_path / "checkpoint"))
    finally:
        algo.stop()
    resumed = build()
    try:
        restore_trial(resumed, str(tmp_path / "checkpoint"))
        restored = snapshot(resumed)
    finally:
        resumed.stop()

    assert saved["curriculum"]["task"] >= 1 and saved["stored"] > 0
    assert saved["metrics"]["next_eval_at"] > 40 and saved["metrics"]["latest_eval"]["num_episodes"] == 5
    np.testing.assert_array_equal(restored.pop("observations"), saved.pop("observations"))
    assert restored == saved


@pytest.mark.integration
@pytest.mark.single_core
def test_a_checkpoint_cut_off_mid_write_resumes_from_the_one_kept_before_it(two_cpu_ray, tmp_path):
    import torch
    from ray.rllib.core import DEFAULT_MODULE_ID

    from rllib_prefvec.harness.checkpoints import (CHECKPOINTS_KEPT, checkpoint_is_complete, restore_newest_complete,
                                                   restore_trial, save_trial)
    from rllib_prefvec.harness.registry import get_env
    from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config

    assert CHECKPOINTS_KEPT == 2
    settings = TrialSettings(env=get_env("gridworld"), episodes=300, seed=0, eval_interval_episodes=300,
                             eval_episodes=2)

    def weights(algo):
        module = algo.learner_group._learner.module[DEFAULT_MODULE_ID].unwrapped()
        return [p.detach().clone() for p in module.parameters()]

    trial = tmp_path / "trial"
    algo = build_algorithm_config("prefvec_d", settings).training(num_steps_sampled_before_learning_starts=64)
    algo = algo.build_algo()
    try:
        saved = []
        for index in range(2):  # two checkpoints, as Tune keeps them, with training between
            for _ in range(3):
                algo.train()
            save_trial(algo, str(trial / f"checkpoint_00000{index}"))
            saved.append((weights(algo), algo.curriculum_state()))
    finally:
        algo.stop()
    assert not all(torch.equal(a, b) for a, b in zip(saved[0][0], saved[1][0]))
    newest = trial / "checkpoint_000001"
    assert checkpoint_is_complete(newest)
    # What a kill during the copy leaves: the biggest file cut short.
    biggest = max((path for path in newest.rglob("*") if path.is_file()), key=lambda p: p.stat().st_size)
    biggest.write_bytes(biggest.read_bytes()[: biggest.stat().st_size // 2])
    assert not checkpoint_is_complete(newest)

    resumed = build_algorithm_config("prefvec_d", settings).build_algo()
    try:
        with pytest.warns(UserWarning, match="checkpoint_000001 is incomplete .* resuming from .*checkpoint_000000"):
            assert restore_newest_complete(resumed, newest) == trial / "checkpoint_000000"
        assert all(torch.equal(a, b) for a, b in zip(weights(resumed), saved[0][0]))
        assert resumed.curriculum_state() == saved[0][1]
        (trial / "checkpoint_000000" / "checkpoint_manifest.json").unlink()
        with pytest.raises(RuntimeError, match="no complete checkpoint"):
            restore_newest_complete(resumed, newest)
        # A trial whose checkpoints all predate manifests is restored from Tune's latest, unchecked.
        intact = trial / "checkpoint_000002"
        save_trial(resumed, str(intact))
        for folder in trial.iterdir():
            (folder / "checkpoint_manifest.json").unlink(missing_ok=True)
        assert restore_newest_complete(resumed, intact) == intact
    finally:
        resumed.stop()
    # The DQN baseline's checkpoints hold its replay buffer too (RLlib's new stack drops it).
    dqn = build_algorithm_config("dqn", settings).build_algo()
    try:
        for _ in range(2):
            dqn.train()
        stored = dqn.local_replay_buffer.get_num_timesteps()
        save_trial(dqn, str(tmp_path / "dqn"))
    finally:
        dqn.stop()
    dqn = build_algorithm_config("dqn", settings).build_algo()
    try:
        restore_trial(dqn, str(tmp_path / "dqn"))
        assert stored > 0 and dqn.local_replay_buffer.get_num_timesteps() == stored
    finally:
        dqn.stop()


def test_an_experiment_stopped_before_some_trials_started_still_has_all_its_algorithms_and_seeds(tmp_path):
    from rllib_prefvec.harness.experiments import experiment_settings

    # Tune makes every trial's folder when the run starts; params.json only once a trial starts.
    experiment = tmp_path / "compare_gridworld_20261221-025147"
    for label in ("ppo_seed0", "cpo_seed0", "ppo_seed1", "cpo_seed1", "prefvec_d_per_seed1"):
        (experiment / label).mkdir(parents=True)
    (experiment / "report").mkdir()
    (experiment / "ppo_seed0" / "params.json").write_text(json.dumps(
        {"algo": "ppo", "seed": 0, "episodes": 20000, "baselines": "paper"}))
    settings = experiment_settings(experiment)
    assert settings["algos"] == ["cpo", "ppo", "prefvec_d_per"] and settings["seeds"] == [0, 1]
    assert settings["baselines"] == "paper" and settings["stop_at_episodes"] == 20000


def test_resume_continues_the_experiment_started_with_the_same_settings_and_names_the_newest_otherwise(tmp_path, capsys):
    def experiment(name, seeds, **extra):
        folder = tmp_path / f"compare_gridworld_{name}"
        for seed in seeds:
            (folder / f"dqn_seed{seed}").mkdir(parents=True)
            params = {"algo": "dqn", "seed": seed, "episodes": 10, "stop_at_episodes": 10, **extra}
            (folder / f"dqn_seed{seed}" / "params.json").write_text(json.dumps(params))
        (folder / "tuner.pkl").write_bytes(b"")  # what Tune.can_restore looks for
        return folder

    seed0 = experiment("20261218-100000", [0])  # started before --baselines existed: "matched"
    seeds12 = experiment("20261218-110000", [1, 2], baselines="matched", env_options={})
    wanted = {"algos": ["dqn"], "episodes": 10, "stop_at_episodes": 10, "baselines": "matched", "env_options": {},
              "time_limit": "terminal", "prefvec_training": {}, "prefvec_curriculum": {}, "omnisafe_settings": {},
              "rllib_settings": {}}
    assert latest_experiment(tmp_path, "gridworld", {**wanted, "seeds": [0]}) == seed0
    assert latest_experiment(tmp_path, "gridworld", {**wanted, "seeds": [1, 2]}) == seeds12
    assert latest_experiment(tmp_path, "gridworld") == seeds12
    code = main(["compare", "--env", "gridworld", "--algos", "dqn", "--episodes", "10", "--seeds", "1",
                 "--baselines", "paper", "--resume", "--storage", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT and "was started with these settings; the newest, compare_gridworld_20261218-110000" in err


def result_rows(trial_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (trial_dir / "result.json").read_text().splitlines() if line.strip()]


@pytest.mark.integration
@pytest.mark.single_core
def test_resume_with_a_later_stop_at_continues_finished_trials_from_their_checkpoints(two_cpu_ray, tmp_path):

    from rllib_prefvec.harness.checkpoints import EPISODES_FILE
    from rllib_prefvec.harness.compare import run_comparison
    from rllib_prefvec.harness.experiments import experiment_settings
    from rllib_prefvec.harness.report import load_trials

    # 3,000 episodes over 6 tasks: a switch every 500 episodes. No updates, so each run only samples
    # (~150 episodes per iteration).
    def compare(stop_at):
        return run_comparison(env="gridworld", algos=["prefvec_d"], seeds=[0], episodes=3000, storage=tmp_path,
                              eval_episodes=2, resume=stop_at != 600, stop_at_episodes=stop_at,
                              prefvec_training={"num_steps_sampled_before_learning_starts": 10**9})

    first = compare(600)
    (experiment,) = tmp_path.glob("compare_gridworld_*")
    trial = experiment / "prefvec_d_seed0"
    before = result_rows(trial)
    assert first.unfinished == [] and 600 <= before[-1]["episodes_total"] < 1200
    assert before[-1]["curriculum"]["task"] == 1
    (checkpoint,) = [path for path in trial.glob("checkpoint_*") if (path / EPISODES_FILE).exists()][-1:]

    continued = compare(1200)
    rows = result_rows(trial)
    assert continued.unfinished == [] and continued.experiment_path == str(experiment)
    assert list(tmp_path.glob("compare_gridworld_*")) == [experiment]
    assert rows[: len(before)] == before  # the first run's rows stay, the new ones follow them
    new = rows[len(before):]
    assert new[0]["episodes_total"] > before[-1]["episodes_total"]  # from the checkpoint, not from 0
    assert new[0]["training_iteration"] == before[-1]["training_iteration"] + 1
    assert new[-1]["episodes_total"] >= 1200 and new[-1]["curriculum"]["task"] == 2
    assert {row["stop_at_episodes"] for row in before} == {600} and {row["stop_at_episodes"] for row in new} == {1200}
    assert experiment_settings(experiment)["stop_at_episodes"] == 1200
    assert load_trials(experiment)[0].settings["stop_at_episodes"] == 1200

    again = compare(1200)  # nothing left to do: the trial is not resumed again
    assert again.unfinished == [] and result_rows(trial) == rows
    with pytest.raises(ValueError, match="no comparison of 'gridworld' .* was started with these settings"):
        compare(900)  # an earlier stop than the experiment ran to is not a continuation


def test_a_comparison_with_omnisafe_trials_is_not_continued_past_its_stop(tmp_path):
    from rllib_prefvec.harness.compare import run_comparison

    folder = tmp_path / "compare_gridworld_20261221-100000"
    for algo in ("cpo", "dqn"):
        (folder / f"{algo}_seed0").mkdir(parents=True)
        params = {"algo": algo, "seed": 0, "episodes": 100, "stop_at_episodes": 10}
        (folder / f"{algo}_seed0" / "params.json").write_text(json.dumps(params))
    (folder / "tuner.pkl").write_bytes(b"")  # what Tune.can_restore looks for
    with pytest.raises(ValueError, match=r"cannot take compare_gridworld_20261221-100000 past .* OmniSafe trials \(cpo\)"):
        run_comparison(env="gridworld", algos=["cpo", "dqn"], seeds=[0], episodes=100, storage=tmp_path,
                       resume=True, stop_at_episodes=20)
    assert not (folder / "stop_at.json").exists()


def test_rllib_settings_reach_the_rllib_baselines_alone():
    from rllib_prefvec.harness.compare import _algorithm_config, _settings

    trial = {"env": "gridworld", "episodes": 100, "seed": 0, "num_env_runners": 0, "num_cpus_per_env_runner": 1.0,
             "eval_interval_episodes": 50, "eval_episodes": 5, "baselines": "paper",
             "rllib_settings": {"lr": 2e-3, "model_config.fcnet_hiddens": [64, 32]}}
    ppo = _algorithm_config({**trial, "algo": "ppo"}, _settings(trial, None))
    assert ppo.lr == 2e-3 and ppo.model_config["fcnet_hiddens"] == [64, 32]
    assert ppo.model_config["fcnet_activation"] == "tanh"  # the rest of the paper preset's model stays
    assert ppo.num_epochs == 30  # and of its training settings
    stock = _algorithm_config({**trial, "algo": "ppo", "rllib_settings": {}}, _settings(trial, None))
    assert stock.lr == 5e-5 and stock.model_config["fcnet_hiddens"] == [256, 256]
    prefvec = _algorithm_config({**trial, "algo": "prefvec_d"}, _settings(trial, None))
    default = _algorithm_config({**trial, "algo": "prefvec_d", "rllib_settings": {}}, _settings(trial, None))
    assert prefvec.lr == default.lr != 2e-3
