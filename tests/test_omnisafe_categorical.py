"""The "paper" preset of the OmniSafe baselines: categorical actor, reward/cost split, real CPO updates.

Everything that imports OmniSafe runs in a fresh interpreter: ``import omnisafe`` installs a
``safety_gymnasium`` stand-in, ``baselines.omnisafe_categorical.install`` rebinds OmniSafe names and
OmniSafe's seeding switches on deterministic torch for the whole process; none of it may leak into
the other tests.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from baselines import omnisafe_runner
from baselines.omnisafe_actions import categorical_to_discrete
from baselines.omnisafe_cmdp import (
    DEFAULT_COST_LIMIT,
    PAPER_COLLISION_COST,
    PAPER_COST_LIMIT,
    ConstrainedEnv,
    matched_reward_and_cost,
    paper_reward_and_cost,
    reward_and_cost,
)
from baselines.omnisafe_runner import make_run_spec, omnisafe_custom_cfgs, run_omnisafe

ROOT = Path(__file__).resolve().parents[1]
DOWN, LEFT, STAY = 2, 1, 4  # GridWorld moves, as in tests/test_omnisafe_baselines.py


def run_python(script: str, timeout: int = 120) -> dict:
    """Run ``script`` in a fresh interpreter at the repository root; it prints one JSON line last."""
    completed = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout,
                               cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert completed.returncode == 0, completed.stderr[-4000:]
    return json.loads(completed.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------- the actor
ACTOR_PROBE = """
import json, torch
from gymnasium import spaces
from baselines import omnisafe_categorical as oc
from torch.distributions import Categorical

torch.manual_seed(0)
obs_space, act_space = spaces.Box(-1.0, 1.0, (3,)), spaces.Discrete(4)
builder = oc.CategoricalActorBuilder(obs_space, act_space, hidden_sizes=[8], activation='tanh')
actor = builder.build_actor('discrete')
obs = torch.randn(6, 3)
act = torch.tensor([[0.0], [1.0], [2.0], [3.0], [1.0], [2.0]])  # as OmniSafe's buffer holds them
with torch.no_grad():
    logits = actor.logits(obs)
    dist = actor(obs)
    logp = actor.log_prob(act)
    deterministic = actor.predict(obs, deterministic=True)
    sample = actor.predict(obs)
    single = actor.predict(obs[0], deterministic=True)
    other = Categorical(logits=torch.randn(6, 1, 4))
    kl = torch.distributions.kl.kl_divergence(dist, other)
try:
    builder.build_actor('gaussian_learning')
    gaussian_refused = False
except ValueError:
    gaussian_refused = True
