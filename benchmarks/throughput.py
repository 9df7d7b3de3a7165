"""Throughput of PrefVeC on GridWorld against a plain PyTorch loop and RLlib's DQN, in one run.

Every number below comes from this one process, so the ratios hold even on a machine whose speed
changes from day to day. All RLlib columns run on GridWorld with 0 env runners, batch 128 and the
same replay ratio: the paper's 10 updates per 20-step episode, i.e. ``REPLAY_RATIO`` = 0.5
gradient updates per sampled env step (``baselines.rllib_baselines.paper_updates_per_env_step``).
Each is measured after learning has started.

- the plain loop (the limit): PrefVeC's default SF update (one MLP per feature, squared TD error
  summed over the batch, AMSGrad with torch's fused kernel, gradients clamped to [-1, 1]) on one
  task's networks, as a loop with separate networks per task pays it, on tensors already in
  memory; and ε-greedy GridWorld steps with a batch-1 forward. The same loop with torch's default
  per-tensor Adam (what the published code runs) is printed too;
- PrefVeC (6 heads, the first active, as in a real run) with its columnar prioritized sampler, and
  with RLlib's episode path (``PrioritizedEpisodeReplayBuffer`` + the learner connector);
- PrefVeC and the plain loop taking turns in the same process (``train()`` call by call), for
  ratios that the machine's drift over minutes cannot move: at ``REPLAY_RATIO``, and at one update
  per env step;
- RLlib DQN with the baseline's settings (``baselines/rllib_baselines.py``);
- GPI forward time for K = 1, 2, 4, 8 heads, for both ψ networks; the published dynamic rule on 50,000 states.

``--end-to-end EPISODES`` also times a real ``prefvec train``-style GridWorld PrefVeC_D run (the
paper's settings, evaluation included) and says what share of its wall time a plain loop would
need for the same env steps and updates.

    .venv/bin/python benchmarks/throughput.py [--seconds 60] [--end-to-end 5000] [--storage DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import tempfile
import time

import gymnasium as gym
import numpy as np
import torch

from baselines.rllib_baselines import paper_updates_per_env_step
from rllib_prefvec.algorithm.prefvec_loss import successor_features_td_loss
from rllib_prefvec.algorithm.successor_features_module import SuccessorFeaturesTorchModule
from rllib_prefvec.curriculum import next_preference_published
from rllib_prefvec.harness.registry import ENVS

GRIDWORLD = ENVS["gridworld"]
BATCH = 128
REPLAY_RATIO = paper_updates_per_env_step(GRIDWORLD.max_episode_steps)
W_TARGET = [-1000.0, 1.0]


def make_module(num_tasks: int, network: str = "per_feature") -> SuccessorFeaturesTorchModule:
    """PrefVeC's ψ module for GridWorld; default network: one MLP per task and feature."""
    env = gym.make(GRIDWORLD.gym_id)
    module = SuccessorFeaturesTorchModule(
        observation_space=env.observation_space,
        action_space=env.action_space,
        model_config={"num_tasks": num_tasks, "target_preference": W_TARGET, "initial_preferences": [[0.0, 1.0]],
                      "hiddens": [64, 32], "output_activation": "sigmoid", "network": network},
    )
    module.make_target_networks()
    return module


def plain_update(fused: bool = True):
    """One call of the returned function: PrefVeC's default SF update in a plain PyTorch loop.

    One task's networks only, with torch's Adam over them: what a loop with separate networks per
    task (the published code) pays per update, whatever the number of tasks; the data already in
    tensors. ``fused``: torch's fused Adam kernel, as PrefVeC's default (``adam_fused``); False:
    torch's default per-tensor Adam, as the published code runs it.
    """
    module = make_module(num_tasks=1)
    optimizer = torch.optim.Adam(module.psi_net.parameters(), lr=1e-3, amsgrad=True, fused=fused)
    obs_dim = module.observation_space.shape[0]
    obs, next_obs = torch.rand(BATCH, obs_dim), torch.rand(BATCH, obs_dim)
    actions, phi = torch.randint(module.action_space.n, (BATCH,)), torch.rand(BATCH, len(W_TARGET))
    terminated, weights, w = torch.zeros(BATCH, dtype=torch.bool), torch.ones(BATCH), torch.tensor(W_TARGET)

    def update() -> None:
        psi = module._psi_from(module.psi_net, obs, 0)
        with torch.no_grad():
            psi_next = module._psi_from(module._target_psi_net, next_obs, 0)
        loss, _ = successor_features_td_loss(psi, actions, phi, psi_next, terminated, w, 0.99, weights,
                                             td_loss="squared", reduction="sum")
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_value_(module.psi_net.parameters(), 1.0)
        optimizer.step()

    return update


