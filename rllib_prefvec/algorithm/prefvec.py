"""PrefVeC: successor features with a preference-vector curriculum, as an RLlib Algorithm.

Szőke et al., "Adaptive Curriculum Learning with Successor Features for Imbalanced Compositional
Reward Functions", RA-L 2024; docs/design.md. The config extends DQN's (replay buffer, learning
start, target sync) with a ``.curriculum()`` section; ``training_step`` collects episodes, does
``updates_per_episode`` gradient updates per collected episode with weighted prioritized replay,
and switches task when the current task's episode budget is spent.

The defaults are the settings that produced the paper's numbers, i.e. the authors' public code
(GitHub ``szkLaszlo/PrefVec``) where the paper's text is silent or differs; docs/design.md lists
each one with the file and function it follows, and docs/results-gridworld.md what each is worth.

    from rllib_prefvec import PrefVeCConfig
    config = (PrefVeCConfig()
              .environment("prefvec/GridWorld-v0")
              .curriculum(mode="dynamic", rho=0.1, max_tasks=6, budget_episodes=20_000)
              .env_runners(num_env_runners=2))
    algo = config.build_algo()
"""

from __future__ import annotations

import warnings
from typing import Any, Dict, List, Optional, Sequence

import numpy as np
from ray.rllib.algorithms.algorithm_config import NotProvided
from ray.rllib.algorithms.dqn.dqn import DQN, DQNConfig
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.execution.rollout_ops import synchronous_parallel_sample
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.annotations import override
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    ENV_RUNNER_SAMPLING_TIMER,
    LEARNER_RESULTS,
    LEARNER_UPDATE_TIMER,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    NUM_EPISODES_LIFETIME,
    REPLAY_BUFFER_ADD_DATA_TIMER,
    REPLAY_BUFFER_SAMPLE_TIMER,
    REPLAY_BUFFER_UPDATE_PRIOS_TIMER,
    SYNCH_WORKER_WEIGHTS_TIMER,
    TD_ERROR_KEY,
    TIMERS,
)
from ray.rllib.utils.replay_buffers.utils import update_priorities_in_episode_replay_buffer
from ray.rllib.utils.serialization import serialize_type

from rllib_prefvec import curriculum as imc
from rllib_prefvec.algorithm.columnar_replay_buffer import ColumnarPrioritizedEpisodeReplayBuffer
from rllib_prefvec.algorithm.config_checks import check_prefvec_config
from rllib_prefvec.algorithm.curriculum_states import prioritized_observations, uniform_observations
from rllib_prefvec.algorithm.resumable_env_runner import ResumableEnvRunner
from rllib_prefvec.algorithm.weight_sync import sync_env_runner_weights
from rllib_prefvec.constants import (
    CURRICULUM,
    CURRICULUM_CHANGED_FRACTION,
    CURRICULUM_TASK,
    CURRICULUM_W,
    PHI,
    REPLAY,
)
from rllib_prefvec.curriculum.schedule import CurriculumSchedule, changed_action_fraction
from rllib_prefvec.envs.tune_registration import read_env_contract, register_tune_envs
from rllib_prefvec.replay_ratio import updates_to_make

register_tune_envs()  # so `.environment("prefvec/GridWorld-v0")` works inside Ray workers


