"""The OmniSafe worker process of ``baselines.omnisafe_runner.run_omnisafe``: trains, reports each epoch.

It runs in a process of its own (multiprocessing "spawn"), because OmniSafe's seeding switches the
whole process to deterministic torch algorithms and ``import omnisafe`` installs a
``safety_gymnasium`` stand-in. OmniSafe's ``learn()`` has no callback, so the worker hooks the
logger's ``dump_tabular``, which ends every epoch, to build the epoch's record from the training
env's own episode outcomes, evaluate on schedule, and stop at the episode budget.
"""

from __future__ import annotations

import math
import os
import sys
import time
import traceback
from collections import deque
from pathlib import Path
from typing import Any, Callable

from baselines.omnisafe_cmdp import OMNISAFE_ENV_IDS, PAPER, resolve_env_entry
from baselines.omnisafe_runner import ALGORITHMS, WORKER_LOG, OmniSafeRunSpec, Record, omnisafe_custom_cfgs

WINDOW = 100
# Evaluation episodes draw from their own seed stream, as RLlib's evaluation env runners do.
EVAL_SEED_OFFSET = 10_000


class _BudgetReached(Exception):
    """Raised from OmniSafe's per-epoch logging to end ``learn()`` once the episode budget is met."""


def worker_main(spec: OmniSafeRunSpec, messages: Any) -> None:
    try:
        if spec.quiet:
            log = open(Path(spec.output_dir) / WORKER_LOG, "a", buffering=1, encoding="utf-8")  # noqa: SIM115
            # fd level too, for output written below Python (SUMO, torch).
            os.dup2(log.fileno(), 1)
            os.dup2(log.fileno(), 2)
            sys.stdout = sys.stderr = log
        # A set MASTER_ADDR makes OmniSafe call dist.init_process_group (utils/distributed.py:101).
        os.environ.pop("MASTER_ADDR", None)
        os.environ["OMP_NUM_THREADS"] = os.environ["MKL_NUM_THREADS"] = str(spec.threads)
        import torch

        torch.set_num_threads(spec.threads)
        from baselines import omnisafe_cmdp

        omnisafe_cmdp.set_process_env_config(spec.gym_id, spec.env_config, spec.preset)
        omnisafe_cmdp.register_omnisafe_envs()
        if spec.preset == PAPER:
            from baselines import omnisafe_categorical

            omnisafe_categorical.install()  # OmniSafe's classes for a Discrete action, in this process only
        import omnisafe

        agent = omnisafe.Agent(ALGORITHMS[spec.algo], OMNISAFE_ENV_IDS[spec.gym_id],
                               custom_cfgs=omnisafe_custom_cfgs(spec))
        if spec.preset == PAPER:
            omnisafe_categorical.register_log_keys(agent.agent)
        _train(agent, spec, messages)
        messages.put(("done", None))
        code = 0
    except BaseException:  # noqa: BLE001  (the parent must hear about any failure)
        messages.put(("error", traceback.format_exc()))
        code = 1
    # Skip the interpreter's teardown (~5 s for torch here): envs and OmniSafe's files are closed
    # by now; only the queue's feeder thread and our streams need flushing.
    messages.close()
    messages.join_thread()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _train(agent: Any, spec: OmniSafeRunSpec, messages: Any) -> None:
    algo = agent.agent
    reporter = _EpochReporter(agent, spec, messages)
    logger = algo.logger
    dump_tabular = logger.dump_tabular

    # OmniSafe's learn() has no callback; dump_tabular() ends every epoch (policy_gradient.py:283).
    def dump_tabular_and_report() -> None:
        dump_tabular()
        reporter.on_epoch()

    logger.dump_tabular = dump_tabular_and_report
    try:
        agent.learn()
    except _BudgetReached:
        # What learn() does after its last epoch (policy_gradient.py:286-295).
        logger.torch_save()
        logger.close()
        algo._env.close()
    finally:
        reporter.close()


