"""Throughput of PrefVeC on GridWorld against RLlib's DQN and against a plain PyTorch loop.

Prints, from one run on this machine:
- env steps/s and gradient updates/s of PrefVeC (FastRL, one task) and of RLlib DQN with the same
  batch (128), the same replay ratio (one update per env step), 0 env runners, after learning starts;
  PrefVeC both with its columnar replay sampler and with RLlib's episode path;
- updates/s of a plain PyTorch loop doing the same SF update on the same network (the limit);
- GPI forward time for K = 1, 2, 4, 8 heads;
- ``next_preference`` time on 50,000 states.

    .venv/bin/python benchmarks/throughput.py [--seconds 60]

Targets (issue 3): PrefVeC >= 0.9x DQN throughput; 8-head GPI <= 2x one head; next_preference on
50,000 states <= 0.5 s.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch

from rllib_prefvec.curriculum import next_preference
from rllib_prefvec.algorithm.prefvec_loss import successor_features_td_loss
from rllib_prefvec.algorithm.successor_features_module import SuccessorFeaturesTorchModule

BATCH = 128
OBS, ACTIONS, FEATURES = 300, 5, 2


def rllib_throughput(algo_name: str, seconds: float) -> dict[str, float]:
    """Env steps/s and updates/s of one RLlib algorithm, measured after learning has started."""
    import ray

    from baselines.rllib_baselines import dqn_config
    from rllib_prefvec import PrefVeCConfig
    from rllib_prefvec.envs.tune_registration import register_tune_env
    from rllib_prefvec.harness.training import TrialSettings
    from rllib_prefvec.harness.registry import ENVS

    ray.init(num_cpus=2, include_dashboard=False, ignore_reinit_error=True)
    env_id = register_tune_env("prefvec/GridWorld-v0")
    if algo_name == "dqn":
        config = dqn_config(TrialSettings(env=ENVS["gridworld"], episodes=1)).environment(env_id)
    else:
        config = (
            PrefVeCConfig()
            .environment(env_id)
            .curriculum(mode="none", budget_episodes=10**9)
            .training(updates_per_env_step=1.0)  # DQN's replay ratio instead of 10 per episode
        )
        if algo_name == "prefvec_episode_path":  # RLlib's own buffer: one episode per transition
            config.training(replay_buffer_config={**config.replay_buffer_config, "type": "PrioritizedEpisodeReplayBuffer"})
    config = config.env_runners(num_env_runners=0).debugging(seed=0)
    algo = config.build_algo()
    try:
        while algo.local_replay_buffer.get_num_timesteps() < 2 * 1280:
            algo.train()
        first = algo.train()
        started, start_result = time.monotonic(), first
        while time.monotonic() - started < seconds:
            last = algo.train()
        elapsed = time.monotonic() - started
    finally:
        algo.stop()
        ray.shutdown()
    steps = last["env_runners"]["num_env_steps_sampled_lifetime"] - start_result["env_runners"]["num_env_steps_sampled_lifetime"]
    trained_key = "num_module_steps_trained_lifetime"
    module = "default_policy"
    trained = last["learners"][module][trained_key] - start_result["learners"][module][trained_key]
    return {"env_steps_per_s": steps / elapsed, "updates_per_s": trained / BATCH / elapsed}


def plain_loop_updates_per_s(seconds: float) -> float:
    """The same SF update on the same network in a plain PyTorch loop, data already in tensors."""
    module = make_module(num_tasks=6)
    optimizer = torch.optim.Adam(module.psi_net.parameters(), lr=1e-3)
    obs, next_obs = torch.rand(BATCH, OBS), torch.rand(BATCH, OBS)
    actions, phi = torch.randint(ACTIONS, (BATCH,)), torch.rand(BATCH, FEATURES)
    terminated, weights, w = torch.zeros(BATCH, dtype=torch.bool), torch.ones(BATCH), torch.tensor([-1000.0, 1.0])
    updates, started = 0, time.monotonic()
    while time.monotonic() - started < seconds:
        psi = module._psi_from(module.psi_net, obs, 0)
        with torch.no_grad():
            psi_next = module._psi_from(module._target_psi_net, next_obs, 0)
        loss, _ = successor_features_td_loss(psi, actions, phi, psi_next, terminated, w, 0.99, weights)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        updates += 1
    return updates / (time.monotonic() - started)


def make_module(num_tasks: int) -> SuccessorFeaturesTorchModule:
    module = SuccessorFeaturesTorchModule(
        observation_space=gym.spaces.Box(0.0, 1.0, (OBS,), np.float32),
        action_space=gym.spaces.Discrete(ACTIONS),
        model_config={"num_tasks": num_tasks, "target_preference": [-1000.0, 1.0],
                      "initial_preferences": [[0.0, 1.0]], "hiddens": [64, 32], "output_activation": "sigmoid"},
    )
    module.make_target_networks()
    return module


def gpi_forward_ms(num_tasks: int, batch: int = 32, repeats: int = 2000) -> float:
    """Mean time of one GPI forward over all ``num_tasks`` heads, batch of ``batch`` observations."""
    module = make_module(num_tasks)
    module.active_task.fill_(num_tasks - 1)
    obs = torch.rand(batch, OBS)
    with torch.no_grad():
        for _ in range(50):
            module.gpi_actions(obs)
        started = time.perf_counter()
        for _ in range(repeats):
            module.gpi_actions(obs)
    return (time.perf_counter() - started) / repeats * 1e3


def next_preference_s(num_states: int = 50_000) -> float:
    rng = np.random.default_rng(0)
    psi = rng.random((num_states, ACTIONS, FEATURES))
    started = time.perf_counter()
    next_preference(psi, np.array([0.0, 1.0]), np.array([-1000.0, 1.0]), rho=0.1)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measuring time per algorithm")
    args = parser.parse_args()
    torch.set_num_threads(1)

    plain = plain_loop_updates_per_s(min(args.seconds, 20.0))
    print(f"plain PyTorch SF update loop: {plain:.0f} updates/s (batch {BATCH})")
    for batch in (1, 32):  # 1: an env runner acting; 32: a batch of states
        times = {k: gpi_forward_ms(k, batch=batch) for k in (1, 2, 4, 8)}
        print(f"GPI forward, batch {batch}: " + ", ".join(f"K={k} {ms:.3f} ms" for k, ms in times.items())
              + f" (K=8 / K=1 = {times[8] / times[1]:.2f}x)")
    print(f"next_preference on 50,000 states: {next_preference_s():.3f} s")
    for name in ("prefvec", "prefvec_episode_path", "dqn"):
        numbers = rllib_throughput(name, args.seconds)
        print(f"RLlib {name}: {numbers['env_steps_per_s']:.1f} env steps/s, {numbers['updates_per_s']:.1f} updates/s "
              f"({numbers['updates_per_s'] / plain:.1%} of the plain loop)", flush=True)


if __name__ == "__main__":
    main()
