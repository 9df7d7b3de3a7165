"""RLlib's DQN and SAC with their replay batches drawn as columns, and their buffers in checkpoints.

Both are RLlib's algorithms, learners, losses and RLModules unchanged. What differs:

- **Where a train batch comes from.** RLlib's new-stack ``PrioritizedEpisodeReplayBuffer.sample``
  builds one ``SingleAgentEpisode`` per drawn transition and the learner connector turns those
  back into columns: measured on GridWorld with SAC's 256-transition batches, about 70 % of a
  training step, several times the gradient update itself (``docs/performance.md``, "Baselines").
  Here a config's RLlib ``PrioritizedEpisodeReplayBuffer`` becomes PrefVeC's
  ``ColumnarPrioritizedEpisodeReplayBuffer`` (RLlib's buffer, with each transition also kept as a
  row), and a train batch is drawn as rows: the same priority
  rule, α, β and importance weights, handed to the learner as a ``MultiAgentBatch`` with exactly
  the columns RLlib's connector would have built for 1-step returns (``obs``, ``new_obs``,
  ``actions``, ``rewards``, ``terminateds``, ``truncateds``, ``n_step``, ``weights``).
  With ``n_step > 1``, a stateful module or several learners it falls back to RLlib's own path.
- **Checkpoints hold the replay buffer.** RLlib's new-stack ``Algorithm.get_state`` leaves it out
  (``store_buffer_in_checkpoints`` only reaches the old stack), so a resumed trial would start
  over from an empty buffer and a comparison stopped and resumed would not be the run it was.
- **The buffer's draws follow the run's seed.** RLlib's episode buffers sample from an unseeded
  generator (``EpisodeReplayBuffer.__init__``), so two DQN runs of one seed replayed different
  transitions; here the generator is seeded from ``config.seed`` and kept in checkpoints, as
  PrefVeC's is.
- **Non-finite TD errors fail the step** before they become priorities (``check_td_errors_finite``).
- **Without remote env runners the local one gets the learner's weights directly**
  (``rllib_prefvec.algorithm.weight_sync``), not through RLlib's ``sync_weights`` and its ``ray.put``.
- **An update's sampling rounds are one env-runner call once ε has settled**
  (``_can_sample_rounds_at_once``): the same steps, in fewer calls.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from ray.rllib.algorithms.dqn import DQN
from ray.rllib.algorithms.dqn.dqn import calculate_rr_weights
from ray.rllib.algorithms.sac import SAC
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.execution.rollout_ops import synchronous_parallel_sample
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    ENV_RUNNER_SAMPLING_TIMER,
    LEARNER_RESULTS,
    LEARNER_UPDATE_TIMER,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    REPLAY_BUFFER_ADD_DATA_TIMER,
    REPLAY_BUFFER_SAMPLE_TIMER,
    REPLAY_BUFFER_UPDATE_PRIOS_TIMER,
    SYNCH_WORKER_WEIGHTS_TIMER,
    TD_ERROR_KEY,
    TIMERS,
)
from ray.rllib.utils.from_config import from_config
from ray.rllib.utils.replay_buffers import EpisodeReplayBuffer, ReplayBuffer
from ray.rllib.utils.replay_buffers.utils import update_priorities_in_episode_replay_buffer

from rllib_prefvec.algorithm.columnar_replay_buffer import ColumnarPrioritizedEpisodeReplayBuffer
from rllib_prefvec.algorithm.weight_sync import sync_env_runner_weights
from rllib_prefvec.constants import PHI

REPLAY_BUFFER_STATE = "dqn_replay_buffer"
REPLAY_RNG_STATE = "dqn_replay_buffer_rng"
# The learner's batch: the buffer's rows without what only PrefVeC reads.
_NOT_FOR_THE_LEARNER = (PHI,)


class ColumnarReplayTraining:
    """RLlib's DQN ``training_step`` (which SAC inherits), with columnar train batches; see the module."""

    def _create_local_replay_buffer_if_necessary(self, config):
        """RLlib's buffer, but RLlib's ``PrioritizedEpisodeReplayBuffer`` becomes its columnar subclass.

        Swapped here rather than named in the config: SAC's config accepts only RLlib's buffer names.
        """
        replay = config.get("replay_buffer_config") or {}
        if replay.get("type") != "PrioritizedEpisodeReplayBuffer" or replay.get("no_local_replay_buffer"):
            buffer = super()._create_local_replay_buffer_if_necessary(config)
        else:
            buffer = from_config(ReplayBuffer, {**replay, "type": ColumnarPrioritizedEpisodeReplayBuffer,
                                                "metrics_num_episodes_for_smoothing": self.config.metrics_num_episodes_for_smoothing})
        if isinstance(buffer, EpisodeReplayBuffer) and config.get("seed") is not None:
            buffer.rng = np.random.default_rng(config.get("seed"))
        return buffer

    def _uses_columnar_batches(self) -> bool:
        config = self.config
        return (isinstance(self.local_replay_buffer, ColumnarPrioritizedEpisodeReplayBuffer)
                and config.n_step == 1 and not self._module_is_stateful and config.num_learners <= 1)

    def _training_step_new_api_stack(self):
        if not self._uses_columnar_batches():
            return super()._training_step_new_api_stack()
        config = self.config
        # RLlib's schedule: `store_weight` sampling rounds, then `sample_and_train_weight` updates.
        store_weight, sample_and_train_weight = calculate_rr_weights(config)
        at_once = self._can_sample_rounds_at_once(store_weight)
        for _ in range(1 if at_once else store_weight):
            with self.metrics.log_time((TIMERS, ENV_RUNNER_SAMPLING_TIMER)):
                if at_once:
                    runner = self.env_runner_group.local_env_runner
                    episodes = runner.sample(num_timesteps=store_weight * config.get_rollout_fragment_length())
                    env_runner_results = [runner.get_metrics()]
                else:
                    episodes, env_runner_results = synchronous_parallel_sample(
                        worker_set=self.env_runner_group, concat=True, sample_timeout_s=config.sample_timeout_s,
                        _uses_new_env_runners=True, _return_metrics=True,
                    )
            self.metrics.aggregate(env_runner_results, key=ENV_RUNNER_RESULTS)
            with self.metrics.log_time((TIMERS, REPLAY_BUFFER_ADD_DATA_TIMER)):
                self.local_replay_buffer.add(episodes, owned=not self.env_runner_group.num_remote_env_runners())

        env_steps = self.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0)
        if env_steps < config.num_steps_sampled_before_learning_starts:
            return
        for _ in range(sample_and_train_weight):
            with self.metrics.log_time((TIMERS, REPLAY_BUFFER_SAMPLE_TIMER)):
                batch = self._columnar_train_batch()
            with self.metrics.log_time((TIMERS, LEARNER_UPDATE_TIMER)):
                learner_results = self.learner_group.update(
                    batch=batch, timesteps={NUM_ENV_STEPS_SAMPLED_LIFETIME: env_steps})
                # The TD errors go to the buffer, not to the logs (as in RLlib's step).
                td_errors = defaultdict(list)
                for result in learner_results:
                    for module_id, module_results in result.items():
                        if TD_ERROR_KEY in module_results:
                            td_errors[module_id].extend(np.asarray(module_results.pop(TD_ERROR_KEY).peek()))
                td_errors = {module_id: {TD_ERROR_KEY: np.concatenate([np.ravel(v) for v in values])}
                             for module_id, values in td_errors.items()}
                self.metrics.aggregate(learner_results, key=LEARNER_RESULTS)
            check_td_errors_finite(td_errors, env_steps)
            with self.metrics.log_time((TIMERS, REPLAY_BUFFER_UPDATE_PRIOS_TIMER)):
                update_priorities_in_episode_replay_buffer(replay_buffer=self.local_replay_buffer, td_errors=td_errors)
        with self.metrics.log_time((TIMERS, SYNCH_WORKER_WEIGHTS_TIMER)):
            sync_env_runner_weights(self)

    def _can_sample_rounds_at_once(self, rounds: int) -> bool:
        """Whether RLlib's ``rounds`` one-fragment sampling calls can be one call as long as all of them.

        Between those calls nothing learns and no weights move, so the only thing a call boundary
        changes is the step count RLlib hands the module for its ε schedule: the lifetime count
        from the last iteration's start plus the steps of the current call. Once that count is past
        the schedule's last point, ε is constant and one long call acts, draws and stores exactly
        what the short calls would (``tests/test_columnar_baselines.py``), with 1/``rounds`` of
        the per-call work: Merge's 10 updates per 250-step episode are one update per 3 fragments.
        With remote env runners the buffer would get the runners' chunks in another order.
        """
        if rounds <= 1 or self.env_runner_group.num_remote_env_runners():
            return False
        runner = self.env_runner_group.local_env_runner
        epsilon = getattr(self.config, "epsilon", None)
        if runner is None or epsilon is None:
            return False
        last_change = epsilon[-1][0] if isinstance(epsilon, (list, tuple)) else 0
        return runner.num_env_steps_sampled_lifetime >= last_change

    def _columnar_train_batch(self) -> MultiAgentBatch:
        """One train batch drawn by priority, as the columns RLlib's learner connector builds."""
        num_items = self.config.total_train_batch_size
        beta = self.config.replay_buffer_config.get("beta")
        columns = self.local_replay_buffer.sample_transitions(num_items=num_items, beta=0.0 if beta is None else beta)
        batch = {name: column for name, column in columns.items() if name not in _NOT_FOR_THE_LEARNER}
        batch["n_step"] = np.ones(num_items, dtype=np.int64)
        return MultiAgentBatch({DEFAULT_MODULE_ID: SampleBatch(batch)}, env_steps=num_items)

    def get_state(self, *args, **kwargs):
        state = super().get_state(*args, **kwargs)
        if self.local_replay_buffer is not None:
            state[REPLAY_BUFFER_STATE] = self.local_replay_buffer.get_state()
            if isinstance(self.local_replay_buffer, EpisodeReplayBuffer):  # RLlib's state leaves the generator out
                state[REPLAY_RNG_STATE] = self.local_replay_buffer.rng.bit_generator.state
        return state

    def set_state(self, state) -> None:
        super().set_state(state)
        if REPLAY_BUFFER_STATE in state and self.local_replay_buffer is not None:
            self.local_replay_buffer.set_state(state[REPLAY_BUFFER_STATE])
        if REPLAY_RNG_STATE in state and isinstance(self.local_replay_buffer, EpisodeReplayBuffer):
            self.local_replay_buffer.rng.bit_generator.state = state[REPLAY_RNG_STATE]


def check_td_errors_finite(td_errors: dict, env_steps: int) -> None:
    """Fail the trial when an update's TD errors hold NaN or inf, before they become priorities.

    A NaN priority poisons the buffer's sum tree: the next draws land past its filled part and fail
    far from the cause (seen: an ``IndexError`` in ``sample_transitions`` after a SAC diverged).

    Raises:
        FloatingPointError: naming the module, how many errors and the env step.
    """
    for module_id, errors in td_errors.items():
        bad = ~np.isfinite(errors[TD_ERROR_KEY])
        if bad.any():
            raise FloatingPointError(
                f"{module_id}: {int(bad.sum())} of {bad.size} TD errors are NaN or inf at env step {env_steps:,}: "
                "the learner diverged (its loss went non-finite), and as replay priorities they would corrupt the buffer")


class ColumnarReplayDQN(ColumnarReplayTraining, DQN):
    """RLlib's DQN with columnar train batches, and its replay buffer seeded and in checkpoints."""


class ColumnarReplaySAC(ColumnarReplayTraining, SAC):
    """RLlib's SAC with columnar train batches, and its replay buffer seeded and in checkpoints."""
