"""RLlib's own algorithms as baselines, in two presets (``TrialSettings.baselines``).

They learn from the env's scalar reward ``phi · w_T`` — the imbalanced reward the paper shows
they fail on. The harness adds the env, resources, metrics, evaluation and seed; the env's time
limit ends episodes the same way for them as for PrefVeC (terminal by default).

- ``"matched"`` (default): every baseline gets what PrefVeC gets wherever the two have the same
  knob: the paper's 64-32 network and learning rate, the replay buffer (capacity and PER α/β),
  the batch, 10 updates per episode and, for DQN, a hard target sync every 100 gradient updates
  (RLlib's DQN counts that interval in sampled env steps, so it is converted).
- ``"paper"``: PPO and SAC as the paper's authors ran them (their ``example/rllib_examples.py``,
  ``train_function``: a stock ``PPOConfig()`` / ``SACConfig()`` of ray 2.4.0, nothing overridden).
  RLlib 2.4's defaults are written out below, so a newer RLlib's defaults cannot move them. The
  authors' DQN is their own (``QN/q_agent.py``) with PrefVeC's settings, so DQN is the same in
  both presets.
"""

from __future__ import annotations

import dataclasses
import math

from ray.rllib.algorithms.dqn import DQNConfig
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.algorithms.sac import SACConfig
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.rllib.core.rl_module.rl_module import RLModuleSpec

from baselines.columnar_replay import ColumnarReplayDQN, ColumnarReplaySAC
from baselines.dqn_module import DQNTorchModule
from baselines.sac_learner import CheckpointedAlphaSACTorchLearner
from rllib_prefvec.harness.registry import check_baseline_preset

# The paper's network for every algorithm: MLP 64-32, then a linear layer to the outputs.
PAPER_MODEL = DefaultModelConfig(fcnet_hiddens=[64, 32], fcnet_activation="relu", head_fcnet_hiddens=[])

PAPER_LR = 1e-3
PAPER_GAMMA = 0.99
PAPER_BATCH_SIZE = 128
PAPER_REPLAY_CAPACITY = 500_000
# PrefVeC's prioritized replay (the authors' run_trainer.py --mem_alpha / --mem_beta).
PAPER_PER_ALPHA = 0.9
PAPER_PER_BETA = 0.6
# Hard target sync every this many gradient updates (run_trainer.py --update_target_after).
PAPER_TARGET_UPDATE_UPDATES = 100
ROLLOUT_FRAGMENT_LENGTH = 8
MIN_STEPS_PER_ITERATION = 250


PAPER_UPDATES_PER_EPISODE = 10
# PPO collects this many env steps per iteration: 10 minibatches of the paper's 128.
PPO_TRAIN_BATCH_SIZE = 10 * PAPER_BATCH_SIZE
PPO_NUM_EPOCHS = 10
# SAC-Discrete's target entropy as a fraction of the uniform policy's log|A| (CleanRL's choice).
SAC_TARGET_ENTROPY_SCALE = 0.89

# RLlib 2.4's PPOConfig() defaults (the "paper" preset): the [256, 256] tanh network with a
# separate value network (2.4's PPOConfig set the model's vf_share_layers=False), and the training
# settings. The batch sizes are totals: the presets split them over the learners.
RLLIB_24_PPO_MODEL = DefaultModelConfig(fcnet_hiddens=[256, 256], fcnet_activation="tanh", vf_share_layers=False)
RLLIB_24_PPO_TRAINING = dict(
    lr=5e-5, gamma=0.99, lambda_=1.0, clip_param=0.3, vf_clip_param=10.0, vf_loss_coeff=1.0, entropy_coeff=0.0,
    use_kl_loss=True, kl_coeff=0.2, kl_target=0.01, train_batch_size_per_learner=4000, minibatch_size=128,
    num_epochs=30, grad_clip=None,
)
# RLlib 2.4's SACConfig() defaults: [256, 256] relu Q and policy networks, one update of 256 per
# env step (rollout fragments of 1 step, one update each) after 1,500 steps, and a prioritized
# buffer of 1e6 (α 0.6, β 0.4). RLlib 2.4 read target_entropy "auto" as 0.98·log|A| for discrete
# actions (SACTorchModel); RLlib 2.61's "auto" is -1 there, so it is set.
RLLIB_24_SAC_MODEL = DefaultModelConfig(fcnet_hiddens=[256, 256], fcnet_activation="relu", head_fcnet_hiddens=[])
RLLIB_24_SAC_TRAINING = dict(
    actor_lr=3e-4, critic_lr=3e-4, alpha_lr=3e-4, gamma=0.99, tau=5e-3, initial_alpha=1.0, twin_q=True, n_step=1,
    train_batch_size_per_learner=256, num_steps_sampled_before_learning_starts=1500, grad_clip=None,
    replay_buffer_config={"type": "PrioritizedEpisodeReplayBuffer", "capacity": 1_000_000, "alpha": 0.6, "beta": 0.4},
)
RLLIB_24_SAC_TARGET_ENTROPY_SCALE = 0.98
RLLIB_24_SAC_UPDATES_PER_ENV_STEP = 1.0



