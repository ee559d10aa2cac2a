"""Errors a Python user can act on."""

import pathlib
import time

import pytest

from tal_gym import ServerError, TalHouseEnv, TalHouseVectorEnv

REPO = pathlib.Path(__file__).resolve().parents[3]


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


def test_tls_with_a_token_connects_and_a_snapshot_restores_only_under_its_key(tmp_path):
    from tal_gym.connection import LocalServer

    tls = REPO / "server" / "tests" / "data" / "tls"
    key = tmp_path / "snapshot.key"
    key.write_text("a deployment's snapshot key, 32 characters or more")
    flags = ["--tls-cert", str(tls / "server.pem"), "--tls-key", str(tls / "server.key"), "--snapshot-key-file", str(key)]
    secured = LocalServer(flags=flags + ["--token-file", str(_token(tmp_path))])
    try:
        env = TalHouseEnv(address=secured.address, token="s3cret", tls=str(tls / "ca.pem"))
        env.reset(seed=1)
        saved = env.unwrapped.snapshot()
        # A server with the same key accepts the bytes; one with its own random key refuses them.
        same = LocalServer(flags=["--snapshot-key-file", str(key)])
        other = LocalServer()
        try:
            with TalHouseEnv(address=same.address) as twin:
                twin.reset(seed=0)
                twin.unwrapped.restore(saved)
            with TalHouseEnv(address=other.address) as stranger:
                stranger.reset(seed=0)
                with pytest.raises(ServerError, match="seal does not match") as refused:
                    stranger.unwrapped.restore(saved)
                assert refused.value.code == "INVALID_ARGUMENT"
        finally:
            same.stop()
            other.stop()
        env.close()
        with pytest.raises(FileNotFoundError, match="cannot read the CA certificate"):
            TalHouseEnv(address=secured.address, token="s3cret", tls=str(tmp_path / "absent.pem"))
    finally:
        secured.stop()


def _token(tmp_path):
    path = tmp_path / "token"
    path.write_text("s3cret\n")
    return path
