"""RLlib's own algorithms as baselines, with the paper's settings (§VII-A).

They learn from the env's scalar reward ``phi · w_T`` — the imbalanced reward the paper shows
they fail on. The harness adds the env, resources, metrics, evaluation and seed.
"""

from __future__ import annotations

from ray.rllib.algorithms.dqn import DQNConfig
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

# The paper's network for every algorithm: MLP 64-32, then a linear layer to the outputs.
PAPER_MODEL = DefaultModelConfig(fcnet_hiddens=[64, 32], fcnet_activation="relu", head_fcnet_hiddens=[])

PAPER_LR = 1e-3
PAPER_GAMMA = 0.99
PAPER_BATCH_SIZE = 128
PAPER_REPLAY_CAPACITY = 500_000
ROLLOUT_FRAGMENT_LENGTH = 8


PAPER_UPDATES_PER_EPISODE = 10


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


def dqn_config(settings) -> DQNConfig:
    """RLlib DQN (double Q, no dueling head, prioritized replay) with the paper's settings."""
    return (
        DQNConfig()
        .training(
            lr=PAPER_LR,
            gamma=PAPER_GAMMA,
            train_batch_size=PAPER_BATCH_SIZE,
            training_intensity=training_intensity_for(
                paper_updates_per_env_step(settings.env.max_episode_steps), settings.num_env_runners),
            target_network_update_freq=10,
            num_steps_sampled_before_learning_starts=10 * PAPER_BATCH_SIZE,
            double_q=True,
            dueling=False,
            n_step=1,
            replay_buffer_config={
                "type": "PrioritizedEpisodeReplayBuffer",
                "capacity": PAPER_REPLAY_CAPACITY,
                "alpha": 0.6,
                "beta": 0.4,
            },
        )
        .env_runners(rollout_fragment_length=ROLLOUT_FRAGMENT_LENGTH)
        # Short iterations so an episode budget is met closely (RLlib's default is 1000 steps).
        .reporting(min_sample_timesteps_per_iteration=250)
        .rl_module(model_config=PAPER_MODEL)
    )