def plain_env_step(epsilon: float = 0.1):
    """One call of the returned function: an ε-greedy GridWorld step with a batch-1 forward, resets included."""
    module, env = make_module(num_tasks=1), gym.make(GRIDWORLD.gym_id)
    rng = np.random.default_rng(0)
    obs = env.reset(seed=0)[0]

    @torch.no_grad()
    def step() -> None:
        nonlocal obs
        if rng.random() < epsilon:
            action = int(rng.integers(module.action_space.n))
        else:
            action = int(module.gpi_actions(torch.as_tensor(obs)[None])[0])
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs = env.reset()[0]

    return step


def calls_per_s(call, seconds: float) -> tuple[int, float]:
    """Call ``call`` repeatedly for ``seconds``; returns (calls, elapsed seconds)."""
    calls, started = 0, time.monotonic()
    while time.monotonic() - started < seconds:
        call()
        calls += 1
    return calls, time.monotonic() - started


def plain_loop_updates_per_s(seconds: float, fused: bool = True) -> float:
    """Updates/s of :func:`plain_update` over ``seconds``."""
    calls, elapsed = calls_per_s(plain_update(fused), seconds)
    return calls / elapsed


def plain_loop_env_steps_per_s(seconds: float, epsilon: float = 0.1) -> float:
    """Env steps/s of :func:`plain_env_step` over ``seconds``."""
    calls, elapsed = calls_per_s(plain_env_step(epsilon), seconds)
    return calls / elapsed


def prefvec_config(updates_per_env_step: float = REPLAY_RATIO):
    """The PrefVeC column's config: GridWorld, the paper's 6 heads, 0 env runners, seed 0.

    Args:
        updates_per_env_step: the replay ratio; default ``REPLAY_RATIO``, the paper's.
    """
    from rllib_prefvec import PrefVeCConfig
    from rllib_prefvec.envs.tune_registration import register_tune_env

    return (
        PrefVeCConfig()
        .environment(register_tune_env(GRIDWORLD.gym_id))
        # The paper's 6 heads, as in a real run; with this budget no switch comes.
        .curriculum(mode="dynamic", max_tasks=6, budget_episodes=10**9)
        .training(updates_per_env_step=updates_per_env_step)
        .env_runners(num_env_runners=0)
        .debugging(seed=0)
    )


def train_until_learning(algo) -> None:
    """Train until the replay buffer holds twice the learning start (1,280 transitions), so updates run."""
    while algo.local_replay_buffer.get_num_timesteps() < 2 * 1280:
        algo.train()


def sampled_and_trained(earlier: dict, later: dict) -> tuple[float, float]:
    """Env steps sampled and gradient updates made between two ``train()`` results."""
    steps = later["env_runners"]["num_env_steps_sampled_lifetime"] - earlier["env_runners"]["num_env_steps_sampled_lifetime"]
    trained_key, module = "num_module_steps_trained_lifetime", "default_policy"
    trained = later["learners"][module][trained_key] - earlier["learners"][module][trained_key]
    return steps, trained / BATCH


