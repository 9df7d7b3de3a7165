"""The SAC learner's one finiteness check per update: RLlib's update where gradients are finite, RLlib's own path where not."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from ray.rllib.algorithms.sac import SACConfig
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.learner.torch.torch_learner import TorchLearner

from baselines.columnar_replay import ColumnarReplaySAC
from baselines.sac_learner import CheckpointedAlphaSACTorchLearner
from tests.chain_env import CHAIN_ID
from tests.test_columnar_baselines import small_chain_config


@pytest.mark.integration
@pytest.mark.single_core
def test_finite_updates_learn_what_rllibs_apply_gradients_learns(two_cpu_ray, monkeypatch):
    calls = []
    rllib_apply = TorchLearner.apply_gradients
    monkeypatch.setattr(TorchLearner, "apply_gradients",
                        lambda learner, grads: calls.append(1) or rllib_apply(learner, grads))

    def trained(apply_gradients):
        monkeypatch.setattr(CheckpointedAlphaSACTorchLearner, "apply_gradients", apply_gradients)
        # Fixed-length iterations (SAC's last at least 1 s by default), so the runs are comparable.
        config = small_chain_config(SACConfig, ColumnarReplaySAC).learners(learner_class=CheckpointedAlphaSACTorchLearner)
        algo = config.reporting(min_time_s_per_iteration=0).build_algo()
        try:
            for _ in range(4):
                algo.train()
            learner = algo.learner_group._learner
            return ([p.detach().clone() for p in learner.module[DEFAULT_MODULE_ID].parameters()]
                    + [learner.curr_log_alpha[DEFAULT_MODULE_ID].detach().clone()])
        finally:
            algo.stop()

    one_check = trained(CheckpointedAlphaSACTorchLearner.apply_gradients)
    assert not calls  # every update took the one-check path
    through_rllib = trained(TorchLearner.apply_gradients)
    assert calls
    assert len(one_check) > 5 and all(torch.equal(a, b) for a, b in zip(one_check, through_rllib))


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_a_non_finite_gradient_goes_through_rllibs_zeroing(bad):
    config = SACConfig().environment(CHAIN_ID).learners(learner_class=CheckpointedAlphaSACTorchLearner)
    env = gym.make(CHAIN_ID)
    learner = config.build_learner(env=env)
    references = list(learner._params)
    grads = {ref: torch.ones_like(learner._params[ref]) for ref in references}
    grads[references[0]] = grads[references[0]].clone()
    grads[references[0]].view(-1)[0] = bad
    learner.apply_gradients(grads)
    applied = learner._params[references[0]].grad
    assert applied is not grads[references[0]]  # RLlib's nan_to_num copy, not the gradient given
    assert torch.isfinite(applied).all() and applied.view(-1)[1] == 1.0
    assert np.isfinite(learner._params[references[0]].detach().numpy()).all()
    env.close()
