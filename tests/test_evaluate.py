"""`prefvec evaluate`: a trained library under any w, against hand-set heads and a trial's own evaluation."""

import csv
import json
import math

import numpy as np
import pytest

from rllib_prefvec.harness.cli import EXIT_BAD_INPUT, EXIT_OK, _attach_preference_values, main
from rllib_prefvec.harness.library_evaluation import check_preference, check_video_path, find_checkpoint, policy_heads
from rllib_prefvec.harness.video import COLOURS, CELL_PIXELS, VideoRecorder, ansi_to_image

W_T = np.array([-1000.0, 1.0])


def test_preferences_of_the_wrong_length_or_not_finite_are_rejected():
    np.testing.assert_array_equal(check_preference(None, W_T), W_T)
    np.testing.assert_array_equal(check_preference([0, 1], W_T), [0.0, 1.0])
    with pytest.raises(ValueError, match="2 weights"):
        check_preference([1.0, 2.0, 3.0], W_T)
    with pytest.raises(ValueError, match="finite"):
        check_preference([float("nan"), 1.0], W_T)


def test_policies_name_the_heads_they_act_with():
    assert policy_heads("gpi", 3) == [0, 1, 2]
    assert policy_heads("last", 3) == [2]
    assert policy_heads("task:1", 3) == [1]
    for bad in ("task:3", "task:x", "task:-1"):
        with pytest.raises(ValueError, match="heads 0..2"):
            policy_heads(bad, 3)
    with pytest.raises(ValueError, match="unknown policy"):
        policy_heads("best", 3)