def rllib_throughput(algo_name: str, seconds: float) -> dict[str, float]:
    """Env steps/s and updates/s of one RLlib algorithm at ``REPLAY_RATIO``, after learning starts."""
    import ray

    from baselines.rllib_baselines import dqn_config
    from rllib_prefvec.envs.tune_registration import register_tune_env
    from rllib_prefvec.harness.training import TrialSettings

    ray.init(num_cpus=2, include_dashboard=False, ignore_reinit_error=True)
    if algo_name == "dqn":  # its own config already does REPLAY_RATIO (its training_intensity)
        config = dqn_config(TrialSettings(env=GRIDWORLD, episodes=1)).environment(register_tune_env(GRIDWORLD.gym_id))
        config = config.env_runners(num_env_runners=0).debugging(seed=0)
    else:
        config = prefvec_config()
        if algo_name == "prefvec_episode_path":  # RLlib's own buffer: one episode per transition
            config.training(replay_buffer_config={**config.replay_buffer_config, "type": "PrioritizedEpisodeReplayBuffer"})
    algo = config.build_algo()
    try:
        train_until_learning(algo)
        start_result = algo.train()
        started = time.monotonic()
        while time.monotonic() - started < seconds:
            last = algo.train()
        elapsed = time.monotonic() - started
    finally:
        algo.stop()
        ray.shutdown()
    steps, updates = sampled_and_trained(start_result, last)
    return {"env_steps_per_s": steps / elapsed, "updates_per_s": updates / elapsed}


def prefvec_alternating_with_plain_loop(seconds: float, updates_per_env_step: float = REPLAY_RATIO) -> dict[str, float]:
    """PrefVeC's ``train()`` calls and the plain loop's updates and env steps, taking turns in one process.

    This machine's speed drifts by tens of percent within minutes, so columns measured one after
    the other can differ by that much for no reason of their own. Here each ``train()`` call (~0.5 s)
    is followed by 0.5 s of plain updates and 0.25 s of plain env steps, and each is timed, so
    any drift affects all three alike. Returns updates/s and env steps/s of each.

    Args:
        seconds: how long to take turns.
        updates_per_env_step: PrefVeC's replay ratio.
    """
    import ray

    ray.init(num_cpus=2, include_dashboard=False, ignore_reinit_error=True)
    algo = prefvec_config(updates_per_env_step).build_algo()
    update, step = plain_update(), plain_env_step()
    counts = {"prefvec_env_steps": 0.0, "prefvec_updates": 0.0, "plain_updates": 0, "plain_env_steps": 0}
    times = {"prefvec": 0.0, "plain_updates": 0.0, "plain_env_steps": 0.0}
    try:
        train_until_learning(algo)
        last = algo.train()
        started = time.monotonic()
        while time.monotonic() - started < seconds:
            began = time.perf_counter()
            result = algo.train()
            times["prefvec"] += time.perf_counter() - began
            steps, updates = sampled_and_trained(last, result)
            counts["prefvec_env_steps"] += steps
            counts["prefvec_updates"] += updates
            last = result
            for name, call, block in (("plain_updates", update, 0.5), ("plain_env_steps", step, 0.25)):
                calls, elapsed = calls_per_s(call, block)
                counts[name] += calls
                times[name] += elapsed
    finally:
        algo.stop()
        ray.shutdown()
    return {name: count / times[name if name.startswith("plain") else "prefvec"] for name, count in counts.items()}


