"""Every tuned example runs a known (env, algorithm) at the paper's budget and documents itself."""

import ast
import re
from pathlib import Path

import pytest

from rllib_prefvec.harness.registry import ALGORITHMS, ENVS

REPOSITORY = Path(__file__).resolve().parents[1]
TUNED_EXAMPLES = REPOSITORY / "tuned_examples"
PAPER_BUDGET_EPISODES = {"gridworld": 20_000, "intersection": 90_000, "merge": 300_000}
EXPECTED = {f"{env}_{algo}" for env in ("intersection", "merge") for algo in ("prefvec_d", "prefvec_s", "dqn")} | {
    f"gridworld_{algo}" for algo in ("prefvec_d", "prefvec_s", "fastrl", "dqn", "ppo", "sac", "cpo", "p3o")}
# The baselines' examples run the `paper` preset unless told --baselines matched.
PRESET_EXAMPLES = {f"gridworld_{algo}" for algo in ("ppo", "sac", "cpo", "p3o")}


def tuned_example_call(path: Path) -> dict:
    tree = ast.parse(path.read_text())
    (call,) = [node for node in ast.walk(tree)
               if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "tuned_example_main"]
    return {keyword.arg: keyword.value for keyword in call.keywords} | {"docstring": ast.get_docstring(tree)}


def test_the_expected_examples_exist():
    assert EXPECTED <= {path.stem for path in TUNED_EXAMPLES.glob("*.py")}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_example_names_its_env_and_algorithm_at_the_paper_budget(name):
    call = tuned_example_call(TUNED_EXAMPLES / f"{name}.py")
    env, algo = ast.literal_eval(call["env"]), ast.literal_eval(call["algo"])
    assert f"{env}_{algo}" == name and env in ENVS and algo in ALGORITHMS
    assert ast.literal_eval(call["default_episodes"]) == PAPER_BUDGET_EPISODES[env]
    assert "How to run" in call["docstring"] and "Results to expect" in call["docstring"]
    assert "RESULTS_" not in call["docstring"]
    if name in PRESET_EXAMPLES:
        assert ast.literal_eval(call["baselines"]) == "paper" and "--baselines paper|matched" in call["docstring"]
    else:
        assert "baselines" not in call


DOC_REFERENCE = re.compile(r"docs/[\w-]+\.md")
DATE = re.compile(r"\d{4}-\d{2}-\d{2}")
# The numbers a reader would look up: decimals (rates, minutes) and counts with thousands separators.
QUOTED_NUMBER = re.compile(r"(?<![\d.,])(\d+\.\d+|\d{1,3}(?:,\d{3})+)(?![\d])")


def quoted_numbers(text: str) -> set[str]:
    return set(QUOTED_NUMBER.findall(DATE.sub(" ", text)))


def test_quoted_numbers_are_found_the_way_a_reader_reads_them():
    text = "on 2026-12-15, success 0.58 at 4,524-5,009 episodes of 20,000 (3 seeds, 16-20 min, 1.000)"
    assert quoted_numbers(text) == {"0.58", "4,524", "5,009", "20,000", "1.000"}


@pytest.mark.parametrize("path", sorted(TUNED_EXAMPLES.glob("*.py")), ids=lambda p: p.stem)
def test_every_number_in_results_to_expect_is_in_the_doc_it_names(path):
    docstring = ast.get_docstring(ast.parse(path.read_text()))
    results = docstring.split("Results to expect", 1)[1]
    numbers = quoted_numbers(results)
    named = sorted(set(DOC_REFERENCE.findall(results)))
    if not numbers:
        return
    assert named, f"{path.name} quotes {sorted(numbers)} but names no docs/ result they come from"
    docs = " ".join((REPOSITORY / doc).read_text() for doc in named)
    stale = sorted(n for n in numbers if n not in docs)
    assert not stale, f"{path.name} quotes numbers that {named} do not hold: {stale}"


