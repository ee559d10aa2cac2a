"""tal_gym: the TAL house as a Gymnasium environment.

The house (a physics-simulated indoor scene with a robot and 35 objects) runs in tal-server;
this package talks to it over gRPC. ``import tal_gym`` registers ``tal/House-v0``::

    import gymnasium as gym
    import tal_gym

    env = gym.make("tal/House-v0")            # starts a local tal-server (TAL_SERVER_BIN or PATH)
    env = gym.make("tal/House-v0", address="127.0.0.1:50051", token=None)   # or uses a running one
    envs = gym.make_vec("tal/House-v0", num_envs=64, vectorization_mode="vector_entry_point")
"""

import gymnasium

from .connection import Connection, ServerError
from .env import TalHouseEnv
from .vector import TalHouseVectorEnv

__all__ = ["Connection", "ServerError", "TalHouseEnv", "TalHouseVectorEnv"]

gymnasium.register(
    id="tal/House-v0",
    entry_point="tal_gym.env:TalHouseEnv",
    vector_entry_point="tal_gym.vector:TalHouseVectorEnv",
)