def end_to_end(episodes: int, plain_update_s: float, plain_step_s: float, storage: str | None = None,
               plain_update_unfused_s: float | None = None) -> tuple[int, float, float]:
    """A real PrefVeC_D GridWorld run of ``episodes`` (paper settings), against the plain loop's cost.

    Returns the run's env steps, updates and wall-clock seconds.

    The trial's results stay in ``storage`` when given (its ``progress.csv`` holds every evaluation
    round and the curriculum, to compare with another version's run of the same seed).
    """
    from rllib_prefvec.harness.training import run_training

    with (contextlib.nullcontext(storage) if storage else tempfile.TemporaryDirectory()) as storage:
        started = time.monotonic()
        outcome = run_training(env="gridworld", algo="prefvec_d", episodes=episodes, seed=0, storage=storage,
                               progress_interval_s=10**9)
        wall = time.monotonic() - started
    if outcome.error is not None:
        raise SystemExit(f"the end-to-end run failed: {outcome.error}")
    result = outcome.last_result
    steps = result["env_steps_total"]
    # No "learners" entry before the first update (a budget too short to fill the warm-up).
    trained = result.get("learners", {}).get("default_policy", {}).get("num_module_steps_trained_lifetime", 0)
    updates = trained / BATCH
    plain = steps * plain_step_s + updates * plain_update_s
    print(f"end to end, PrefVeC_D, {result['episodes_total']} episodes: {wall:.0f} s wall "
          f"({result['episodes_total'] / wall:.2f} episodes/s), {steps} env steps, {updates:.0f} updates; "
          f"a plain loop needs {plain:.0f} s for those = {plain / wall:.0%} of the wall time")
    if plain_update_unfused_s is not None:
        unfused = steps * plain_step_s + updates * plain_update_unfused_s
        print(f"  with torch's default per-tensor Adam in the plain loop: {unfused:.0f} s = {unfused / wall:.0%}")
    return steps, updates, wall


def gpi_forward_ms(head_counts: tuple[int, ...] = (1, 2, 4, 8), batch: int = 32, repeats: int = 400,
                   blocks: int = 9, network: str = "per_feature") -> dict[int, float]:
    """Time of one GPI forward over all K heads, batch of ``batch`` observations, for each K.

    The best of ``blocks`` means over ``repeats`` calls per K, as ``timeit`` does (a forward takes
    ~0.1 ms, so one mean is easily moved by whatever else the machine is doing), with the K values
    taking turns block by block so that a slow spell of the machine falls on all of them.
    """
    modules = {}
    for k in head_counts:
        modules[k] = make_module(k, network)
        modules[k].active_task.fill_(k - 1)
    obs = gridworld_observations(batch)
    means = {k: [] for k in head_counts}
    with torch.no_grad():
        for _ in range(blocks):
            for k, module in modules.items():
                for _ in range(50):  # warm this K's weights in the cache, as repeated acting does
                    module.gpi_actions(obs)
                started = time.perf_counter()
                for _ in range(repeats):
                    module.gpi_actions(obs)
                means[k].append((time.perf_counter() - started) / repeats * 1e3)
    return {k: min(values) for k, values in means.items()}


def gridworld_observations(count: int, seed: int = 0) -> torch.Tensor:
    """``count`` GridWorld observations along a random walk (resets included), shape (count, 300)."""
    env, rng = gym.make(GRIDWORLD.gym_id), np.random.default_rng(seed)
    observations = [env.reset(seed=seed)[0]]
    while len(observations) < count:
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        observations.append(env.reset()[0] if terminated or truncated else obs)
    return torch.as_tensor(np.stack(observations))


