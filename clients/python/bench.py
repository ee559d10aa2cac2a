"""Throughput of the Python client, against tal-server over loopback.

    python bench.py [--address HOST:PORT] [--envs 64] [--steps 20] [--single-steps 300] [--json]

Prints steps/s for one env, and for --envs envs through the batched vector env (one BatchStep
RPC per step) against gymnasium.vector.AsyncVectorEnv of single envs (one process and one
unary RPC per env per step). Both run the same seeded random executable actions from the
same seeds, so the server does the same work. Without --address it starts a local tal-server.
"""

import argparse
import json
import time

import gymnasium
import numpy as np

import tal_gym  # noqa: F401
from tal_gym import TalHouseEnv, TalHouseVectorEnv
from tal_gym.connection import LocalServer


def single_env_rate(address: str, steps: int) -> float:
    """Steps per second of one env taking random actions."""
    env = TalHouseEnv(address=address)
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, env.action_space.n, size=steps)
    started = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - started)
    env.close()
    return rate


def vector_rate(envs, steps: int) -> float:
    """Env steps per second of a vector env taking random actions."""
    envs.reset(seed=0)
    rng = np.random.default_rng(1)
    plan = [rng.integers(0, envs.single_action_space.n, size=envs.num_envs) for _ in range(steps)]
    started = time.perf_counter()
    for actions in plan:
        envs.step(actions)
    rate = steps * envs.num_envs / (time.perf_counter() - started)
    envs.close()
    return rate


def make_single(address: str):
    """A constructor of single envs on the server at ``address``."""
    return lambda: TalHouseEnv(address=address)


def main():
    """Runs the benchmark and prints its figures."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--address", help="a running tal-server (default: start a local one)")
    parser.add_argument("--envs", type=int, default=64, help="envs in the vector comparison (default 64)")
    parser.add_argument("--steps", type=int, default=20, help="vector steps timed (default 20)")
    parser.add_argument("--single-steps", type=int, default=300, help="steps timed for one env (default 300)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    local = LocalServer() if args.address is None else None
    address = args.address or local.address
    try:
        single = single_env_rate(address, args.single_steps)
        batched = vector_rate(TalHouseVectorEnv(args.envs, address=address), args.steps)
        asynchronous = vector_rate(
            gymnasium.vector.AsyncVectorEnv([make_single(address) for _ in range(args.envs)], context="spawn"), args.steps
        )
    finally:
        if local is not None:
            local.stop()
    report = {
        "single_env_steps_per_sec": single,
        "envs": args.envs,
        "batched_vector_steps_per_sec": batched,
        "async_vector_steps_per_sec": asynchronous,
        "batched_over_async": batched / asynchronous,
    }
    if args.json:
        print(json.dumps(report))
    else:
        print(f"one env:                                {single:8.0f} steps/s")
        print(f"{args.envs} envs, batched vector env (BatchStep): {batched:8.0f} steps/s")
        print(f"{args.envs} envs, AsyncVectorEnv of single envs:  {asynchronous:8.0f} steps/s")
        print(f"batched / async:                        {batched / asynchronous:8.2f}x")


if __name__ == "__main__":
    main()
