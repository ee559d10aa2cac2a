"""A random agent: a few episodes of uniformly random executable actions.

    python examples/random_agent.py [--address HOST:PORT] [--episodes 3] [--seed 0]

Without --address it starts a local tal-server (TAL_SERVER_BIN or the PATH).
"""

import argparse
import collections

import gymnasium

import tal_gym  # noqa: F401  (registers tal/House-v0)


def main():
    """Runs the example."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--address", help="a running tal-server (default: start a local one)")
    parser.add_argument("--token", help="the server's bearer token, if it has one")
    parser.add_argument("--episodes", type=int, default=3, help="episodes to run (default 3)")
    parser.add_argument("--seed", type=int, default=0, help="seeds the first reset and the action sampler (default 0)")
    args = parser.parse_args()

    env = gymnasium.make("tal/House-v0", address=args.address, token=args.token)
    env.action_space.seed(args.seed)
    obs, info = env.reset(seed=args.seed)
    for episode in range(args.episodes):
        failures, succeeded, steps, done = collections.Counter(), 0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            steps += 1
            if info["ok"]:
                succeeded += 1
            else:
                failures[info["failure"]] += 1
            done = terminated or truncated
        common = ", ".join(f"{code} {n}" for code, n in failures.most_common(3))
        print(f"episode {episode}: {steps} steps, {succeeded} succeeded; most common failures: {common}")
        obs, info = env.reset()
    env.close()


if __name__ == "__main__":
    main()
