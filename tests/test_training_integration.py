"""`prefvec train` end to end on a real local Ray: results, checkpoints, 2 runners on 2 CPUs, failures."""

import csv
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rllib_prefvec.harness import registry
from rllib_prefvec.harness.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_TRIAL_FAILED, main
from tests.broken_env import BROKEN_ID, BROKEN_MESSAGE

pytestmark = pytest.mark.integration

COMMON_KEYS = ["episodes_total", "env_steps_total", "collision_rate", "success_rate", "episode_return_mean",
               "eval/collision_rate", "eval/success_rate", "eval/num_episodes", "eval/at_episodes"]


def only_trial_dir(storage: Path) -> Path:
    (experiment,) = [p for p in storage.iterdir() if p.is_dir()]
    (trial,) = [p for p in experiment.iterdir() if p.is_dir() and (p / "progress.csv").exists()]
    return trial


@pytest.mark.single_core
def test_console_script_trains_dqn_and_writes_results_and_a_checkpoint(tmp_path):
    prefvec = Path(sys.executable).parent / "prefvec"
    completed = subprocess.run(
        [str(prefvec), "train", "--env", "gridworld", "--algo", "dqn", "--episodes", "500", "--seed", "3",
         "--storage", str(tmp_path), "--eval-interval", "100", "--eval-episodes", "10"],
        capture_output=True, text=True, timeout=400,
    )
    assert completed.returncode == EXIT_OK, completed.stdout[-3000:] + completed.stderr[-3000:]
    assert "episodes" in completed.stdout and "Results:" in completed.stdout  # progress, then where

    trial = only_trial_dir(tmp_path)
    with open(trial / "progress.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert set(COMMON_KEYS) <= set(rows[0])
    last = rows[-1]
    assert int(last["episodes_total"]) >= 500
    assert all(int(a["episodes_total"]) < 500 for a in rows[:-1])  # stopped at the first iteration past it
    # GridWorld's return under w_T is -1000 for a collision, 1 for the goal, 0 otherwise: the mean
    # return and the outcome rates, counted apart over the same episodes, must agree.
    for row in rows:
        for prefix in ("", "eval/"):
            assert float(row[f"{prefix}episode_return_mean"]) == pytest.approx(
                -1000.0 * float(row[f"{prefix}collision_rate"]) + float(row[f"{prefix}success_rate"]))
    assert int(last["eval/num_episodes"]) == 10
    assert int(last["eval/at_episodes"]) == int(last["episodes_total"])  # final evaluation at the budget
    results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    assert results[-1]["config"]["seed"] == 3
    assert "prefvec_episode_outcomes" not in results[-1]["env_runners"]
    # The paper's replay ratio: no update before 1,280 sampled steps, then 10 updates per 20-step
    # episode, i.e. 0.5 per env step, made as 4 per 8-step fragment from the fragment that reaches 1,280.
    trained = [(r["env_steps_total"], r.get("learners", {}).get("default_policy", {})) for r in results]
    assert all("num_module_steps_trained_lifetime" not in learner for steps, learner in trained if steps < 1280)
    steps, learner = trained[-1]
    assert steps > 1280 and learner["num_module_steps_trained_lifetime"] == 128 * 0.5 * (steps - 1280 + 8)
    checkpoints = sorted(trial.glob("checkpoint_*"))
    assert checkpoints and (checkpoints[-1] / "algorithm_state.pkl").exists()
    # A DQN checkpoint has no successor features for `prefvec evaluate` to re-weight.
    evaluated = subprocess.run([str(prefvec), "evaluate", str(trial)], capture_output=True, text=True, timeout=120)
    assert evaluated.returncode == EXIT_BAD_INPUT and "is a DQN checkpoint, not a PrefVeC one" in evaluated.stderr


# In the trial's process and in a remote env runner (one is enough: each runner is its own process).
@pytest.mark.parametrize("num_env_runners", [pytest.param(0, marks=pytest.mark.single_core), 1])
def test_a_crashing_env_fails_the_trial_with_its_error(two_cpu_ray, tmp_path, capsys, monkeypatch, num_env_runners):
    monkeypatch.setitem(
        registry.ENVS, "broken", registry.EnvEntry("broken", f"tests.broken_env:{BROKEN_ID}", "raises on step 3")
    )
    started = time.monotonic()
    code = main(["train", "--env", "broken", "--algo", "dqn", "--episodes", "1000",
                 "--num-env-runners", str(num_env_runners), "--storage", str(tmp_path)])
    elapsed = time.monotonic() - started
    assert code == EXIT_TRIAL_FAILED
    assert BROKEN_MESSAGE in capsys.readouterr().err
    assert elapsed < 120, f"the failure took {elapsed:.0f}s to surface"


# PPO samples on two remote runners (what an on-policy batch must gather); SAC in the trial's process.
@pytest.mark.parametrize("algo, num_env_runners", [("ppo", 2), pytest.param("sac", 0, marks=pytest.mark.single_core)])
def test_rllib_baselines_train_on_a_two_cpu_ray(two_cpu_ray, tmp_path, capsys, algo, num_env_runners):
    started = time.monotonic()
    code = main(["train", "--env", "gridworld", "--algo", algo, "--episodes", "60",
                 "--num-env-runners", str(num_env_runners), "--storage", str(tmp_path), "--eval-episodes", "5"])
    assert code == EXIT_OK, capsys.readouterr().err[-3000:]
    assert time.monotonic() - started < 300  # a trial asking for 3 CPUs would never start
    trial = only_trial_dir(tmp_path)
    params = json.loads((trial / "params.json").read_text())
    assert params["num_env_runners"] == num_env_runners
    assert params["num_cpus_per_env_runner"] == (0.5 if num_env_runners == 2 else 1.0)
    results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    assert results[-1]["episodes_total"] >= 60 and results[-1]["eval"]["num_episodes"] == 5