print(json.dumps({
    "is_categorical": isinstance(dist, Categorical), "batch_shape": list(dist.batch_shape),
    "logits": logits.tolist(), "act": act.tolist(), "logp": logp.tolist(),
    "entropy": dist.entropy().tolist(), "deterministic": deterministic.tolist(),
    "sample_shape": list(sample.shape), "sample_in_range": bool(((sample >= 0) & (sample < 4)).all()),
    "single_shape": list(single.shape), "std": actor.std,
    "kl_p3o": kl.sum(-1, keepdim=True).mean().item(), "kl_per_sample": kl.squeeze(-1).tolist(),
    "index_space": [list(actor._act_space.shape), int(actor._act_space.high[0]), actor.num_actions],
    "gaussian_refused": gaussian_refused,
}))
"""


@pytest.fixture(scope="module")
def probe():
    return run_python(ACTOR_PROBE)


def test_actor_log_probs_and_entropy_are_those_of_a_categorical_of_its_logits(probe):
    reference = torch.distributions.Categorical(logits=torch.tensor(probe["logits"]))
    act = torch.tensor(probe["act"]).squeeze(-1)
    assert probe["is_categorical"] and probe["batch_shape"] == [6, 1]
    assert torch.allclose(torch.tensor(probe["logp"]), reference.log_prob(act), atol=1e-6)
    assert torch.allclose(torch.tensor(probe["entropy"]).squeeze(-1), reference.entropy(), atol=1e-6)
    assert probe["index_space"] == [[1], 3, 4]  # the buffers' (size, 1) action layout


def test_deterministic_predict_is_the_argmax_and_samples_have_the_action_shape(probe):
    argmax = torch.tensor(probe["logits"]).argmax(dim=-1)
    assert torch.equal(torch.tensor(probe["deterministic"]).squeeze(-1), argmax)
    assert probe["sample_shape"] == [6, 1] and probe["sample_in_range"]
    assert probe["single_shape"] == [1]  # one unbatched observation (the evaluation loop)
    assert math.isnan(probe["std"])
    assert probe["gaussian_refused"]


def test_kl_reduction_of_p3o_is_the_batch_mean(probe):
    # PolicyGradient._update reduces kl_divergence(...).sum(-1, keepdim=True).mean().
    assert probe["kl_p3o"] == pytest.approx(float(np.mean(probe["kl_per_sample"])), rel=1e-6)


# ----------------------------------------------------------------------------- reward and cost
@pytest.mark.parametrize(
    "phi, w, paper, matched",
    [
        ([1.0, 0.0], [-1000.0, 1.0], (-1000.0, 1000.0), (0.0, 1.0)),  # GridWorld collision
        ([0.0, 1.0], [-1000.0, 1.0], (1.0, 0.0), (1.0, 0.0)),  # GridWorld goal
        ([0.0, 0.0], [-1000.0, 1.0], (0.0, 0.0), (0.0, 0.0)),
        ([1.0, 0.5, 0.25], [-1000.0, 1.0, 1.0], (-999.25, 1000.0), (0.75, 1.0)),  # collision + rest
        ([0.0, 0.5, 1.0], [-1000.0, 1.0, 1.0], (1.5, 0.0), (1.5, 0.0)),
        ([1.0, 0.004], [-1e6, 1.0], (-1e6 + 0.004, 1000.0), (0.004, 1.0)),  # Merge: the cost stays 1000
    ],
)
def test_reward_and_cost_of_each_preset(phi, w, paper, matched):
    assert paper_reward_and_cost(phi, w) == pytest.approx(paper)
    assert reward_and_cost(phi, w, "paper") == pytest.approx(paper)
    assert matched_reward_and_cost(phi, w) == pytest.approx(matched)
    assert reward_and_cost(phi, w) == reward_and_cost(phi, w, "matched") == pytest.approx(matched)


def test_bad_features_or_preset_raise():
    with pytest.raises(ValueError):
        paper_reward_and_cost([1.0, 0.0], [-1000.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="'matched', 'paper'"):
        reward_and_cost([1.0, 0.0], [-1000.0, 1.0], "nope")


@pytest.mark.parametrize("action, expected", [(3, 3), (np.int64(0), 0), (np.array([4]), 4),
                                              (torch.tensor([2]), 2), (np.array([[1.0]], np.float32), 1)])
def test_categorical_actions_are_read_as_indices(action, expected):
    assert categorical_to_discrete(action, 5) == expected


@pytest.mark.parametrize("action", [5, -1, 1.5, float("nan"), np.array([0, 1]), True, "2"])
def test_bad_categorical_actions_raise(action):
    with pytest.raises(ValueError):
        categorical_to_discrete(action, 5)


@pytest.fixture
def paper_grid():
    env = ConstrainedEnv("gridworld", preset="paper")
    yield env
    env.close()


def test_paper_gridworld_has_the_discrete_action_and_charges_1000_per_collision(paper_grid):
    assert paper_grid.action_space == gym.spaces.Discrete(5)
    paper_grid.reset(options={"map_index": 0, "start_cell": (9, 7)})
    _, reward, cost, terminated, _, info = paper_grid.step(np.array([DOWN]))  # off the grid
    assert (reward, cost, terminated) == (-1000.0, PAPER_COLLISION_COST, True) and info["is_collision"]
    paper_grid.reset(options={"map_index": 0, "start_cell": (7, 3)})
    assert paper_grid.step(STAY)[1:3] == (0.0, 0.0)
    _, reward, cost, terminated, _, info = paper_grid.step(LEFT)  # onto the goal
    assert (reward, cost, terminated) == (1.0, 0.0, True) and info["is_success"]
    assert [o.return_w_t for o in paper_grid.pop_finished_episodes()] == [-1000.0, 1.0]


# ----------------------------------------------------------------------------- run settings
def test_paper_preset_run_settings(tmp_path):
    spec = make_run_spec("cpo", "gridworld", 1000, 1, str(tmp_path), preset="paper")
    assert (spec.preset, spec.steps_per_epoch, spec.cost_limit) == ("paper", 500, PAPER_COST_LIMIT)
    assert spec.epochs == 40  # >= 25 episodes (500 // 20) finish per epoch
    cfgs = omnisafe_custom_cfgs(spec)
    assert cfgs["model_cfgs"] == {"actor_type": "discrete"}  # OmniSafe's YAML model settings otherwise
    assert cfgs["algo_cfgs"] == {"steps_per_epoch": 500, "cost_limit": 25.0}
    assert cfgs["train_cfgs"]["total_steps"] == 500 * 40
    assert make_run_spec("p3o", "gridworld", 10, 0, str(tmp_path), preset="paper", cost_limit=5).cost_limit == 5.0
    small = make_run_spec("p3o", "gridworld", 10, 0, str(tmp_path), preset="paper",
                          custom_cfgs={"algo_cfgs": {"steps_per_epoch": 40}})
    assert (small.steps_per_epoch, small.epochs) == (40, 5)
    matched = make_run_spec("cpo", "gridworld", 1000, 1, str(tmp_path))
    assert (matched.preset, matched.steps_per_epoch, matched.cost_limit) == ("matched", 400, DEFAULT_COST_LIMIT)
    assert make_run_spec("cpo", "gridworld", 10, 1, str(tmp_path), cost_limit=0.1).cost_limit == 0.1


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"preset": "nope"}, "unknown preset 'nope'; choose one of: 'matched', 'paper'"),
        ({"preset": None}, "unknown preset"),
        ({"preset": "paper", "episodes_per_epoch": 5}, "steps_per_epoch=500"),
        ({"preset": "paper", "custom_cfgs": {"algo_cfgs": {"steps_per_epoch": 10}}}, "at least the env's time limit"),
    ],
)
def test_bad_presets_raise_before_any_process_starts(kwargs, match, tmp_path, monkeypatch):
    monkeypatch.setattr(omnisafe_runner.mp, "get_context", lambda *a: pytest.fail("a worker process was started"))
    with pytest.raises(ValueError, match=match):
        make_run_spec("cpo", "gridworld", 10, 0, str(tmp_path), **kwargs)
    with pytest.raises(ValueError, match=match):
        run_omnisafe("cpo", "gridworld", 10, 0, str(tmp_path), **kwargs)


# ----------------------------------------------------------------------------- real OmniSafe updates
CHAIN_PROBE = """
import json, torch
from typing import ClassVar
from gymnasium import spaces
from baselines import omnisafe_categorical as oc
from omnisafe.envs.core import CMDP, env_register
import omnisafe

