"""The batched vector env against SyncVectorEnv of single envs: same seeds and actions give
the same observations, rewards and flags, through autoresets.
"""

import gymnasium
import numpy as np

import tal_gym  # noqa: F401
from tal_gym import TalHouseEnv, TalHouseVectorEnv


def test_batched_and_sync_vector_envs_agree_step_by_step(server):
    n, limit = 4, 5
    batched = gymnasium.make_vec("tal/House-v0", num_envs=n, vectorization_mode="vector_entry_point", address=server, step_limit=limit)
    sync = gymnasium.vector.SyncVectorEnv([lambda: TalHouseEnv(address=server, step_limit=limit) for _ in range(n)])
    ob, _ = batched.reset(seed=10)
    os_, _ = sync.reset(seed=10)
    assert all(np.array_equal(ob[k], os_[k]) for k in ob)
    rng = np.random.default_rng(1)
    ended = 0
    for step in range(13):
        actions = rng.integers(0, batched.single_action_space.n, size=n)
        b, s = batched.step(actions), sync.step(actions)
        for k in b[0]:
            assert np.array_equal(b[0][k], s[0][k]), f"step {step}, {k}"
        for x, y in zip(b[1:4], s[1:4]):
            assert np.array_equal(x, y), f"step {step}"
        ended += int(np.sum(b[3]))
    assert ended >= n, "every sub-env was truncated at least once, so autoreset was exercised"
    batched.close()
    sync.close()


def test_the_vector_env_has_batched_spaces_and_checks_actions(server):
    envs = TalHouseVectorEnv(3, address=server)
    obs, info = envs.reset(seed=0)
    assert envs.observation_space.contains(obs)
    assert obs["positions"].shape == (3, 36, 3)
    assert isinstance(envs.action_space, gymnasium.spaces.MultiDiscrete)
    try:
        envs.step([0, 1])
        raise AssertionError("a wrong number of actions must be refused")
    except ValueError as e:
        assert "expected 3 actions" in str(e)
    envs.close()
    envs.close()