def paper_replay_buffer() -> dict:
    """RLlib's prioritized episode replay with PrefVeC's capacity, α and β (columnar: ``columnar_replay``)."""
    return {"type": "PrioritizedEpisodeReplayBuffer", "capacity": PAPER_REPLAY_CAPACITY,
            "alpha": PAPER_PER_ALPHA, "beta": PAPER_PER_BETA}


def training_intensity_for(updates_per_env_step: float, num_env_runners: int,
                           batch_size: int = PAPER_BATCH_SIZE) -> float:
    """DQN's ``training_intensity`` for ``updates_per_env_step`` gradient updates per sampled env step.

    RLlib's replay-ratio formula (``calculate_rr_weights``) divides by ``num_env_runners + 1``
    while sampling comes from ``max(num_env_runners, 1)`` runners.
    """
    return updates_per_env_step * batch_size * max(num_env_runners, 1) / (num_env_runners + 1)


def paper_updates_per_env_step(max_episode_steps: int) -> float:
    """The paper's 10 updates per episode as the fixed per-step ratio RLlib's DQN offers.

    Exact for full-length episodes, which is where an idle DQN spends its training.
    """
    return PAPER_UPDATES_PER_EPISODE / max_episode_steps


def target_update_env_steps(updates: int, updates_per_env_step: float) -> int:
    """RLlib DQN's ``target_network_update_freq`` (in sampled env steps) for a sync every ``updates`` updates."""
    return max(1, round(updates / updates_per_env_step))


def dqn_config(settings) -> DQNConfig:
    """RLlib DQN (double Q, no dueling head, prioritized replay) with the paper's settings.

    On an env whose ``network_architecture`` is ``"ego_attention"`` (Intersection) the Q-network
    is rl-agents' ego-attention network, as in the paper, instead of the MLP.
    """
    updates_per_env_step = paper_updates_per_env_step(settings.env.max_episode_steps)
    config = (
        DQNConfig(algo_class=ColumnarReplayDQN)
        .training(
            lr=PAPER_LR,
            gamma=PAPER_GAMMA,
            train_batch_size=PAPER_BATCH_SIZE,
            training_intensity=training_intensity_for(updates_per_env_step, settings.num_env_runners),
            target_network_update_freq=target_update_env_steps(PAPER_TARGET_UPDATE_UPDATES, updates_per_env_step),
            num_steps_sampled_before_learning_starts=10 * PAPER_BATCH_SIZE,
            double_q=True,
            dueling=False,
            n_step=1,
            replay_buffer_config=paper_replay_buffer(),
        )
        .env_runners(rollout_fragment_length=ROLLOUT_FRAGMENT_LENGTH)
        # Short iterations so an episode budget is met closely (RLlib's default is 1000 steps).
        .reporting(min_sample_timesteps_per_iteration=MIN_STEPS_PER_ITERATION)
        .rl_module(rl_module_spec=RLModuleSpec(module_class=DQNTorchModule), model_config=PAPER_MODEL)
    )
    if settings.env.network_architecture == "ego_attention":
        from baselines.ego_attention_dqn import EGO_ATTENTION_KEY, EgoAttentionDQNTorchModule

        config.rl_module(rl_module_spec=RLModuleSpec(module_class=EgoAttentionDQNTorchModule),
                         model_config={**dataclasses.asdict(PAPER_MODEL), EGO_ATTENTION_KEY: {}})
    return config