def test_paths_that_are_not_checkpoints_and_unknown_video_formats_are_rejected(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        find_checkpoint(tmp_path / "missing")
    with pytest.raises(ValueError, match="not a PrefVeC checkpoint"):
        find_checkpoint(tmp_path)
    (tmp_path / "checkpoint_000003").mkdir()
    (tmp_path / "checkpoint_000003" / "rllib_checkpoint.json").write_text("{}")
    assert find_checkpoint(tmp_path) == tmp_path / "checkpoint_000003"
    with pytest.raises(ValueError, match=".gif or .mp4"):
        check_video_path("episodes.avi")


def test_a_negative_preference_is_read_as_a_value_not_an_option():
    assert _attach_preference_values(["evaluate", "ckpt", "--w", "-1000,1", "--w", "0,1"]) == [
        "evaluate", "ckpt", "--w=-1000,1", "--w=0,1"]


@pytest.mark.parametrize("argv, message", [
    (["--episodes", "5"], "not a PrefVeC checkpoint"),
    (["--w", "1,x"], "comma-separated numbers"),
    (["--policy", ","], "name at least one policy"),
])
def test_bad_input_is_one_line_and_exit_2_with_nothing_written(tmp_path, capsys, argv, message):
    try:
        code = main(["evaluate", str(tmp_path), *argv])
    except SystemExit as exit_:  # argparse's errors exit from inside main
        code = exit_.code
    assert code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_gridworld_text_frames_become_coloured_cells():
    image = ansi_to_image("@G\n#.")
    assert image.shape == (2 * CELL_PIXELS, 2 * CELL_PIXELS, 3)
    assert tuple(image[0, 0]) == COLOURS["@"] and tuple(image[-1, -1]) == COLOURS["."]
    assert tuple(image[0, -1]) == COLOURS["G"] and tuple(image[-1, 0]) == COLOURS["#"]
    with pytest.raises(ValueError, match="cannot be recorded"):
        VideoRecorder.for_env("prefvec/Merge-v0", 1)


def logit(p: float) -> float:
    return math.log(p / (1 - p))


@pytest.fixture(scope="module")
def hand_set_library(two_cpu_ray, tmp_path_factory):
    """A PrefVeC checkpoint whose two heads have state-independent, hand-set ψ.

    Head 0 (w = [0, 1]) values "up" with ψ = [0.99, 0.99] and everything else at [0.01, 0.01]: under
    [0, 1] it walks up into the unsafe rows. Head 1 values "stay" at ψ = [0.01, 0.5] and everything
    else at [0.5, 0.01]: under w_T GPI picks head 1's "stay" (−9.5 beats −9.99 and −989), so it never
    collides and never arrives.
    """
    import torch

    from rllib_prefvec import PrefVeCConfig
    from rllib_prefvec.envs.gridworld import STAY, UP

    config = (PrefVeCConfig().environment("prefvec/GridWorld-v0")
              .curriculum(mode="static", preferences=[[0.0, 1.0], [-1000.0, 1.0]], budget_episodes=100)
              .debugging(seed=4))
    algo = config.build_algo()
    try:
        module = algo.learner_group._learner.module["default_policy"]
        module.start_task(1, [-1000.0, 1.0])
        psi = {0: {UP: (0.99, 0.99), "else": (0.01, 0.01)}, 1: {STAY: (0.01, 0.5), "else": (0.5, 0.01)}}
        with torch.no_grad():
            module.psi_net.weights[-1].zero_()
            for head, values in psi.items():
                for action in range(5):
                    for feature, value in enumerate(values.get(action, values["else"])):
                        module.psi_net.biases[-1][head * 2 + feature][action] = logit(value)
        path = tmp_path_factory.mktemp("library") / "checkpoint_000000"
        algo.save_to_path(str(path))
    finally:
        algo.stop()
    return path


@pytest.mark.integration
@pytest.mark.single_core
def test_zero_shot_preferences_and_single_heads_act_as_their_values_say(hand_set_library):
    from rllib_prefvec.harness.library_evaluation import evaluate

    result = evaluate(hand_set_library, w=[[-1000.0, 1.0], [0.0, 1.0]], episodes=20, seed=0,
                      policies=["gpi", "task:0", "last"])
    rows = {(tuple(r["w"]), r["policy"]): r for r in result["rows"]}
    assert result["trained_tasks"] == 2
    safe = rows[((-1000.0, 1.0), "gpi")]
    assert safe["collision_rate"] == 0.0 and safe["success_rate"] == 0.0 and safe["return_mean"] == 0.0
    reckless = rows[((0.0, 1.0), "task:0")]
    assert reckless["collision_rate"] == 1.0 and reckless["return_mean"] == 0.0  # a collision costs 0 under [0, 1]
    assert rows[((0.0, 1.0), "gpi")]["collision_rate"] == 1.0  # under [0, 1], head 0's "up" wins GPI
    assert rows[((-1000.0, 1.0), "last")]["collision_rate"] == 0.0


@pytest.mark.integration
@pytest.mark.single_core
def test_the_cli_prints_the_table_and_writes_a_gif(hand_set_library, tmp_path, capsys):
    video = tmp_path / "episodes.gif"
    code = main(["evaluate", str(hand_set_library), "--w", "0,1", "--episodes", "4", "--policy", "task:0,gpi",
                 "--video", str(video), "--video-episodes", "2"])
    out = capsys.readouterr().out
    assert code == EXIT_OK
    assert "| [0, 1] | task:0 | 4 | 0.000 | 1.000 |" in out and "| [0, 1] | gpi | 4 |" in out
    from PIL import Image

    with Image.open(video) as gif:
        assert gif.n_frames >= 2 * 2  # each episode's start and at least one step
    code = main(["evaluate", str(hand_set_library), "--policy", "task:2"])
    assert code == EXIT_BAD_INPUT and "heads 0..1" in capsys.readouterr().err


@pytest.mark.integration
@pytest.mark.single_core
def test_the_trials_seed_replays_its_own_evaluation(tmp_path, capsys):
    # 30 episodes fit in PrefVeC's first iteration (250 env steps of 1–7-step episodes), so the
    # trial evaluates once, at the budget, with the weights of its final checkpoint. Seed 0's
    # untrained policy both collides and arrives, so equal rates are not 0 = 0.
    code = main(["train", "--env", "gridworld", "--algo", "prefvec_s", "--episodes", "30", "--seed", "0",
                 "--eval-episodes", "30", "--storage", str(tmp_path)])
    assert code == EXIT_OK, capsys.readouterr().err[-3000:]
    (trial,) = [p.parent for p in tmp_path.glob("*/*/progress.csv")]
    with open(trial / "progress.csv") as handle:
        (row,) = list(csv.DictReader(handle))
    assert int(row["eval/num_episodes"]) == 30
    assert 0 < float(row["eval/collision_rate"]) < 1 and float(row["eval/success_rate"]) > 0
    import rllib_prefvec

    (replayed,) = rllib_prefvec.evaluate(trial, episodes=30)["rows"]  # w_T, GPI, the trial's seed
    assert replayed["success_rate"] == pytest.approx(float(row["eval/success_rate"]))
    assert replayed["collision_rate"] == pytest.approx(float(row["eval/collision_rate"]))
    assert replayed["return_mean"] == pytest.approx(float(row["eval/episode_return_mean"]))
    assert json.loads((trial / "params.json").read_text())["seed"] == 0


@pytest.mark.parametrize("evaluation_env_runners, worker_index", [(0, 0), (1, 1)])
def test_every_evaluation_round_starts_from_the_seed_evaluate_uses(evaluation_env_runners, worker_index):
    # RLlib's own evaluation env runner: the local one (index 0) or a trial's first remote one
    # (index 1, as Merge trials evaluate). Intersection draws each scene from its seed, so equal
    # first observations mean equal scenes.
    from ray.rllib.algorithms.dqn import DQNConfig
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    import gymnasium as gym

    from rllib_prefvec.harness.library_evaluation import evaluation_env_seed

    config = DQNConfig().environment("prefvec/Intersection-v0").debugging(seed=3)
    config.in_evaluation = True
    runner = SingleAgentEnvRunner(config=config, worker_index=worker_index)
    try:
        rounds = [[np.asarray(episode.get_observations(0)) for episode in runner.sample(num_episodes=3, explore=False)]
                  for _ in range(2)]
    finally:
        runner.stop()
    env = gym.make("prefvec/Intersection-v0")
    firsts = [env.reset(seed=evaluation_env_seed(3, evaluation_env_runners))[0]] + [env.reset()[0] for _ in range(2)]
    env.close()
    assert not np.array_equal(firsts[0], firsts[1])  # the scenes differ, so equality below is not trivial
    for round_firsts in rounds:
        for ours, rllibs in zip(firsts, round_firsts):
            np.testing.assert_array_equal(ours, rllibs)