class Chain(CMDP):
    # States 0..3; action 0 left, 1 right. Left from 0 collides (cost 1), right from 3 is the goal.
    _support_envs: ClassVar[list[str]] = ['TestChain-v0']
    need_auto_reset_wrapper, need_time_limit_wrapper, _num_envs = True, False, 1

    def __init__(self, env_id, num_envs=1, device='cpu', **kwargs):
        super().__init__(env_id)
        self._action_space, self._observation_space = spaces.Discrete(2), spaces.Box(0.0, 1.0, (4,))
        self._metadata, self._state, self._t, self.actions = {}, 0, 0, []

    def _obs(self):
        return torch.nn.functional.one_hot(torch.tensor(self._state), 4).float()

    def step(self, action):
        a = int(action.item())
        self.actions.append(a)
        self._t += 1
        collision, goal = a == 0 and self._state == 0, a == 1 and self._state == 3
        self._state = min(max(self._state + (1 if a else -1), 0), 3)
        as_t = lambda x: torch.as_tensor(x, dtype=torch.float32)
        return (self._obs(), as_t(float(goal)), as_t(float(collision)), torch.as_tensor(collision or goal),
                torch.as_tensor(self._t >= 8 and not (collision or goal)), {})

    def reset(self, seed=None, options=None):
        self._state, self._t = 1, 0
        return self._obs(), {}

    def set_seed(self, seed):
        pass

    def render(self):
        return None

    def close(self):
        pass

