"""The paper's environments, registered with gymnasium under the ``prefvec/`` namespace.

Importing this package (or ``rllib_prefvec``) registers them; in a process that has not imported
it, ``gymnasium.make("rllib_prefvec.envs:prefvec/GridWorld-v0")`` imports and registers first.
"""

import gymnasium as gym

from rllib_prefvec.envs.gridworld import MAX_EPISODE_STEPS as GRIDWORLD_MAX_EPISODE_STEPS
from rllib_prefvec.envs.gridworld import GridWorldEnv

GRIDWORLD_ID = "prefvec/GridWorld-v0"

if GRIDWORLD_ID not in gym.registry:
    gym.register(
        id=GRIDWORLD_ID,
        entry_point="rllib_prefvec.envs.gridworld:GridWorldEnv",
        max_episode_steps=GRIDWORLD_MAX_EPISODE_STEPS,
    )

__all__ = ["GRIDWORLD_ID", "GridWorldEnv"]
