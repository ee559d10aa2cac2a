"""``TalHouseVectorEnv``: N instances on one tal-server, stepped with one BatchStep RPC per
``step`` (the server runs them in parallel). It behaves like ``SyncVectorEnv`` over N
``TalHouseEnv`` (autoreset ``NEXT_STEP``, sub-env i seeded with ``seed + i``); the tests check
that they agree step by step.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ._proto import house_pb2 as pb
from .connection import CONNECT_TIMEOUT_S, Connection
from .env import DEFAULT_STEP_LIMIT, Episode, check_action, draw_server_seed
from .observation import observation_space


class TalHouseVectorEnv(VectorEnv):
    """``num_envs`` houses behind one connection; see ``TalHouseEnv`` for the arguments."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        address: str | None = None,
        token: str | None = None,
        step_limit: int = DEFAULT_STEP_LIMIT,
        terminate_on_failure: bool = False,
        render_mode: str | None = None,
        connect_timeout_s: float = CONNECT_TIMEOUT_S,
        tls: bool | str = False,
    ):
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, not {num_envs}")
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported: the house has no renderer")
        self.num_envs = num_envs
        self._connection = Connection(address, token, connect_timeout_s, tls).acquire()
        self._episodes = [Episode(self._connection, step_limit, terminate_on_failure) for _ in range(num_envs)]
        self._rngs = [seeding.np_random()[0] for _ in range(num_envs)]
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self.single_observation_space = observation_space()
        self.single_action_space = spaces.Discrete(len(self._connection.actions))
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def _stack(self, observations: list[dict]) -> dict:
        return {key: np.stack([o[key] for o in observations]) for key in self.single_observation_space.spaces}

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Resets every env: an int seed gives env ``i`` the seed ``seed + i``; a list gives one per env."""
        super().reset(seed=seed if isinstance(seed, int) else None)
        seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed or [None] * self.num_envs)
        if len(seeds) != self.num_envs:
            raise ValueError(f"got {len(seeds)} seeds for {self.num_envs} envs")
        observations, infos = [], {}
        for i, (episode, s) in enumerate(zip(self._episodes, seeds)):
            if s is not None:
                self._rngs[i] = seeding.np_random(s)[0]
            obs, info = episode.reset(s if s is not None else draw_server_seed(self._rngs[i]), options)
            observations.append(obs)
            infos = self._add_info(infos, info, i)
        self._autoreset[:] = False
        return self._stack(observations), infos

    def step(self, actions):
        """Steps every env with one BatchStep; an env whose episode ended resets instead (NEXT_STEP autoreset)."""
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,):
            raise ValueError(f"expected {self.num_envs} actions, got an array of shape {actions.shape}")
        n = self.single_action_space.n
        indices = [check_action(a, n) for a in actions]
        stepping = [i for i in range(self.num_envs) if not self._autoreset[i]]
        requests = [self._episodes[i].step_request(self._connection.action_ids[indices[i]]) for i in stepping]
        results = self._connection.call("BatchStep", pb.BatchStepRequest(steps=requests)).results if requests else []
        by_env = dict(zip(stepping, results))
        observations, infos = [], {}
        rewards = np.zeros(self.num_envs, dtype=np.float64)
        terminations = np.zeros(self.num_envs, dtype=bool)
        truncations = np.zeros(self.num_envs, dtype=bool)
        for i, episode in enumerate(self._episodes):
            if i in by_env:
                obs, rewards[i], terminations[i], truncations[i], info = episode.transition(by_env[i])
            else:
                # NEXT_STEP autoreset: the step after an episode ended resets it and ignores the action.
                obs, info = episode.reset(draw_server_seed(self._rngs[i]), None)
            observations.append(obs)
            infos = self._add_info(infos, info, i)
        self._autoreset = terminations | truncations
        return self._stack(observations), rewards, terminations, truncations, infos

    def action_text(self, index: int) -> str:
        """The text of action ``index``."""
        return self._connection.actions[check_action(index, self.single_action_space.n)].text

    def close_extras(self, **kwargs):
        """Frees the instances and releases the connection."""
        for episode in self._episodes:
            episode.destroy()
        self._connection.release()