class PrefVeCConfig(DQNConfig):
    """Configuration of PrefVeC; defaults are the paper's (§VII-A) and the authors' code's."""

    def __init__(self, algo_class=None):
        super().__init__(algo_class=algo_class or PrefVeC)
        # Paper: Adam 1e-3, gamma 0.99, batch 128, PER 500k.
        self.lr = 1e-3
        self.gamma = 0.99
        self.train_batch_size = 128
        # Published code (utils/helper_functions.py, limit_gradients): every gradient element
        # clamped to [-1, 1]; RLlib's own value clipping does exactly that.
        self.grad_clip = 1.0
        self.grad_clip_by = "value"
        # In gradient steps here (RLlib's DQN counts env steps). The paper's text says 10; the
        # published code's default (run_trainer.py --update_target_after) is 100.
        self.target_network_update_freq = 100
        self.n_step = 1
        self.double_q = False
        self.dueling = False
        # Authors' code: PER alpha 0.9, beta 0.6; learning starts after 1,280 transitions.
        # RLlib's prioritized buffer, plus a columnar sampler for the learner's fast path.
        self.replay_buffer_config = {
            "type": "rllib_prefvec.algorithm.columnar_replay_buffer.ColumnarPrioritizedEpisodeReplayBuffer",
            "capacity": 500_000,
            "alpha": 0.9,
            "beta": 0.6,
        }
        # Published: every task's fresh buffer must hold more than this many transitions.
        self.num_steps_sampled_before_learning_starts = 1280
        self.learning_starts_per_task = True
        self.catch_up_updates = True
        self.rollout_fragment_length = 16
        # Checkpoints hold the env runner's open episodes and the replay buffer, so that a resumed
        # run continues exactly (docs/guide.md, "Checkpoints and resume").
        self.env_runner_cls = ResumableEnvRunner
        self.store_buffer_in_checkpoints = True
        self.min_sample_timesteps_per_iteration = 250
        self.updates_per_episode = 10
        self.updates_per_env_step: Optional[float] = None
        self.updates_per_learner_call = 10
        self.exploration_epsilon = (0.5, 0.01, 0.4)
        self.psi_hiddens = [64, 32]
        self.psi_output_activation = "sigmoid"
        self.psi_network = "per_feature"
        self.psi_architecture = "auto"
        self.psi_ego_attention: Optional[Dict[str, Any]] = None
        self.td_loss = "squared"
        self.loss_reduction = "sum"
        self.adam_amsgrad = True
        self.adam_fused = True
        self.priority_epsilon = 0.01
        self.is_weight_normalization = "batch_max"
        self.truncation_is_terminal = False
        # Curriculum (docs/design.md, "The algorithm as run").
        self.curriculum_mode = "dynamic"
        self.target_preference: Optional[List[float]] = None
        self.preferences: Optional[List[List[float]]] = None
        self.rho = 0.1
        self.max_tasks = 6
        self.budget_episodes: Optional[int] = None
        self.priority = "weighted"
        self.priority_combine = "magnitudes"
        self.curriculum_num_states = 50_000
        self.curriculum_state_sampling = "prioritized"
        self.curriculum_epsilon = imc.DEFAULT_EPSILON
        self.curriculum_rule = "published"
        self.curriculum_gap = "all_features"
        self.after_target = "repeat"

    def curriculum(
        self,
        *,
        mode: str = NotProvided,
        target_preference: Optional[Sequence[float]] = NotProvided,
        preferences: Optional[Sequence[Sequence[float]]] = NotProvided,
        rho: float = NotProvided,
        max_tasks: int = NotProvided,
        budget_episodes: Optional[int] = NotProvided,
        priority: str = NotProvided,
        priority_combine: str = NotProvided,
        num_states: int = NotProvided,
        state_sampling: str = NotProvided,
        epsilon: float = NotProvided,
        rule: str = NotProvided,
        gap: str = NotProvided,
        after_target: str = NotProvided,
    ) -> "PrefVeCConfig":
        """The preference-vector curriculum.

        Args:
            mode: ``"dynamic"`` (PrefVeC_D, Eqs. 7-10), ``"static"`` (PrefVeC_S, the list in
                ``preferences``) or ``"none"`` (FastRL: one task, w_T).
            target_preference: w_T; default the env's ``target_preference``.
            preferences: the static curriculum, one row of d weights per task, ending at w_T.
            rho: the dynamic rule's ρ (the quantile of the per-state steps it takes). Paper: 0.1.
            max_tasks: number of tasks of the dynamic curriculum, the last one w_T. Paper: 6.
            budget_episodes: total training budget in episodes, split evenly over the tasks.
            priority: replay priority, ``"weighted"`` (wPER, Eq. 12) or ``"unweighted"`` (Eq. 13).
            priority_combine: how a transition's per-feature errors δ_j make its priority:
                ``"magnitudes"`` (``Σ_j |w_j δ_j|``), ``"signed"`` (``|Σ_j w_j δ_j|``, Eq. 12 as
                printed) or ``"published"`` (``|Σ_j w_j |δ_j||``, the authors' code); unweighted,
                ``Σ_j |δ_j|`` or ``|Σ_j δ_j|``. See ``rllib_prefvec.gpi.sf_priorities``.
            num_states: states sampled from the finished task's buffer for the dynamic rule (N_max).
                Published: 50,000.
            state_sampling: how those states are drawn: ``"prioritized"`` (by replay priority, the
                published code) or ``"uniform"``.
            epsilon: margin added to the step of ``rule="rho_fraction"``. Paper: 1e-3.
            rule: the dynamic rule: ``"published"`` (Eq. 10 with signed values as the authors' code
                computes it: few large steps) or ``"rho_fraction"`` (a fraction ρ of the states
                changes its greedy action: many small steps). See ``rllib_prefvec.curriculum``.
            gap: what ``rule="published"`` measures an action's gap (ψ(a_o) − ψ(a))·w on:
                ``"all_features"`` (Eq. 8) or ``"first_two_features"``, what the authors' code
                computes (written for two features: ``w_0`` on feature 0, 1 on feature 1, the rest
                left out). The same with two features and ``w_1 = 1`` (GridWorld, Merge); on
                Intersection the second leaves the arrival feature out.
            after_target: once w_T is reached before the last task, ``"repeat"`` trains w_T again
                as a new task at every remaining switch (the published code) or ``"stop"`` keeps
                training the task that reached it.
        """
        return self._set_provided(
            curriculum_mode=mode,
            target_preference=target_preference,
            preferences=preferences,
            rho=rho,
            max_tasks=max_tasks,
            budget_episodes=budget_episodes,
            priority=priority,
            priority_combine=priority_combine,
            curriculum_num_states=num_states,
            curriculum_state_sampling=state_sampling,
            curriculum_epsilon=epsilon,
            curriculum_rule=rule,
            curriculum_gap=gap,
            after_target=after_target,
        )

    def _set_provided(self, **settings) -> "PrefVeCConfig":
        """Set the attributes whose value is not ``NotProvided`` (RLlib's builder convention)."""
        for name, value in settings.items():
            if value is not NotProvided:
                setattr(self, name, value)
        return self

    @override(DQNConfig)
    def training(
        self,
        *,
        updates_per_episode: int = NotProvided,
        updates_per_env_step: Optional[float] = NotProvided,
        updates_per_learner_call: int = NotProvided,
        exploration_epsilon: Sequence[float] = NotProvided,
        psi_hiddens: Sequence[int] = NotProvided,
        psi_output_activation: str = NotProvided,
        psi_network: str = NotProvided,
        psi_architecture: str = NotProvided,
        psi_ego_attention: Optional[Dict[str, Any]] = NotProvided,
        td_loss: str = NotProvided,
        loss_reduction: str = NotProvided,
        adam_amsgrad: bool = NotProvided,
        adam_fused: bool = NotProvided,
        priority_epsilon: float = NotProvided,
        is_weight_normalization: str = NotProvided,
        truncation_is_terminal: bool = NotProvided,
        learning_starts_per_task: bool = NotProvided,
        catch_up_updates: bool = NotProvided,
        **kwargs,
    ) -> "PrefVeCConfig":
        """DQN's training settings plus PrefVeC's own.

        DQN's ``store_buffer_in_checkpoints`` is True by default here: checkpoints hold the replay
        buffer, so a resumed run continues exactly (docs/guide.md, "Checkpoints and resume").

        Args:
            updates_per_episode: gradient updates per collected episode. Paper: 10.
            updates_per_env_step: if set, gradient updates per sampled env step instead (DQN's
                replay ratio, for like-for-like comparisons); None uses ``updates_per_episode``.
            updates_per_learner_call: minibatch updates done in one learner call (same replay
                ratio; fewer calls amortize RLlib's per-call overhead). 1 is the paper's loop exactly.
            exploration_epsilon: ``(start, end, fraction)``: ε decays linearly from start to end
                over the first ``fraction`` of every task's episodes. Authors: (0.5, 0.01, 0.4).
            psi_hiddens: hidden layer sizes of each ψ head. Paper: [64, 32].
            psi_output_activation: ``"sigmoid"`` (paper) or ``"linear"``.
            psi_network: ``"per_feature"`` (d separate MLPs per task, the published code) or
                ``"shared"`` (one MLP per task with A·d outputs).
            psi_architecture: each ψ network is an ``"mlp"`` (``psi_hiddens``; the paper's
                GridWorld and Merge model) or an ``"ego_attention"`` network over the rows of a
                vehicle-list observation (rl-agents' ``EgoAttentionNetwork``; the paper's
                Intersection model, embeddings [64, 64], 2 attention heads, output [64, 64]).
                ``"auto"`` (default): the env's ``network_architecture`` attribute if it has one
                (Intersection: ``"ego_attention"``), else ``"mlp"``.
            psi_ego_attention: overrides of the ego-attention sizes (``entity_features``,
                ``embedding_sizes``, ``attention_heads``, ``output_hiddens``, ``presence_index``);
                None keeps the published ones.
            td_loss: per-feature loss, ``"squared"`` (δ², published), ``"mse"`` (½δ²) or ``"huber"``.
            loss_reduction: over the batch, ``"sum"`` (published) or ``"mean"``.
            adam_amsgrad: Adam with AMSGrad (published: True).
            adam_fused: torch's fused Adam kernel, ~3x faster on CPU and equal to the per-tensor
                loop up to float rounding; False: the published code's Adam, bit for bit.
            priority_epsilon: added to every replay priority before the exponent α (published: 0.01).
            is_weight_normalization: importance weights divided by the minibatch's largest
                (``"batch_max"``, published) or by the largest possible (``"buffer_min"``, RLlib's).
            truncation_is_terminal: no bootstrapping at a ``truncated`` step either. Default False:
                the env decides. This project's envs end at their time limit with
                ``terminated=True`` by default (the paper's runs; ``time_limit="truncate"`` to
                bootstrap), for every algorithm alike, so a comparison never mixes the two.
            learning_starts_per_task: ``num_steps_sampled_before_learning_starts`` counts each
                task's own transitions (its buffer is emptied at a switch; published) rather than
                all sampled steps of the run.
            catch_up_updates: updates owed while learning waited are made up later, at up to twice
                ``updates_per_episode`` (published: ``min(10 + owed, 20)`` per episode).
        """
        buffer_config = kwargs.get("replay_buffer_config")
        if isinstance(buffer_config, dict) and isinstance(buffer_config.get("type"), type):
            # RLlib 2.61 crashes on a buffer class here ("argument of type 'ABCMeta' is not
            # iterable"), and its own update_from_dict (tune.run, Tuner) turns dotted paths into
            # classes: keep the dotted path (docs/design.md, "RLlib pitfalls").
            kwargs["replay_buffer_config"] = {**buffer_config, "type": serialize_type(buffer_config["type"])}
        super().training(**kwargs)
        return self._set_provided(
            updates_per_episode=updates_per_episode,
            updates_per_env_step=updates_per_env_step,
            updates_per_learner_call=updates_per_learner_call,
            exploration_epsilon=exploration_epsilon,
            psi_hiddens=psi_hiddens,
            psi_output_activation=psi_output_activation,
            psi_network=psi_network,
            psi_architecture=psi_architecture,
            psi_ego_attention=psi_ego_attention,
            td_loss=td_loss,
            loss_reduction=loss_reduction,
            adam_amsgrad=adam_amsgrad,
            adam_fused=adam_fused,
            priority_epsilon=priority_epsilon,
            is_weight_normalization=is_weight_normalization,
            truncation_is_terminal=truncation_is_terminal,
            learning_starts_per_task=learning_starts_per_task,
            catch_up_updates=catch_up_updates,
        )

    # What the curriculum resolves to.
    def env_contract(self) -> Dict[str, Any]:
        """``feature_names`` and ``target_preference`` of the configured env (built once, then closed)."""
        if getattr(self, "_env_contract", None) is None:
            return read_env_contract(self.env, self.env_config)
        return self._env_contract

    def resolved_target_preference(self) -> np.ndarray:
        """w_T: the configured one, else the env's."""
        if self.target_preference is not None:
            return np.asarray(self.target_preference, dtype=np.float64)
        return np.asarray(self.env_contract()["target_preference"], dtype=np.float64)

    def resolved_psi_architecture(self) -> str:
        """The ψ network: the configured one, else (``"auto"``) the env's ``network_architecture``."""
        if self.psi_architecture != "auto":
            return self.psi_architecture
        return self.env_contract().get("network_architecture") or "mlp"

    def task_preferences(self) -> List[List[float]]:
        """The preferences known before training: the static list, or task 1 (dynamic), or w_T (none)."""
        target = self.resolved_target_preference()
        if self.curriculum_mode == "static":
            return [list(map(float, row)) for row in self.preferences]
        if self.curriculum_mode == "dynamic" and self.max_tasks > 1:
            return [list(map(float, imc.initial_preference(target)))]
        return [list(map(float, target))]

    @property
    def num_tasks(self) -> int:
        """K: heads allocated up front."""
        if self.curriculum_mode == "static":
            return len(self.preferences)
        if self.curriculum_mode == "dynamic":
            return int(self.max_tasks)
        return 1

    @override(DQNConfig)
    def validate(self) -> None:
        # Ours first: DQN's checks build the model config, which needs a valid curriculum.
        check_prefvec_config(self)
        self._env_contract = self.env_contract()
        super().validate()

    @property
    @override(DQNConfig)
    def _model_config_auto_includes(self) -> Dict[str, Any]:
        return super()._model_config_auto_includes | {
            "num_tasks": self.num_tasks,
            "target_preference": list(map(float, self.resolved_target_preference())),
            "initial_preferences": self.task_preferences(),
            "hiddens": list(self.psi_hiddens),
            "output_activation": self.psi_output_activation,
            "network": self.psi_network,
            "architecture": self.resolved_psi_architecture(),
            "ego_attention": dict(self.psi_ego_attention or {}),
            "initial_epsilon": float(self.exploration_epsilon[0]),
        }

    @override(DQNConfig)
    def get_default_rl_module_spec(self) -> RLModuleSpec:
        from rllib_prefvec.algorithm.successor_features_module import SuccessorFeaturesTorchModule

        return RLModuleSpec(module_class=SuccessorFeaturesTorchModule, model_config=self.model_config)

    @override(DQNConfig)
    def get_default_learner_class(self):
        from rllib_prefvec.algorithm.prefvec_learner import PrefVeCTorchLearner

        return PrefVeCTorchLearner


