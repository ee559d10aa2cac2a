"""Errors a Python user can act on."""

import time

import pytest

from tal_gym import ServerError, TalHouseEnv, TalHouseVectorEnv


def test_unknown_actions_are_value_errors_naming_the_range(server):
    env = TalHouseEnv(address=server)
    env.reset(seed=0)
    n = env.action_space.n
    for bad in (n, -1, 2.5):
        with pytest.raises(ValueError, match=rf"valid actions are 0\.\.{n - 1}"):
            env.step(bad)
    with pytest.raises(ValueError, match="not an executable action"):
        env.action_id("fly(book)")
    envs = TalHouseVectorEnv(2, address=server)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=rf"0\.\.{n - 1}"):
        envs.step([0, n])
    envs.close()
    env.close()


def test_an_unreachable_server_is_a_connection_error_naming_the_address():
    started = time.monotonic()
    with pytest.raises(ConnectionError, match=r"127\.0\.0\.1:9"):
        TalHouseEnv(address="127.0.0.1:9", connect_timeout_s=1.0)
    assert time.monotonic() - started < 10


def test_server_errors_carry_the_servers_message(server):
    env = TalHouseEnv(address=server)
    env.reset(seed=0)
    with pytest.raises(ServerError, match="not a tal snapshot") as refused:
        env.restore(b"definitely not a snapshot, but long enough to have a header")
    assert refused.value.code == "INVALID_ARGUMENT" and refused.value.method == "Restore"
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"gaol": b""})
    env.close()
