"""`prefvec train` on the driving envs with the real highway-env and SUMO, on a 2-CPU local Ray."""

import json
import os

import pytest

from rllib_prefvec.harness.cli import EXIT_OK, main
from tests.test_training_integration import only_trial_dir

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def two_cpu_ray_with_sumo_cache(tmp_path_factory):
    """A 2-CPU local Ray whose workers build the SUMO network into a temporary cache."""
    import ray

    previous = os.environ.get("PREFVEC_SUMO_CACHE")
    os.environ["PREFVEC_SUMO_CACHE"] = str(tmp_path_factory.mktemp("sumo_cache"))  # workers inherit it
    ray.init(num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()
    if previous is None:
        os.environ.pop("PREFVEC_SUMO_CACHE")
    else:
        os.environ["PREFVEC_SUMO_CACHE"] = previous


# Two remote env runners on Merge, where each must hold its own libsumo (each runner costs a worker
# start); the other cases sample in the trial's process.
@pytest.mark.parametrize("env, algo, num_env_runners", [
    ("intersection", "dqn", 0),
    ("intersection", "prefvec_d", 0),
    # The training env holds libsumo in the trial's process; evaluation runs in a process of its own.
    ("merge", "dqn", 0),
    ("merge", "prefvec_s", 2),  # and the paper's static Merge curriculum
])
def test_trains_on_the_driving_env(two_cpu_ray_with_sumo_cache, tmp_path, capsys, env, algo, num_env_runners):
    episodes = 8
    code = main(["train", "--env", env, "--algo", algo, "--episodes", str(episodes),
                 "--num-env-runners", str(num_env_runners), "--storage", str(tmp_path),
                 "--eval-interval", str(episodes), "--eval-episodes", "2"])
    assert code == EXIT_OK, capsys.readouterr().err[-3000:]
    trial = only_trial_dir(tmp_path)
    results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    last = results[-1]
    assert last["episodes_total"] >= episodes and last["env_steps_total"] > 0
    assert last["eval"]["num_episodes"] == 2
    # The return under w_T is the collision term plus a bounded rest (speed and arrival per step on
    # Intersection, metres × 0.001 on Merge), so it pins the collision rate, counted apart.
    collision_weight, rest_bound = {"intersection": (-1000.0, 2 * 13), "merge": (-1e6, 1.0)}[env]
    for window in (last, last["eval"]):
        rest = window["episode_return_mean"] - collision_weight * window["collision_rate"]
        assert -1e-6 <= rest <= rest_bound, (window["episode_return_mean"], window["collision_rate"])
        assert window["collision_rate"] + window["success_rate"] <= 1.0
    assert last["config"]["num_env_runners"] == num_env_runners
    assert last["config"]["num_envs_per_env_runner"] == 1  # libsumo must not be vectorised in one process
    # Merge evaluates on an env runner process of its own, on libsumo (the env's default backend).
    assert last["config"]["evaluation_num_env_runners"] == (1 if env == "merge" else 0)
    assert "backend" not in last["config"]["evaluation_config"]["env_config"]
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