env_register(Chain)
oc.install()
out = {}
for algo in ('CPO', 'P3O'):
    agent = omnisafe.Agent(algo, 'TestChain-v0', custom_cfgs={
        'seed': 0, 'train_cfgs': {'total_steps': 128, 'torch_threads': 1},
        'algo_cfgs': {'steps_per_epoch': 64, 'update_iters': 2, 'cost_limit': 0.1},
        'model_cfgs': {'actor_type': 'discrete', 'actor': {'hidden_sizes': [8]}, 'critic': {'hidden_sizes': [8]}},
        'logger_cfgs': {'log_dir': LOG_DIR, 'use_tensorboard': False}})
    algo_ = agent.agent
    oc.register_log_keys(algo_)
    actor = algo_._actor_critic.actor
    before = [p.detach().clone() for p in actor.parameters()]
    agent.learn()
    out[algo] = {
        'actor': type(actor).__name__, 'agent_space': repr(algo_._env.action_space),
        'buffer_act_shape': list(algo_._buf.buffers[0].data['act'].shape),
        'changed': any(not torch.equal(b, p) for b, p in zip(before, actor.parameters())),
        'finite': all(bool(torch.isfinite(p).all()) for p in actor.parameters()),
        'actions': sorted(set(algo_._env._env.actions)),
        'epcost': float(algo_.logger.get_stats('Metrics/EpCost')[0]),
    }
print(json.dumps(out))
"""


@pytest.mark.integration
@pytest.mark.single_core
def test_real_cpo_and_p3o_updates_change_the_categorical_actor_on_a_discrete_chain(tmp_path):
    out = run_python(CHAIN_PROBE.replace("LOG_DIR", repr(str(tmp_path))), timeout=180)
    for algo in ("CPO", "P3O"):
        result = out[algo]
        assert result["actor"] == "CategoricalActor" and result["agent_space"] == "CategoricalIndexSpace(2)", algo
        assert result["buffer_act_shape"] == [64, 1], algo
        assert result["changed"] and result["finite"], algo
        assert result["actions"] == [0, 1], algo  # both indices reached the env, unscaled
        assert 0.0 <= result["epcost"] <= 1.0, algo


@pytest.mark.integration
@pytest.mark.single_core
def test_real_paper_preset_run_on_gridworld(tmp_path):
    records = run_omnisafe("cpo", "gridworld", 60, 0, str(tmp_path), preset="paper", eval_interval=30,
                           eval_episodes=5, custom_cfgs={"algo_cfgs": {"steps_per_epoch": 100}})
    assert len(records) >= 2 and records[-1]["episodes_total"] >= 60 > records[-2]["episodes_total"]
    for index, record in enumerate(records, start=1):
        assert record["env_steps_total"] == 100 * index and record["episodes_this_epoch"] >= 5
        assert 0.0 <= record["collision_rate"] <= 1.0 and record["eval/num_episodes"] == 5
        assert 0.0 <= record["omnisafe/EpCost"] <= PAPER_COLLISION_COST  # 1000 per collision
        assert -1000.0 <= record["omnisafe/EpRet"] <= 1.0  # the full w_T return
    log_dir = Path(records[-1]["omnisafe/log_dir"])
    header = (log_dir / "progress.csv").read_text().splitlines()[0].split(",")
    assert "Train/PolicyStd" in header
    saved = sorted((log_dir / "torch_save").glob("epoch-*.pt"), key=lambda p: int(p.stem.split("-")[1]))
    first, last = (torch.load(path, weights_only=False)["pi"] for path in (saved[0], saved[-1]))
    assert set(first) == {"logits.0.weight", "logits.0.bias", "logits.2.weight", "logits.2.bias",
                          "logits.4.weight", "logits.4.bias"}  # YAML's MLP 64-64, 5 logits
    assert first["logits.4.weight"].shape == (5, 64)
    assert any(not torch.equal(first[key], last[key]) for key in first)