def dynamic_rule_s(num_states: int = 50_000) -> float:
    """The published dynamic rule (the default) on ``num_states`` states of GridWorld's shape."""
    psi = np.random.default_rng(0).random((num_states, 5, len(W_TARGET)))
    started = time.perf_counter()
    next_preference_published(psi, np.array([0.0, 1.0]), np.array(W_TARGET), rho=0.1)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measuring time per algorithm")
    parser.add_argument("--end-to-end", type=int, default=0, metavar="EPISODES",
                        help="also time a PrefVeC_D GridWorld run of this many episodes (0: skip)")
    parser.add_argument("--storage", default=None, metavar="DIR",
                        help="keep the end-to-end run's trial folder here (default: a temporary folder)")
    args = parser.parse_args()
    torch.set_num_threads(1)

    updates = plain_loop_updates_per_s(min(args.seconds, 20.0))
    updates_unfused = plain_loop_updates_per_s(min(args.seconds, 20.0), fused=False)
    steps = plain_loop_env_steps_per_s(min(args.seconds, 20.0))
    print(f"replay ratio of every RLlib column: {REPLAY_RATIO} updates per env step, batch {BATCH}, 0 env runners")
    plain_at_ratio = 1 / (1 / steps + REPLAY_RATIO / updates)  # env steps/s, each with its updates
    print(f"plain loop (fused Adam, PrefVeC's default): {updates:.0f} updates/s, {steps:.0f} ε-greedy env steps/s; "
          f"at the replay ratio {plain_at_ratio:.0f} env steps/s")
    print(f"plain loop with torch's default per-tensor Adam (the published code's): {updates_unfused:.0f} updates/s")
    for network in ("per_feature", "shared"):  # K·d stacked MLPs, or K with A·d outputs
        for batch in (1, 32):  # 1: an env runner acting; 32: a batch of states
            times = gpi_forward_ms(batch=batch, network=network)
            print(f"GPI forward, {network} network, batch {batch}: "
                  + ", ".join(f"K={k} {ms:.3f} ms" for k, ms in times.items())
                  + f" (K=8 / K=1 = {times[8] / times[1]:.2f}x)")
    print(f"published dynamic rule on 50,000 states: {dynamic_rule_s():.3f} s")
    # The paper's ratio, and one update per env step (the ratio of the first measurements in docs/performance.md,
    # where fewer env steps per update leave the update a larger share of the time).
    for ratio, seconds in ((REPLAY_RATIO, 2 * args.seconds), (1.0, args.seconds)):
        turns = prefvec_alternating_with_plain_loop(seconds, ratio)
        turns_at_ratio = 1 / (1 / turns["plain_env_steps"] + ratio / turns["plain_updates"])
        print(f"PrefVeC ({ratio} updates per env step) and the plain loop taking turns for {seconds:.0f} s: PrefVeC "
              f"{turns['prefvec_updates']:.1f} updates/s, {turns['prefvec_env_steps']:.1f} env steps/s; plain loop "
              f"{turns['plain_updates']:.0f} updates/s, {turns['plain_env_steps']:.0f} env steps/s "
              f"({turns_at_ratio:.0f} env steps/s at this ratio) -> PrefVeC at "
              f"{turns['prefvec_updates'] / turns['plain_updates']:.1%} of the plain loop's updates/s, "
              f"{turns['prefvec_env_steps'] / turns_at_ratio:.1%} of its env steps/s at this ratio")
    measured = {name: rllib_throughput(name, args.seconds) for name in ("prefvec", "prefvec_episode_path", "dqn")}
    for name, numbers in measured.items():
        ratio = numbers["updates_per_s"] / numbers["env_steps_per_s"]
        # Measured one after the other, these shares move with the machine's drift; the taking-turns
        # line above is the one that does not.
        print(f"RLlib {name}: {numbers['env_steps_per_s']:.1f} env steps/s, {numbers['updates_per_s']:.1f} updates/s "
              f"(measured ratio {ratio:.2f}; {numbers['updates_per_s'] / updates:.1%} of the plain loop's updates/s, "
              f"{numbers['env_steps_per_s'] / plain_at_ratio:.1%} of its env steps/s at this ratio; "
              f"{numbers['updates_per_s'] / updates_unfused:.1%} of the per-tensor-Adam loop's updates/s)")
    print(f"PrefVeC / RLlib DQN updates/s: {measured['prefvec']['updates_per_s'] / measured['dqn']['updates_per_s']:.2f}x")
    if args.end_to_end:
        steps_run, updates_run, wall = end_to_end(args.end_to_end, 1 / updates, 1 / steps, args.storage,
                                                  plain_update_unfused_s=1 / updates_unfused)
        # The run takes minutes, over which the machine's speed drifts: the plain loop once more after it.
        updates_after = plain_loop_updates_per_s(min(args.seconds, 20.0))
        steps_after = plain_loop_env_steps_per_s(min(args.seconds, 20.0))
        plain = steps_run / steps_after + updates_run / updates_after
        print(f"plain loop again after the run: {updates_after:.0f} updates/s, {steps_after:.0f} ε-greedy env steps/s; "
              f"at these costs a plain loop needs {plain:.0f} s = {plain / wall:.0%} of the run's wall time")


if __name__ == "__main__":
    main()