class _EpochReporter:
    """Builds each epoch's record from the training env's episode outcomes and sends it."""

    def __init__(self, agent: Any, spec: OmniSafeRunSpec, messages: Any):
        self.agent, self.algo, self.spec, self.messages = agent, agent.agent, spec, messages
        # OnPolicyAdapter._env is the wrapper chain; Wrapper.__getattr__ forwards public names to our CMDP.
        self.train_env = self.algo._env._env
        self.window: deque = deque(maxlen=WINDOW)
        self.epoch = self.episodes_total = 0
        self.next_eval_at = 0
        self.latest_eval: dict[str, float] = {"eval/collision_rate": math.nan, "eval/success_rate": math.nan,
                                              "eval/episode_return_mean": math.nan, "eval/num_episodes": 0,
                                              "eval/at_episodes": -1}
        self.eval_env: Any = None
        self.started = time.time()

    def on_epoch(self) -> None:
        self.epoch += 1
        finished = self.train_env.pop_finished_episodes()
        self.window.extend(finished)
        self.episodes_total += len(finished)
        reached = self.episodes_total >= self.spec.episodes
        last = reached or self.epoch >= self.spec.epochs
        if self.episodes_total >= self.next_eval_at or (last and self.latest_eval["eval/at_episodes"] != self.episodes_total):
            self.latest_eval = {**self.evaluate(), "eval/at_episodes": self.episodes_total}
            self.next_eval_at = (self.episodes_total // self.spec.eval_interval + 1) * self.spec.eval_interval
        window = list(self.window)
        record: Record = {
            "epoch": self.epoch,
            "episodes_total": self.episodes_total,
            "env_steps_total": int(self.train_env.total_env_steps),
            "episodes_this_epoch": len(finished),
            **_rates(window, "")
        }
        for key in ("EpRet", "EpCost", "EpLen"):
            record[f"omnisafe/{key}"] = float(self.algo.logger.get_stats(f"Metrics/{key}")[0])
        record.update(self.latest_eval)
        record.update({"time_total_s": time.time() - self.started, "worker_pid": os.getpid(),
                       "omnisafe/log_dir": self.algo.logger.log_dir, "done": last})
        self.messages.put(("record", record))
        if reached:
            raise _BudgetReached

    def evaluate(self) -> dict[str, float]:
        """Run the deterministic policy (Gaussian mean, or categorical argmax) for ``eval_episodes`` episodes."""
        import torch

        from baselines.omnisafe_cmdp import ConstrainedEnv

        if self.eval_env is None:
            entry = resolve_env_entry(self.spec.gym_id)
            self.eval_env = ConstrainedEnv(entry.gym_id, {**self.spec.env_config, **dict(entry.evaluation_env_config)},
                                           self.spec.preset)
            self.eval_env.seed(self.spec.seed + EVAL_SEED_OFFSET)
        normalize = self._frozen_obs_normalizer()
        actor = self.algo._actor_critic.actor
        outcomes = []
        for _ in range(self.spec.eval_episodes):
            obs, _ = self.eval_env.reset()
            done = False
            while not done:
                with torch.no_grad():
                    action = actor.predict(normalize(obs), deterministic=True)
                obs, _, _, terminated, truncated, _ = self.eval_env.step(action.cpu().numpy())
                done = terminated or truncated
            outcomes.extend(self.eval_env.pop_finished_episodes())
        return {**_rates(outcomes, "eval/"), "eval/num_episodes": len(outcomes)}

    def _frozen_obs_normalizer(self) -> Callable[[Any], Any]:
        """OmniSafe's observation normalisation with today's statistics, not updated by evaluation.

        OmniSafe's Normalizer.normalize() always updates its statistics (common/normalizer.py:88-107).
        """
        import torch

        state = ({k: v.clone() for k, v in self.algo._env.save()["obs_normalizer"].state_dict().items()}
                 if self.agent.cfgs.algo_cfgs.obs_normalize else None)
        if state is None or int(state["_count"]) <= 1:  # as Normalizer.normalize: too few samples yet
            return lambda obs: torch.as_tensor(obs, dtype=torch.float32)
        mean, std, clip = state["_mean"], state["_std"], state["_clip"]
        return lambda obs: torch.clamp((torch.as_tensor(obs, dtype=torch.float32) - mean) / std, -clip, clip)

    def close(self) -> None:
        if self.eval_env is not None:
            self.eval_env.close()


def _rates(outcomes: list[Any], prefix: str) -> dict[str, float]:
    """Collision rate, success rate, mean w_T return and (training only) mean length of episode outcomes."""
    def mean(values: list[float]) -> float:
        return sum(values) / len(values) if values else math.nan

    rates = {f"{prefix}collision_rate": mean([o.is_collision for o in outcomes]),
             f"{prefix}success_rate": mean([o.is_success for o in outcomes]),
             f"{prefix}episode_return_mean": mean([o.return_w_t for o in outcomes])}
    if not prefix:
        rates["episode_len_mean"] = mean([o.length for o in outcomes])
    return rates