@pytest.mark.integration
def test_the_tune_run_sweep_example_runs_one_trial_per_rho(tmp_path):
    import subprocess
    import sys

    completed = subprocess.run(
        [sys.executable, str(TUNED_EXAMPLES / "gridworld_prefvec_d_rho_sweep.py"), "--episodes", "200",
         "--rhos", "0.1,0.5", "--seeds", "1", "--iterations", "2", "--storage", str(tmp_path)],
        capture_output=True, text=True, timeout=600,
    )
    assert completed.returncode == 0, completed.stderr[-3000:]
    rows = [line for line in completed.stdout.splitlines() if line.startswith("| 0.")]
    assert [row.split("|")[1].strip() for row in rows] == ["0.1", "0.5"]
    trials = [path for path in (tmp_path / "gridworld_rho_sweep").iterdir() if (path / "progress.csv").exists()]
    assert len(trials) == 2


def test_tuned_example_main_passes_its_defaults_and_flags_to_run_training(monkeypatch, capsys):
    from types import SimpleNamespace

    from rllib_prefvec.harness import training as harness

    calls = []

    def fake_run_training(**kwargs):
        calls.append(kwargs)
        return SimpleNamespace(trial_path="/somewhere/trial", error=None if len(calls) == 1 else RuntimeError("boom"))

    monkeypatch.setattr(harness, "run_training", fake_run_training)
    monkeypatch.setattr("sys.argv", ["gridworld_prefvec_d.py"])
    assert harness.tuned_example_main(env="gridworld", algo="prefvec_d", default_episodes=20_000, description="x") == 0
    assert calls[0] == {"env": "gridworld", "algo": "prefvec_d", "episodes": 20_000, "seed": 0, "num_env_runners": 0,
                        "storage": "prefvec_results", "address": None}
    assert "results: /somewhere/trial" in capsys.readouterr().out
    monkeypatch.setattr("sys.argv", ["x.py", "--episodes", "50", "--seed", "2", "--num-env-runners", "2",
                                     "--storage", "/tmp/s", "--address", "10.0.0.1:6379"])
    assert harness.tuned_example_main(env="merge", algo="dqn", default_episodes=300_000, description="x") == 1
    assert calls[1] == {"env": "merge", "algo": "dqn", "episodes": 50, "seed": 2, "num_env_runners": 2,
                        "storage": "/tmp/s", "address": "10.0.0.1:6379"}
    # A baseline's example passes its preset, and --baselines changes it.
    monkeypatch.setattr("sys.argv", ["gridworld_ppo.py", "--baselines", "matched"])
    harness.tuned_example_main(env="gridworld", algo="ppo", default_episodes=20_000, description="x", baselines="paper")
    assert calls[2]["baselines"] == "matched" and calls[2]["algo"] == "ppo"
    monkeypatch.setattr("sys.argv", ["gridworld_ppo.py"])
    harness.tuned_example_main(env="gridworld", algo="ppo", default_episodes=20_000, description="x", baselines="paper")
    assert calls[3]["baselines"] == "paper"


def test_the_sweep_example_sweeps_the_seeds_asked_for_and_lists_unfinished_trials(monkeypatch, capsys):
    import importlib.util
    from types import SimpleNamespace

    spec = importlib.util.spec_from_file_location("rho_sweep", TUNED_EXAMPLES / "gridworld_prefvec_d_rho_sweep.py")
    sweep = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sweep)
    calls = []
    # A sweep stopped by Ctrl+C: one trial done, one never started.
    done = SimpleNamespace(status="TERMINATED", config={"rho": 0.1, "seed": 1}, last_result={
        "eval": {"success_rate": 1.0, "collision_rate": 0.0}, "curriculum": {"task": 5, "w": {"collision": -1000.0}}})
    pending = SimpleNamespace(status="PENDING", config={"rho": 0.3, "seed": 2}, last_result={})
    monkeypatch.setattr(sweep.tune, "run",
                        lambda *args, **kwargs: (calls.append(kwargs), SimpleNamespace(trials=[done, pending]))[1])
    monkeypatch.setattr("sys.argv", ["gridworld_prefvec_d_rho_sweep.py", "--seeds", "2", "--first-seed", "1",
                                     "--rhos", "0.1,0.3", "--storage", "/tmp/sweeps"])
    sweep.main()
    (call,) = calls
    assert call["config"]["seed"] == {"grid_search": [1, 2]} and call["config"]["rho"] == {"grid_search": [0.1, 0.3]}
    assert call["storage_path"] == "/tmp/sweeps" and call["name"] == "gridworld_rho_sweep"
    table = capsys.readouterr().out
    assert "| 0.1 | 1 | 1.00 | 0.00 | 6 |" in table and "| 0.3 | 2 | unfinished (PENDING)" in table
