"""The paper's environments, registered with gymnasium under the ``prefvec/`` namespace.

Importing this package (or ``rllib_prefvec``) registers them; in a process that has not imported
it, ``gymnasium.make("rllib_prefvec.envs:prefvec/GridWorld-v0")`` imports and registers first.
"""

import gymnasium as gym

from rllib_prefvec.envs.gridworld import GridWorldEnv

GRIDWORLD_ID = "prefvec/GridWorld-v0"
INTERSECTION_ID = "prefvec/Intersection-v0"
MERGE_ID = "prefvec/Merge-v0"

# Every env applies its own time limit (20 grid steps, 13 s of highway-env time, 250 SUMO steps),
# terminal by default (``time_limit=`` in rllib_prefvec.envs.time_limit); the driving envs import
# highway-env / SUMO only when one is created.
if GRIDWORLD_ID not in gym.registry:
    gym.register(id=GRIDWORLD_ID, entry_point="rllib_prefvec.envs.gridworld:GridWorldEnv")
if INTERSECTION_ID not in gym.registry:
    gym.register(id=INTERSECTION_ID, entry_point="rllib_prefvec.envs.intersection:IntersectionEnv")
if MERGE_ID not in gym.registry:
    gym.register(id=MERGE_ID, entry_point="rllib_prefvec.envs.merge:MergeEnv")

__all__ = ["GRIDWORLD_ID", "INTERSECTION_ID", "MERGE_ID", "GridWorldEnv"]
