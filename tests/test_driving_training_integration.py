"""`prefvec compare` on the driving envs with the real highway-env and SUMO, on a 2-CPU local Ray
(whose workers build the SUMO network into a temporary cache: tests/conftest.py)."""

import json

import pytest

from rllib_prefvec.harness.cli import EXIT_OK, main
from rllib_prefvec.harness.registry import get_env
from rllib_prefvec.harness.training import TrialSettings, build_algorithm_config

pytestmark = pytest.mark.integration


# Each env's two algorithms train side by side, one trial per CPU, as `prefvec compare` runs them.
@pytest.mark.parametrize("env, algos", [
    ("intersection", ("dqn", "prefvec_d")),
    # The training env holds libsumo in the trial's process; evaluation runs in a process of its
    # own, on a token CPU share, so that two Merge trials still fit two CPUs.
    ("merge", ("dqn", "prefvec_s")),  # and the paper's static Merge curriculum
], ids=["intersection", "merge"])
def test_trains_on_the_driving_env(two_cpu_ray, tmp_path, capsys, env, algos):
    episodes = 8
    code = main(["compare", "--env", env, "--algos", ",".join(algos), "--seeds", "1", "--episodes", str(episodes),
                 "--storage", str(tmp_path), "--eval-interval", str(episodes), "--eval-episodes", "2"])
    assert code == EXIT_OK, capsys.readouterr().err[-3000:]
    (experiment,) = tmp_path.glob(f"compare_{env}_*")
    for algo in algos:
        trial = experiment / f"{algo}_seed0"
        results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
        check_driving_trial(env, algo, trial, results[-1], episodes)


def check_driving_trial(env: str, algo: str, trial, last: dict, episodes: int) -> None:
    assert last["episodes_total"] >= episodes and last["env_steps_total"] > 0
    assert last["eval"]["num_episodes"] == 2
    # The return under w_T is the collision term plus a bounded rest (speed and arrival per step on
    # Intersection, metres × 0.001 on Merge), so it pins the collision rate, counted apart.
    collision_weight, rest_bound = {"intersection": (-1000.0, 2 * 13), "merge": (-1e6, 1.0)}[env]
    for window in (last, last["eval"]):
        rest = window["episode_return_mean"] - collision_weight * window["collision_rate"]
        assert -1e-6 <= rest <= rest_bound, (window["episode_return_mean"], window["collision_rate"])
        assert window["collision_rate"] + window["success_rate"] <= 1.0
    config = json.loads((trial / "params.json").read_text())
    settings = TrialSettings(env=get_env(env), episodes=episodes, seed=0, eval_episodes=2)
    algorithm_config = build_algorithm_config(algo, settings)
    assert config["num_env_runners"] == 0
    assert algorithm_config.num_envs_per_env_runner == 1  # libsumo must not be vectorised in one process
    # Merge evaluates on an env runner process of its own, on libsumo (the env's default backend);
    # the trial still asks for one CPU in all, so two trials share two CPUs.
    assert algorithm_config.evaluation_num_env_runners == (1 if env == "merge" else 0)
    assert "backend" not in algorithm_config.evaluation_config["env_config"]
    bundles = algorithm_config.algo_class.default_resource_request(algorithm_config).bundles
    assert sum(bundle.get("CPU", 0.0) for bundle in bundles) == pytest.approx(1.0)
    if algo.startswith("prefvec"):
        # 8 episodes over 6 tasks: a switch is due every 1.33 episodes, at most one per training step.
        assert 1 <= last["curriculum"]["task"] <= 5
        assert len(last["curriculum"]["w"]) == (3 if env == "intersection" else 2)
        # The trained library runs again under w_T outside Ray (`prefvec evaluate`'s smoke test).
        import rllib_prefvec

        (row,) = rllib_prefvec.evaluate(trial, episodes=2)["rows"]
        assert row["episodes"] == 2 and row["collision_rate"] + row["success_rate"] <= 1.0
        assert -1e-6 <= row["return_mean"] - collision_weight * row["collision_rate"] <= rest_bound
        if algo == "prefvec_s":  # the paper's static Merge curriculum
            collision_weights = [0.0, -2.0, -50.0, -1000.0, -5000.0, -1e6]
            assert last["curriculum"]["w"]["collision"] == collision_weights[last["curriculum"]["task"]]
