"""Replays a plan given as action texts and prints what each step did.

    python examples/replay_plan.py [--seed 0] [--address HOST:PORT] "pickNplaceAonB(book, table2)" "pushTo(chair, table)"

With --goal-from-plan, the plan is first run in a clone to make the goal, and the replay then
reports the reward and when the goal is reached.
"""

import argparse
import sys

import gymnasium

import tal_gym  # noqa: F401


def main():
    """Runs the example."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("actions", nargs="+", help="action texts, e.g. 'pickNplaceAonB(book, table2)'")
    parser.add_argument("--address", help="a running tal-server (default: start a local one)")
    parser.add_argument("--token", help="the server's bearer token, if it has one")
    parser.add_argument("--seed", type=int, default=0, help="the house's seed (default 0)")
    parser.add_argument("--goal-from-plan", action="store_true", help="make the plan's end state the goal first")
    args = parser.parse_args()

    env = gymnasium.make("tal/House-v0", address=args.address, token=args.token)
    house = env.unwrapped
    try:
        plan = [house.action_id(text) for text in args.actions]
    except ValueError as e:
        sys.exit(f"replay_plan: {e}")
    options = {}
    if args.goal_from_plan:
        env.reset(seed=args.seed)
        scout = house.clone()
        for action in plan:
            scout.step(action)
        options["goal"] = scout.snapshot()
        scout.close()
    env.reset(seed=args.seed, options=options)
    for text, action in zip(args.actions, plan):
        _, reward, terminated, truncated, info = env.step(action)
        outcome = "ok" if info["ok"] else f"failed ({info['failure']}): {info['message']}"
        print(f"{text}: {outcome}, {info['settle_ticks']} ticks, reward {reward}")
        if terminated or truncated:
            print("goal reached" if info["goal_reached"] else "episode ended")
            break
    env.close()


if __name__ == "__main__":
    main()
