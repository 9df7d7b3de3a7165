"""Baseline configs keep the paper's settings and the replay ratio they claim."""

import pytest
from ray.rllib.algorithms.dqn.dqn import calculate_rr_weights

import numpy as np

from baselines.rllib_baselines import PAPER_BATCH_SIZE, ROLLOUT_FRAGMENT_LENGTH, dqn_config, ppo_config, sac_config
from rllib_prefvec.harness.training import TrialSettings
from rllib_prefvec.harness.registry import ENVS


@pytest.mark.parametrize("num_env_runners", [0, 1, 2, 4])
def test_dqn_does_ten_updates_per_full_length_gridworld_episode(num_env_runners):
    settings = TrialSettings(env=ENVS["gridworld"], episodes=10, num_env_runners=num_env_runners)
    config = dqn_config(settings).env_runners(num_env_runners=num_env_runners)
    store_rounds, updates = calculate_rr_weights(config)  # RLlib's own schedule
    env_steps = store_rounds * ROLLOUT_FRAGMENT_LENGTH * max(num_env_runners, 1)
    assert updates / env_steps == pytest.approx(10 / 20)  # 20 = GridWorld's time limit


def test_dqn_uses_the_paper_network_and_optimiser_settings():
    config = dqn_config(TrialSettings(env=ENVS["gridworld"], episodes=10))
    assert (config.lr, config.gamma, config.train_batch_size) == (1e-3, 0.99, PAPER_BATCH_SIZE)
    assert config.model_config["fcnet_hiddens"] == [64, 32] and config.model_config["head_fcnet_hiddens"] == []
    assert config.replay_buffer_config["capacity"] == 500_000 and not config.dueling


@pytest.mark.parametrize("env_name, env_steps", [("gridworld", 200), ("intersection", 130), ("merge", 2500)])
def test_dqn_syncs_its_target_every_100_updates_and_replays_like_prefvec(env_name, env_steps):
    from rllib_prefvec import PrefVeCConfig

    config = dqn_config(TrialSettings(env=ENVS[env_name], episodes=10))
    # RLlib's DQN counts the interval in sampled env steps; at 10 updates per full episode of T steps
    # 100 updates take 10 T env steps (PrefVeC counts the same 100 in gradient steps).
    assert config.target_network_update_freq == env_steps
    assert PrefVeCConfig().target_network_update_freq == 100
    prefvec_buffer = PrefVeCConfig().replay_buffer_config
    for key in ("capacity", "alpha", "beta"):
        assert config.replay_buffer_config[key] == prefvec_buffer[key]


def test_the_reproduce_script_gives_prefvec_settings_to_prefvec_only(monkeypatch, tmp_path):
    import argparse
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "gridworld_reproduce.py"
    spec = importlib.util.spec_from_file_location("gridworld_reproduce", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    calls = []

    class Failed:  # stands in for a finished trial; the script must survive it and still write a row
        error, trial_path, checkpoint_path, last_result = RuntimeError("stop here"), str(tmp_path), None, {}

    monkeypatch.setattr(script, "run_training", lambda **kwargs: calls.append(kwargs) or Failed())
    args = argparse.Namespace(episodes=20_000, seed=0, storage=str(tmp_path), num_env_runners=0, eval_interval=500,
                              eval_episodes=100, time_limit="terminal", stop_at=6000, label="x", final_eval_episodes=0)
    training = script.parse_settings(["target_network_update_freq=10"], "--set")
    curriculum = script.parse_settings(["rule=rho_fraction"], "--curriculum")
    rows = [script.run_one(algo, 0, args, training, curriculum) for algo in ("prefvec_d", "dqn")]
    assert calls[0]["training_overrides"] == {"target_network_update_freq": 10}
    assert calls[0]["curriculum_overrides"] == {"rule": "rho_fraction"}
    assert calls[1]["training_overrides"] is None and calls[1]["curriculum_overrides"] is None
    assert all(row["error"] for row in rows) and "| x | dqn | 0 of 1 (failed)" in script.markdown(rows)


@pytest.mark.parametrize("env_name", sorted(ENVS))
def test_registry_facts_match_the_real_envs(env_name, tmp_path, monkeypatch):
    import gymnasium as gym

    import rllib_prefvec  # noqa: F401  (registers the envs)
    from rllib_prefvec.envs import gridworld, intersection, merge

    monkeypatch.setenv("PREFVEC_SUMO_CACHE", str(tmp_path))
    entry = ENVS[env_name]
    env = gym.make(entry.gym_id)
    try:
        assert env.action_space.n == entry.num_actions
        time_limit = {"gridworld": gridworld.MAX_EPISODE_STEPS, "intersection": intersection.MAX_EPISODE_STEPS,
                      "merge": merge.MAX_EPISODE_STEPS}[env_name]
        assert entry.max_episode_steps == time_limit
        assert len(entry.static_curriculum[-1]) == len(env.unwrapped.feature_names)
        assert list(entry.static_curriculum[-1]) == list(env.unwrapped.target_preference)
    finally:
        env.close()


@pytest.mark.parametrize("num_actions", [3, 5])
def test_sac_target_entropy_is_a_reachable_discrete_entropy(num_actions):
    config = sac_config(TrialSettings(env=ENVS["gridworld" if num_actions == 5 else "merge"], episodes=10))
    assert config.target_entropy == pytest.approx(0.89 * np.log(num_actions))
    assert 0.0 < config.target_entropy < np.log(num_actions)  # RLlib's "auto" would give -1


def test_ppo_and_sac_use_the_paper_network():
    for build in (ppo_config, sac_config):
        config = build(TrialSettings(env=ENVS["gridworld"], episodes=10))
        assert config.model_config["fcnet_hiddens"] == [64, 32]
        assert config.gamma == 0.99


@pytest.mark.parametrize("algo", ["prefvec_d", "dqn", "ppo", "sac"])
@pytest.mark.parametrize("time_limit", ["terminal", "truncate"])
def test_every_rllib_algorithm_gets_the_same_time_limit_for_training_and_evaluation(algo, time_limit):
    from rllib_prefvec.harness.training import build_algorithm_config

    settings = TrialSettings(env=ENVS["merge"], episodes=10, time_limit=time_limit)
    config = build_algorithm_config(algo, settings)
    assert config.env_config == {"time_limit": time_limit}
    assert config.evaluation_config["env_config"] == {"time_limit": time_limit, "backend": "traci"}


def test_omnisafe_trials_get_the_time_limit_as_env_config(monkeypatch):
    from rllib_prefvec.harness import compare

    seen = {}

    class Entry:
        kind = "omnisafe"

        @staticmethod
        def resolve_builder():
            return lambda *args, **kwargs: seen.update(kwargs)

    monkeypatch.setattr(compare, "get_algorithm", lambda name: Entry)
    config = {"algo": "cpo", "env": "gridworld", "episodes": 20, "seed": 0, "eval_interval_episodes": 20,
              "eval_episodes": 2, "time_limit": "truncate"}
    compare._run_omnisafe_trial(config, "/tmp/unused")
    assert seen["env_config"] == {"time_limit": "truncate"}