def _per_learner(training: dict, settings) -> dict:
    """``training`` with its total ``train_batch_size_per_learner`` split over the run's learners."""
    learners = max(settings.num_learners, 1)
    return {**training, "train_batch_size_per_learner": training["train_batch_size_per_learner"] // learners}


def ppo_config(settings) -> PPOConfig:
    """RLlib PPO in ``settings.baselines``' preset.

    ``"matched"``: the paper's network, learning rate and minibatch size; each iteration collects
    ``PPO_TRAIN_BATCH_SIZE`` env steps and makes ``PPO_NUM_EPOCHS`` passes over them in minibatches
    of 128. ``"paper"``: RLlib 2.4's defaults (``RLLIB_24_PPO_*``).
    """
    if check_baseline_preset(settings.baselines) == "paper":
        return PPOConfig().training(**_per_learner(RLLIB_24_PPO_TRAINING, settings)).rl_module(
            model_config=RLLIB_24_PPO_MODEL)
    return (
        PPOConfig()
        .training(
            lr=PAPER_LR,
            gamma=PAPER_GAMMA,
            train_batch_size_per_learner=PPO_TRAIN_BATCH_SIZE,
            minibatch_size=PAPER_BATCH_SIZE,
            num_epochs=PPO_NUM_EPOCHS,
        )
        .rl_module(model_config=PAPER_MODEL)
    )


def sac_target_entropy(num_actions: int, scale: float = SAC_TARGET_ENTROPY_SCALE) -> float:
    """Target entropy for SAC with ``num_actions`` discrete actions: ``scale`` · log|A|.

    RLlib 2.61's ``"auto"`` gives ``-1`` for any Discrete space, a bound a discrete policy's entropy
    (always >= 0) never reaches, so alpha would only shrink.
    """
    return scale * math.log(num_actions)


def sac_config(settings) -> SACConfig:
    """RLlib SAC for discrete actions, explicit target entropy, in ``settings.baselines``' preset.

    ``"matched"``: the paper's network, learning rate, batch, replay buffer and 10 updates per
    episode. ``"paper"``: RLlib 2.4's defaults (``RLLIB_24_SAC_*``).
    """
    if check_baseline_preset(settings.baselines) == "paper":
        return (
            SACConfig(algo_class=ColumnarReplaySAC)
            .training(
                **_per_learner(RLLIB_24_SAC_TRAINING, settings),
                target_entropy=sac_target_entropy(settings.env.num_actions, RLLIB_24_SAC_TARGET_ENTROPY_SCALE),
                # RLlib's replay ratio counts the total batch over all learners.
                training_intensity=training_intensity_for(RLLIB_24_SAC_UPDATES_PER_ENV_STEP, settings.num_env_runners,
                                                          batch_size=RLLIB_24_SAC_TRAINING["train_batch_size_per_learner"]),
            )
            .learners(learner_class=CheckpointedAlphaSACTorchLearner)  # RLlib's leaves α out of checkpoints
            # 8-step fragments with the same update-to-step ratio as 2.4's 1-step fragments: the
            # ratio is what learning depends on, and 1-step fragments cost a training step per env step.
            .env_runners(rollout_fragment_length=ROLLOUT_FRAGMENT_LENGTH)
            .reporting(min_sample_timesteps_per_iteration=MIN_STEPS_PER_ITERATION)
            .rl_module(model_config=RLLIB_24_SAC_MODEL)
        )
    return (
        SACConfig(algo_class=ColumnarReplaySAC)
        .training(
            actor_lr=PAPER_LR,
            critic_lr=PAPER_LR,
            alpha_lr=PAPER_LR,
            gamma=PAPER_GAMMA,
            train_batch_size_per_learner=PAPER_BATCH_SIZE,
            target_entropy=sac_target_entropy(settings.env.num_actions),
            training_intensity=training_intensity_for(
                paper_updates_per_env_step(settings.env.max_episode_steps), settings.num_env_runners),
            num_steps_sampled_before_learning_starts=10 * PAPER_BATCH_SIZE,
            n_step=1,
            replay_buffer_config=paper_replay_buffer(),
        )
        .learners(learner_class=CheckpointedAlphaSACTorchLearner)
        .env_runners(rollout_fragment_length=ROLLOUT_FRAGMENT_LENGTH)
        .reporting(min_sample_timesteps_per_iteration=MIN_STEPS_PER_ITERATION)
        .rl_module(model_config=PAPER_MODEL)
    )