class PrefVeC(DQN):
    """The PrefVeC algorithm (paper §V-VI) on RLlib's new API stack."""

    @classmethod
    @override(DQN)
    def get_default_config(cls) -> PrefVeCConfig:
        return PrefVeCConfig()

    @override(DQN)
    def setup(self, config) -> None:
        super().setup(config)
        self._rng = np.random.default_rng(self.config.seed)
        self.local_replay_buffer = self._new_replay_buffer()
        self.schedule = CurriculumSchedule(
            mode=self.config.curriculum_mode,
            target=self.config.resolved_target_preference(),
            num_tasks=self.config.num_tasks,
            budget_episodes=self.config.budget_episodes,
            preferences=self.config.task_preferences(),
            rho=self.config.rho,
            margin=self.config.curriculum_epsilon,
            exploration=tuple(self.config.exploration_epsilon),
            rule=self.config.curriculum_rule,
            gap=self.config.curriculum_gap,
            after_target=self.config.after_target,
        )
        # The replay-ratio bookkeeping of training_step.
        self._counters = {"episodes_seen": 0, "env_steps_seen": 0, "update_credit": 0.0, "catch_up_allowance": 0.0,
                          "updates_in_task": 0}
        # Per iteration: how many sampled training transitions had each reward feature non-zero.
        self._sampled_phi_nonzero = np.zeros(len(self.config.env_contract()["feature_names"]))
        self._sampled_transitions = 0

    # One training step: sample, learn, maybe switch task.
    @override(DQN)
    def training_step(self) -> None:
        config = self.config
        with self.metrics.log_time((TIMERS, ENV_RUNNER_SAMPLING_TIMER)):
            episodes, env_runner_results = synchronous_parallel_sample(
                worker_set=self.env_runner_group,
                concat=True,
                sample_timeout_s=config.sample_timeout_s,
                _uses_new_env_runners=True,
                _return_metrics=True,
            )
        self.metrics.aggregate(env_runner_results, key=ENV_RUNNER_RESULTS)
        with self.metrics.log_time((TIMERS, REPLAY_BUFFER_ADD_DATA_TIMER)):
            if isinstance(self.local_replay_buffer, ColumnarPrioritizedEpisodeReplayBuffer):
                # Without remote env runners the chunks come straight from the local one.
                owned = not self.env_runner_group.num_remote_env_runners()
                self.local_replay_buffer.add(episodes, owned=owned)
            else:
                self.local_replay_buffer.add(episodes)

        episodes_total = int(self.metrics.peek((ENV_RUNNER_RESULTS, NUM_EPISODES_LIFETIME), default=0))
        env_steps = int(self.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0))
        counters = self._counters
        new_episodes = episodes_total - counters["episodes_seen"]
        new_steps = env_steps - counters["env_steps_seen"]
        counters["episodes_seen"], counters["env_steps_seen"] = episodes_total, env_steps

        # Learning waits for `num_steps_sampled_before_learning_starts` transitions: in the task's
        # own (fresh) buffer (published), or over the whole run, the fresh buffer of a later task
        # then only having to hold one train batch.
        stored = self.local_replay_buffer.get_num_timesteps()
        if config.learning_starts_per_task:
            can_learn = stored > config.num_steps_sampled_before_learning_starts
        else:
            can_learn = env_steps >= config.num_steps_sampled_before_learning_starts and stored >= config.train_batch_size
        if config.updates_per_env_step is None:
            owed = config.updates_per_episode * new_episodes
        else:
            owed = config.updates_per_env_step * new_steps
        to_do, counters["update_credit"], counters["catch_up_allowance"] = updates_to_make(
            owed, can_learn, counters["update_credit"], counters["catch_up_allowance"], config.catch_up_updates
        )
        while to_do > 0:
            num_updates = min(to_do, config.updates_per_learner_call)
            self._learn(num_updates, env_steps)
            counters["updates_in_task"] += num_updates
            to_do -= num_updates

        if self.schedule.due(episodes_total):
            self._switch_task(episodes_total)
        epsilon = self.schedule.exploration_epsilon(episodes_total)
        self._on_learners(lambda learner, e=epsilon: learner.set_epsilon(e))
        with self.metrics.log_time((TIMERS, SYNCH_WORKER_WEIGHTS_TIMER)):
            sync_env_runner_weights(self)
        self._log_curriculum()
        self._log_sampled_features()

    def _learn(self, num_updates: int, env_steps: int) -> None:
        """``num_updates`` minibatch updates in one learner call, then the replay priorities."""
        config = self.config
        beta = config.replay_buffer_config.get("beta")
        num_items = num_updates * config.train_batch_size
        with self.metrics.log_time((TIMERS, REPLAY_BUFFER_SAMPLE_TIMER)):
            if isinstance(self.local_replay_buffer, ColumnarPrioritizedEpisodeReplayBuffer):
                per = config.train_batch_size if config.is_weight_normalization == "batch_max" else None
                columns = self.local_replay_buffer.sample_transitions(num_items=num_items, beta=beta, normalize_per=per)
                data = {"batch": MultiAgentBatch({DEFAULT_MODULE_ID: SampleBatch(columns)}, env_steps=num_items)}
                phi = columns[PHI]
            else:  # any other episode buffer: RLlib's episode path and learner connector
                data = {"episodes": self.local_replay_buffer.sample(
                    num_items=num_items, n_step=1, gamma=config.gamma, beta=beta, include_infos=True
                )}
                phi = np.array([info["phi"] for episode in data["episodes"]
                                for info in episode.get_infos(slice(1, len(episode) + 1))])
        self._sampled_phi_nonzero += np.count_nonzero(phi, axis=0)
        self._sampled_transitions += len(phi)
        with self.metrics.log_time((TIMERS, LEARNER_UPDATE_TIMER)):
            learner_results = self.learner_group.update(
                **data,
                timesteps={NUM_ENV_STEPS_SAMPLED_LIFETIME: env_steps},
                minibatch_size=config.train_batch_size,
                num_epochs=1,
                shuffle_batch_per_epoch=False,
            )
            priorities = {}
            for result in learner_results:
                for module_id, module_results in result.items():
                    if TD_ERROR_KEY in module_results:
                        # One list of floats per minibatch; RLlib's tree-walking `convert_to_numpy`
                        # took ~1 ms per call for these 1,280 floats.
                        values = module_results.pop(TD_ERROR_KEY).peek()
                        priorities[module_id] = {
                            TD_ERROR_KEY: np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in values])}
            self.metrics.aggregate(learner_results, key=LEARNER_RESULTS)
        with self.metrics.log_time((TIMERS, REPLAY_BUFFER_UPDATE_PRIOS_TIMER)):
            update_priorities_in_episode_replay_buffer(replay_buffer=self.local_replay_buffer, td_errors=priorities)

    # Curriculum.
    def _switch_task(self, episodes_total: int) -> None:
        """Start the next task: its w, head copied from the finished one, fresh optimizer, ε, buffer."""
        if self._counters["updates_in_task"] == 0:
            self._warn_untrained_task(episodes_total)
        self._counters["updates_in_task"] = 0
        if self.config.curriculum_state_sampling == "prioritized" and isinstance(
            self.local_replay_buffer, ColumnarPrioritizedEpisodeReplayBuffer
        ):
            observations = prioritized_observations(self.local_replay_buffer, self.config.curriculum_num_states)
        else:
            observations = uniform_observations(self.local_replay_buffer, self.config.curriculum_num_states, self._rng)
        psi = None
        if len(observations):
            psi = self._on_learners(lambda learner, obs=observations: learner.active_psi(obs))[0]
        w_before = self.schedule.preference
        w_next = self.schedule.next_preference(psi)
        task = self.schedule.advance(w_next, episodes_total, changed_action_fraction(psi, w_before, w_next))
        w_list = [float(x) for x in w_next]
        self._on_learners(lambda learner, t=task, w=w_list: learner.switch_task(t, w))
        # A fresh buffer: the new task's transitions only (RLlib's buffer has no clear()).
        self.local_replay_buffer = self._new_replay_buffer()

    def _warn_untrained_task(self, episodes_total: int) -> None:
        """A task that ends without a single update leaves its head as it was copied: say why."""
        config = self.config
        start = config.num_steps_sampled_before_learning_starts
        if config.learning_starts_per_task:
            waits = (f"more than num_steps_sampled_before_learning_starts={start} transitions in each task's own "
                     "buffer (learning_starts_per_task=True, the published code's rule)")
        else:
            waits = (f"num_steps_sampled_before_learning_starts={start} env steps over the run and a train batch "
                     f"({config.train_batch_size}) in the task's buffer")
        warnings.warn(
            f"PrefVeC task {self.schedule.task} ended at {episodes_total} episodes without a gradient update: "
            f"its replay buffer held {self.local_replay_buffer.get_num_timesteps()} transitions, and learning waits "
            f"for {waits}. Each task gets budget_episodes / {self.schedule.num_tasks} episodes: give the run a "
            "larger budget or fewer tasks"
            + (", or .training(learning_starts_per_task=False)" if config.learning_starts_per_task else ""),
            stacklevel=1,
        )

    def _new_replay_buffer(self):
        """An empty replay buffer whose sampling is seeded from the algorithm's seed.

        RLlib's episode buffers draw from an unseeded generator; seeding them makes runs with the
        same ``.debugging(seed=...)`` replay the same transitions.
        """
        buffer = self._create_local_replay_buffer_if_necessary(self.config)
        buffer.rng = np.random.default_rng(self._rng.integers(2**63))
        return buffer

    def _on_learners(self, func) -> List[Any]:
        """``func(learner)`` on every learner (local or remote); raises the first error."""
        values = []
        for call in self.learner_group.foreach_learner(func):
            if not call.ok:
                raise call.get()
            values.append(call.get())
        return values

    def _log_curriculum(self) -> None:
        names = self.config.env_contract()["feature_names"]
        self.metrics.log_value((CURRICULUM, CURRICULUM_TASK), self.schedule.task, reduce="item")
        for name, value in zip(names, self.schedule.preference):
            self.metrics.log_value((CURRICULUM, CURRICULUM_W, name), float(value), reduce="item")
        self.metrics.log_value(
            (CURRICULUM, CURRICULUM_CHANGED_FRACTION), self.schedule.changed_fraction, reduce="item"
        )

    def _log_sampled_features(self) -> None:
        """``replay/<feature>_fraction``: the share of this iteration's training transitions with that
        reward feature non-zero (paper Fig. 3: how often wPER replays collisions); NaN in an
        iteration that trained on nothing."""
        names = self.config.env_contract()["feature_names"]
        for name, count in zip(names, self._sampled_phi_nonzero):
            # Counted since the iteration began, so the last training step's value covers all of it.
            fraction = count / self._sampled_transitions if self._sampled_transitions else float("nan")
            self.metrics.log_value((REPLAY, f"{name}_fraction"), fraction, reduce="item")

    @override(DQN)
    def step(self) -> Dict[str, Any]:
        self._sampled_phi_nonzero[:] = 0
        self._sampled_transitions = 0
        return super().step()

    def curriculum_state(self) -> Dict[str, Any]:
        """The curriculum (task, preferences, switch points) and the replay-ratio counters."""
        return {**self.schedule.state(), **self._counters}

    # Checkpoints carry the curriculum bookkeeping, the RNG and the replay buffer besides the module.
    @override(DQN)
    def get_state(self, *args, **kwargs) -> Dict[str, Any]:
        state = super().get_state(*args, **kwargs)
        state["prefvec_curriculum"] = self.curriculum_state()
        state["prefvec_rng"] = self._rng.bit_generator.state
        if self.config.store_buffer_in_checkpoints:
            state["prefvec_replay_buffer"] = {
                "buffer": self.local_replay_buffer.get_state(),
                "rng": self.local_replay_buffer.rng.bit_generator.state,
            }
        return state

    @override(DQN)
    def set_state(self, state: Dict[str, Any]) -> None:
        super().set_state(state)
        if "prefvec_curriculum" in state:
            saved = state["prefvec_curriculum"]
            self.schedule.load_state(saved)
            self._counters = {key: saved.get(key, value) for key, value in self._counters.items()}
        if "prefvec_replay_buffer" in state:
            self.local_replay_buffer = self._new_replay_buffer()
            self.local_replay_buffer.set_state(state["prefvec_replay_buffer"]["buffer"])
            self.local_replay_buffer.rng.bit_generator.state = state["prefvec_replay_buffer"]["rng"]
        if "prefvec_rng" in state:  # after the new buffer, which draws its seed from this generator
            self._rng.bit_generator.state = state["prefvec_rng"]
