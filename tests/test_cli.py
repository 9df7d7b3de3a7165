"""Bad input to `prefvec train` gets one line on stderr and exit code 2, before Ray starts."""

import socket
import subprocess
import sys

import pytest

from rllib_prefvec.harness.cli import EXIT_BAD_INPUT, main
from rllib_prefvec.harness.cluster import cpus_per_env_runner


def closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture
def ray_starts(monkeypatch) -> list:
    """The addresses the CLI tried to start or reach Ray with; a start fails instead of happening.

    Bad input must be refused before Ray starts. Asking whether Ray is initialised cannot tell: the
    pytest-xdist worker may hold a Ray of its own for the integration tests.
    """
    calls = []

    def refuse(address, num_cpus=None):
        calls.append(address if num_cpus is None else (address, num_cpus))
        raise RuntimeError("the CLI started Ray before refusing the input")

    for module in ("rllib_prefvec.harness.training", "rllib_prefvec.harness.compare"):
        monkeypatch.setattr(f"{module}.init_ray", refuse)
    return calls


def run_cli(argv) -> int:
    """`main`'s exit code, whether it returns it or argparse raises SystemExit with it."""
    try:
        return main(argv)
    except SystemExit as exit_:
        return exit_.code


@pytest.mark.parametrize(
    "args, message",
    [
        (["--env", "nowhere", "--algo", "dqn", "--episodes", "10"], "unknown env 'nowhere'; choose one of: gridworld, intersection, merge, or your own env"),
        (["--env", "gridworld", "--algo", "nope", "--episodes", "10"], "unknown algorithm 'nope'; choose one of:"),
        (["--env", "gridworld", "--algo", "dqn", "--episodes", "0"], "expected a positive integer, got 0"),
        (["--env", "gridworld", "--algo", "dqn", "--episodes", "-5"], "expected a positive integer, got -5"),
        (["--env", "gridworld", "--algo", "dqn", "--episodes", "ten"], "expected a positive integer, got 'ten'"),
        (["--env", "gridworld", "--algo", "dqn", "--episodes", "10", "--num-env-runners", "-1"], "expected an integer >= 0"),
        (["--env", "gridworld", "--algo", "dqn", "--episodes", "10", "--address", "127.0.0.1:PORT"], "cannot reach a Ray cluster at 127.0.0.1:"),
        (["--env", "gridworld", "--algo", "dqn", "--episodes", "10", "--address", "nonsense"], "is not of the form HOST:PORT"),
        (["--env", "gridworld", "--algo", "prefvec_d", "--episodes", "10", "--num-learners", "2"],
         "--num-learners 2 with prefvec_d: PrefVeC trains on one learner"),
        (["--env", "gridworld", "--algo", "dqn", "--episodes", "10", "--storage", "/proc/no/such"],
         "--storage /proc/no/such: cannot create this folder"),
        (["--env", "gridworld", "--algo", "dqn", "--episodes", "10", "--num-cpus", "0"], "expected a positive integer, got 0"),
        (["--env", "gridworld", "--algo", "dqn", "--episodes", "10", "--num-cpus", "1", "--address", "127.0.0.1:PORT"],
         "--num-cpus sizes the local Ray this command starts; a cluster at --address has its own CPUs"),
        (["--env", "gridworld", "--algo", "dqn", "--episodes", "10", "--time-limit", "bootstrap"],
         "argument --time-limit: invalid choice: 'bootstrap' (choose from 'terminal', 'truncate')"),
    ],
)
def test_bad_input_exits_2_with_one_line_before_ray_starts(args, message, capsys, ray_starts):
    args = [a.replace("PORT", str(closed_port())) for a in args]
    assert run_cli(["train", *args]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert ray_starts == []


@pytest.mark.parametrize("command", [["train", "--algo", "dqn"], ["compare", "--algos", "dqn,cpo", "--seeds", "1"],
                                     ["train", "--algo", "cpo"]])
def test_num_cpus_sizes_the_local_ray(command, tmp_path, ray_starts):
    with pytest.raises(RuntimeError, match="started Ray"):  # the fixture's stand-in for Ray's start
        run_cli([*command, "--env", "gridworld", "--episodes", "10", "--num-cpus", "1", "--storage", str(tmp_path)])
    assert ray_starts == [(None, 1)]


@pytest.mark.integration
@pytest.mark.single_core
def test_a_local_ray_started_with_num_cpus_has_that_many():
    probe = ("import ray; from rllib_prefvec.harness.cluster import init_ray; init_ray(None, 1); "
             "print(ray.cluster_resources()['CPU']); ray.shutdown()")
    completed = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.strip().splitlines()[-1] == "1.0"


def test_console_script_reports_bad_input_without_importing_ray():
    probe = (
        "import sys; from rllib_prefvec.harness.cli import main; code = main(['train', '--env', 'x', '--algo', 'dqn', "
        "'--episodes', '1']); assert 'ray' not in sys.modules, 'ray was imported'; sys.exit(code)"
    )
    completed = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert completed.returncode == EXIT_BAD_INPUT, completed.stderr
    assert completed.stderr.strip() == ("prefvec train: error: unknown env 'x'; choose one of: gridworld, intersection, "
                                        "merge, or your own env as a gymnasium id or module:Class (docs/own-env.md)")


@pytest.mark.parametrize(
    "cluster_cpus, runners, expected",
    [(2, 0, 1.0), (2, 1, 1.0), (2, 2, 0.5), (2, 4, 0.25), (16, 2, 1.0), (1, 2, 0.01)],
)
def test_env_runners_share_what_the_trial_process_leaves(cluster_cpus, runners, expected):
    per_runner = cpus_per_env_runner(cluster_cpus, runners)
    assert per_runner == pytest.approx(expected)
    if cluster_cpus > 1:
        assert 1.0 + runners * per_runner <= max(cluster_cpus, 1.0 + runners * 0.01)


def test_env_runners_for_an_omnisafe_algorithm_are_refused(capsys):
    code = main(["train", "--env", "gridworld", "--algo", "cpo", "--episodes", "10", "--num-env-runners", "2"])
    assert code == EXIT_BAD_INPUT and "leave out --num-env-runners" in capsys.readouterr().err


def test_run_training_rejects_a_stop_past_the_budget_before_ray_starts(tmp_path, ray_starts):
    from rllib_prefvec.harness.training import run_training

    with pytest.raises(ValueError, match=r"stop_episodes must be in \[1, episodes=10\]; got 20"):
        run_training(env="gridworld", algo="prefvec_d", episodes=10, stop_episodes=20, storage=tmp_path)
    assert ray_starts == []


def test_report_on_a_missing_folder_says_what_to_pass(tmp_path, capsys):
    assert run_cli(["report", str(tmp_path / "nowhere")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pass the experiment folder `prefvec compare` printed" in err


def test_compare_rejects_a_stop_past_the_budget_and_more_learners_than_prefvec_takes(tmp_path, capsys, ray_starts):
    base = ["compare", "--env", "gridworld", "--seeds", "1", "--episodes", "10", "--storage", str(tmp_path)]
    assert run_cli([*base, "--algos", "dqn,prefvec_s", "--num-learners", "3"]) == EXIT_BAD_INPUT
    assert "--num-learners 3 with prefvec_s" in capsys.readouterr().err
    assert run_cli([*base, "--algos", "dqn", "--stop-at", "20"]) == EXIT_BAD_INPUT
    assert "--stop-at must be in [1, --episodes=10]; got 20" in capsys.readouterr().err
    assert ray_starts == []


def test_prefvec_settings_parse_as_json_and_unknown_ones_are_refused_before_ray_starts(tmp_path, capsys, ray_starts):
    from rllib_prefvec.harness.arguments import parse_settings

    assert parse_settings(["td_loss=huber", "grad_clip=null", "max_tasks=3", "rho=0.2"], "--set") == {
        "td_loss": "huber", "grad_clip": None, "max_tasks": 3, "rho": 0.2}
    with pytest.raises(ValueError, match="--set expects NAME=VALUE; got 'huber'"):
        parse_settings(["huber"], "--set")
    base = ["compare", "--env", "gridworld", "--algos", "prefvec_d", "--episodes", "10", "--storage", str(tmp_path)]
    assert run_cli([*base, "--set", "bogus=1"]) == EXIT_BAD_INPUT
    assert "PrefVeCConfig.training() does not take these settings" in capsys.readouterr().err
    assert run_cli([*base, "--curriculum", "bogus=1"]) == EXIT_BAD_INPUT
    assert "PrefVeCConfig.curriculum() does not take these settings" in capsys.readouterr().err
    # A setting it takes with a value it does not allow: the same one line, still before Ray.
    assert run_cli([*base, "--curriculum", "priority_combine=max"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "curriculum(priority_combine=...) must be one of ('magnitudes', 'signed', 'published'); got 'max'" in err
    assert len(err.strip().splitlines()) == 1
    assert run_cli([*base, "--set", "td_loss=l1"]) == EXIT_BAD_INPUT
    assert "training(td_loss=...) must be one of" in capsys.readouterr().err
    assert ray_starts == []


def test_omnisafe_settings_nest_reach_the_comparison_and_unknown_ones_are_refused(tmp_path, monkeypatch, capsys, ray_starts):
    from rllib_prefvec.harness import compare
    from rllib_prefvec.harness.arguments import parse_nested_settings

    assert parse_nested_settings(["algo_cfgs.steps_per_epoch=20000", "algo_cfgs.update_iters=1", "seed=3"],
                                 "--omnisafe-set") == {"algo_cfgs": {"steps_per_epoch": 20000, "update_iters": 1},
                                                       "seed": 3}
    with pytest.raises(ValueError, match="sets 'algo_cfgs' both as a value and as a group"):
        parse_nested_settings(["algo_cfgs=1", "algo_cfgs.update_iters=1"], "--omnisafe-set")
    calls = []

    def record(**kwargs):
        calls.append(kwargs["omnisafe_settings"])
        return compare.ComparisonOutcome(str(tmp_path), {}, {}, [])

    monkeypatch.setattr(compare, "run_comparison", record)
    base = ["compare", "--env", "gridworld", "--episodes", "10", "--storage", str(tmp_path), "--baselines", "paper"]
    assert main([*base, "--algos", "dqn,cpo", "--omnisafe-set", "algo_cfgs.steps_per_epoch=20000"]) == 0
    assert calls == [{"algo_cfgs": {"steps_per_epoch": 20000}}]
    for algos, setting, says in [
        ("cpo", "algo_cfgs.bogus=1", "--omnisafe-set: custom_cfgs key 'algo_cfgs.bogus' is not an OmniSafe setting"),
        ("p3o", "algo_cfgs.steps_per_epoch=5", "--omnisafe-set: steps_per_epoch must be at least the env's time limit"),
        ("dqn", "algo_cfgs.update_iters=1", "--omnisafe-set applies to OmniSafe's algorithms (cpo, p3o)"),
    ]:
        assert run_cli([*base, "--algos", algos, "--omnisafe-set", setting]) == EXIT_BAD_INPUT
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and says in err, err
    assert calls == [{"algo_cfgs": {"steps_per_epoch": 20000}}]
    assert ray_starts == []


def test_compare_runs_the_seeds_from_first_seed_on(tmp_path, monkeypatch, capsys):
    from rllib_prefvec.harness import compare

    calls = []

    def record(**kwargs):
        calls.append(kwargs["seeds"])
        return compare.ComparisonOutcome(str(tmp_path), {}, {}, [])

    monkeypatch.setattr(compare, "run_comparison", record)
    base = ["compare", "--env", "gridworld", "--algos", "dqn", "--episodes", "10", "--storage", str(tmp_path)]
    assert main([*base, "--seeds", "2", "--first-seed", "1"]) == 0
    assert main(base) == 0
    assert calls == [[1, 2], [0, 1, 2]]
    assert "seed(s) 1, 2," in capsys.readouterr().out
    assert run_cli([*base, "--first-seed", "-1"]) == EXIT_BAD_INPUT


@pytest.mark.parametrize("episodes_done, code, says", [(10, 0, "prefvec train: done."),
                                                        (4, 1, "prefvec train: stopped at 4 of 10 episodes.")])
def test_train_says_whether_it_reached_its_budget_or_was_stopped(tmp_path, monkeypatch, capsys,
                                                                 episodes_done, code, says):
    from rllib_prefvec.harness import training

    def stopped_or_done(**kwargs):
        return training.TrainingOutcome(str(tmp_path), str(tmp_path / "trial"), None,
                                        {"episodes_total": episodes_done}, None, [])

    monkeypatch.setattr(training, "run_training", stopped_or_done)
    assert main(["train", "--env", "gridworld", "--algo", "dqn", "--episodes", "10", "--storage", str(tmp_path)]) == code
    assert says in capsys.readouterr().out


def test_env_options_the_env_does_not_take_are_one_line_errors_before_ray_starts(tmp_path, capsys, ray_starts):
    base = ["--env", "gridworld", "--episodes", "10", "--storage", str(tmp_path)]
    cases = [(["train", "--algo", "dqn", *base, "--env-set", "no_such_option=1"], "does not take the env options"),
             (["compare", "--algos", "dqn", *base, "--env-set", "target_preference=[1]"], "one weight per reward feature"),
             (["train", "--algo", "dqn", *base, "--env-set", "time_limit=truncate"], "with --time-limit")]
    for argv, message in cases:
        assert run_cli(argv) == EXIT_BAD_INPUT
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    assert ray_starts == []


def test_rllib_settings_the_baselines_do_not_take_are_refused_before_ray_starts(tmp_path, capsys, ray_starts):
    base = ["compare", "--env", "gridworld", "--episodes", "10", "--storage", str(tmp_path), "--baselines", "paper"]
    for algos, setting, says in [
        ("ppo", "lrr=1", "--rllib-set for ppo: PPOConfig.training() does not take these settings"),
        ("dqn,sac", "model_config.fcnet_hidens=[64]", "--rllib-set for dqn: the model config has no "
                                                      "model_config.fcnet_hidens"),
        ("prefvec_d,cpo", "lr=0.001", "--rllib-set applies to RLlib's baselines (dqn, ppo, sac)"),
    ]:
        assert run_cli([*base, "--algos", algos, "--rllib-set", setting]) == EXIT_BAD_INPUT
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and says in err, err
    assert ray_starts == []
