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


def _differences(config, stock, fields):
    return {name for name in fields if getattr(config, name) != getattr(stock, name)}


def test_the_paper_preset_is_rllibs_ppo_and_sac_defaults_but_for_the_settings_ray_changed_since_2_4():
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.algorithms.sac import SACConfig

    settings = TrialSettings(env=ENVS["gridworld"], episodes=10, baselines="paper")
    ppo, sac = ppo_config(settings), sac_config(settings)
    # Ray 2.61's own defaults, the independent truth where they kept ray 2.4's values.
    ppo_fields = ["lr", "gamma", "lambda_", "clip_param", "vf_clip_param", "vf_loss_coeff", "entropy_coeff",
                  "use_kl_loss", "kl_coeff", "kl_target", "train_batch_size_per_learner", "minibatch_size",
                  "num_epochs", "grad_clip"]
    assert _differences(ppo, PPOConfig(), ppo_fields) == set()
    assert (ppo.lr, ppo.lambda_, ppo.clip_param, ppo.num_epochs, ppo.minibatch_size) == (5e-5, 1.0, 0.3, 30, 128)
    # ray 2.4's model: [256, 256] tanh with its own value network (2.61 shares the layers by default).
    assert ppo.model_config["fcnet_hiddens"] == [256, 256] and ppo.model_config["fcnet_activation"] == "tanh"
    assert ppo.model_config["vf_share_layers"] is False
    sac_fields = ["critic_lr", "alpha_lr", "gamma", "tau", "initial_alpha", "twin_q", "n_step",
                  "train_batch_size_per_learner", "num_steps_sampled_before_learning_starts", "grad_clip",
                  "replay_buffer_config"]
    assert _differences(sac, SACConfig(), sac_fields) == set()
    # What ray changed since 2.4: the actor's learning rate (3e-4 then, 3e-5 now) and "auto" entropy.
    assert sac.actor_lr == 3e-4 != SACConfig().actor_lr
    assert sac.target_entropy == pytest.approx(0.98 * np.log(5))
    assert sac.model_config["fcnet_hiddens"] == [256, 256] and sac.model_config["fcnet_activation"] == "relu"
    # 2.4 made one update of 256 per sampled env step: 256 trained per sampled step, from any fragment.
    assert sac.training_intensity == 256.0
    # The batches are totals: two learners take half each, and SAC's replay ratio stays 2.4's.
    two = TrialSettings(env=ENVS["gridworld"], episodes=10, baselines="paper", num_learners=2)
    assert ppo_config(two).train_batch_size_per_learner == 2000
    assert sac_config(two).train_batch_size_per_learner == 128 and sac_config(two).training_intensity == 256.0


def test_the_matched_preset_is_the_default_and_a_wrong_preset_is_refused():
    default, matched = TrialSettings(env=ENVS["gridworld"], episodes=10), TrialSettings(
        env=ENVS["gridworld"], episodes=10, baselines="matched")
    for build in (ppo_config, sac_config, dqn_config):
        assert build(default).to_dict() == build(matched).to_dict()
    assert dqn_config(TrialSettings(env=ENVS["gridworld"], episodes=10, baselines="paper")).to_dict() == \
        dqn_config(default).to_dict()  # the authors' DQN had PrefVeC's settings: one DQN for both
    with pytest.raises(ValueError, match="unknown baselines preset 'authors'; choose one of: matched, paper"):
        ppo_config(TrialSettings(env=ENVS["gridworld"], episodes=10, baselines="authors"))


def test_tables_name_each_preset_of_a_baseline():
    from rllib_prefvec.harness.registry import algorithm_label

    assert [algorithm_label(a, "paper") for a in ("ppo", "sac", "cpo", "p3o", "dqn", "prefvec_d")] == [
        "ppo (paper)", "sac (paper)", "cpo (paper)", "p3o (paper)", "dqn", "prefvec_d"]
    assert [algorithm_label(a, "matched") for a in ("ppo", "cpo", "dqn", "fastrl")] == [
        "ppo (matched)", "cpo (matched)", "dqn", "fastrl"]


@pytest.mark.parametrize("algo", ["prefvec_d", "dqn", "ppo", "sac"])
@pytest.mark.parametrize("time_limit", ["terminal", "truncate"])
def test_every_rllib_algorithm_gets_the_same_time_limit_for_training_and_evaluation(algo, time_limit):
    from rllib_prefvec.harness.training import build_algorithm_config

    settings = TrialSettings(env=ENVS["merge"], episodes=10, time_limit=time_limit)
    config = build_algorithm_config(algo, settings)
    assert config.env_config == {"time_limit": time_limit}
    # Merge evaluates on an env runner of its own, with the training env's config (libsumo there too).
    assert config.evaluation_config["env_config"] == {"time_limit": time_limit}
    assert config.evaluation_num_env_runners == 1
    bundles = config.algo_class.default_resource_request(config).bundles
    assert sum(bundle["CPU"] for bundle in bundles) == pytest.approx(1.0)  # two trials still share two CPUs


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


def test_a_runs_own_w_T_reaches_every_algorithm_and_prefvec_s_curriculum_ends_there():
    from rllib_prefvec.algorithm.variants import check_static_curriculum, static_curriculum
    from rllib_prefvec.envs.tune_registration import read_env_contract
    from rllib_prefvec.harness.training import build_algorithm_config

    paper = ENVS["merge"].static_curriculum  # collision weights 0, -2, -50, -1000, -5000, -1e6
    assert static_curriculum(paper) == [[w, 1.0] for w in (0.0, -2.0, -50.0, -1000.0, -5000.0, -1e6)]
    assert static_curriculum(paper, [-100.0, 1.0]) == [[0.0, 1.0], [-2.0, 1.0], [-50.0, 1.0], [-100.0, 1.0]]
    assert static_curriculum(paper, [-1000.0, 1.0]) == [[0.0, 1.0], [-2.0, 1.0], [-50.0, 1.0], [-1000.0, 1.0]]
    assert static_curriculum(paper, [-100.0, 2.0]) is None  # the run must give its tasks
    assert static_curriculum((), [-100.0, 1.0]) == [[-100.0, 1.0]]  # an env without a list
    with pytest.raises(ValueError, match="--curriculum preferences="):
        check_static_curriculum(ENVS["merge"], ["prefvec_s"], {"target_preference": [-100.0, 2.0]}, None)
    check_static_curriculum(ENVS["merge"], ["prefvec_s"], {"target_preference": [-100.0, 2.0]},
                            {"preferences": [[0.0, 2.0], [-100.0, 2.0]]})  # given: fine
    settings = TrialSettings(env=ENVS["merge"], episodes=10, env_options={"target_preference": [-100.0, 1.0]})
    for algo in ("prefvec_s", "dqn"):
        config = build_algorithm_config(algo, settings)
        assert config.env_config == {"time_limit": "terminal", "target_preference": [-100.0, 1.0]}
        assert config.evaluation_config["env_config"]["target_preference"] == [-100.0, 1.0]
    assert config.env_config is not settings.env_options
    assert read_env_contract(ENVS["merge"].gym_id, config.env_config)["target_preference"] == [-100.0, 1.0]
    assert build_algorithm_config("prefvec_s", settings).preferences[-1] == [-100.0, 1.0]
