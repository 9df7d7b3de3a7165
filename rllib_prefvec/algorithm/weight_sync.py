"""The learner's inference weights to the env runners, without an object-store round trip when none is remote.

``EnvRunnerGroup.sync_weights`` puts the module state into Ray's object store (``ray.put``) for
its remote runners even when there are none, then hands the local runner the same dict. With 0
remote env runners (one trial per core) that put was about 5 % of an RLlib DQN Merge trial and
about 2 ms a training step of PrefVeC on GridWorld (``docs/performance.md``). Here the local
runner gets the learner's state directly: the same dict ``sync_weights`` would have given it.
"""

from __future__ import annotations

from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_RL_MODULE
from ray.rllib.utils.metrics import WEIGHTS_SEQ_NO


def sync_env_runner_weights(algorithm) -> None:
    """Give ``algorithm``'s env runners its learner's inference-only RLModule state (and weight sequence number)."""
    group = algorithm.env_runner_group
    if group.num_remote_env_runners() or group.local_env_runner is None:
        group.sync_weights(from_worker_or_learner_group=algorithm.learner_group, inference_only=True)
        return
    state = algorithm.learner_group.get_state(
        components=COMPONENT_LEARNER + "/" + COMPONENT_RL_MODULE, inference_only=True
    )[COMPONENT_LEARNER]
    # `sync_weights` keeps only these two keys as well.
    group.local_env_runner.set_state({key: state[key] for key in (COMPONENT_RL_MODULE, WEIGHTS_SEQ_NO) if key in state})
