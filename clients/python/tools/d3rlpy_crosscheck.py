"""A cross-check of our CQL and BC baselines with d3rlpy's: d3rlpy's ``DiscreteCQL`` and
``DiscreteBC`` trained on our data, exported as a Minari dataset (``tal_gym.minari_export``), and
scored on a test split's tasks through ``tal_gym`` with our R_S / R_I / R_E.

- Data: each step's observation is ``tal/House-v0``'s arrays and the goal's, flattened into one
  float32 vector (13 104 numbers), standardised by d3rlpy's ``StandardObservationScaler``; the
  action is the ``Discrete`` index; the rewards are Eq. 16's.
- Scoring: each task starts from its start state's snapshot with its goal state's snapshot as the
  goal (``reset(options={"start": ..., "goal": ...})``), on a local tal-server with the run's
  snapshot key. An episode ends at the goal (success), at the first failed action (error, as our
  evaluation's plans end) or after 60 steps (incorrect, the paper's limit).

Run it in its own virtual environment (``scripts/d3rlpy-venv``): d3rlpy 2.8 pins gymnasium 1.0,
and ``tal_gym`` needs 1.1 or newer; d3rlpy's offline training runs with the newer one (pip warns
of the pin). Example::

    .venv-d3rlpy/bin/python clients/python/tools/d3rlpy_crosscheck.py --run runs/p --dataset I --minari-id tal/house-I-train-v0
"""

from __future__ import annotations

import argparse
import json
import logging
import pathlib
import sqlite3
import sys
import time

import lz4.block
import numpy as np

import tal_gym  # noqa: F401  (registers tal/House-v0)
from tal_gym._proto import scene_pb2
from tal_gym.connection import LocalServer
from tal_gym.observation import to_arrays

KEYS = ("states", "sizes", "positions", "orientations", "adjacency")
STEP_LIMIT = 60


def flat(arrays: dict) -> np.ndarray:
    """One state's arrays as one float32 vector, in ``KEYS`` order."""
    return np.concatenate([np.asarray(arrays[k], dtype=np.float32).reshape(-1) for k in KEYS])


def mdp_dataset(minari_id: str):
    """The Minari dataset as d3rlpy's ``MDPDataset``: (state ‖ goal) per step, the last state of
    each episode dropped (d3rlpy stores the observations the actions were taken in).
    """
    import d3rlpy
    import minari

    rows, actions, rewards, terminals, timeouts = [], [], [], [], []
    for e in minari.load_dataset(minari_id).iterate_episodes():
        steps = len(e.actions)
        obs, goal = e.observations, e.observations["goal"]
        for t in range(steps):
            rows.append(np.concatenate([flat({k: obs[k][t] for k in KEYS}), flat({k: goal[k][t] for k in KEYS})]))
        actions.extend(int(a) for a in e.actions)
        rewards.extend(float(r) for r in e.rewards)
        terminals.extend(bool(x) for x in e.terminations)
        timeouts.extend(bool(x) for x in e.truncations)
    return d3rlpy.dataset.MDPDataset(
        observations=np.stack(rows),
        actions=np.asarray(actions, dtype=np.int64).reshape(-1, 1),
        rewards=np.asarray(rewards, dtype=np.float32),
        terminals=np.asarray(terminals, dtype=np.float32),
        timeouts=np.asarray(timeouts, dtype=np.float32),
        action_space=d3rlpy.constants.ActionSpace.DISCRETE,
        action_size=int(max(actions)) + 1,
    )


def algorithms(alpha: float, target_update: int, seed: int):
    """d3rlpy's DiscreteCQL and DiscreteBC, at its defaults except where stated."""
    import d3rlpy

    d3rlpy.seed(seed)
    # Each algorithm fits its own scaler to the data when it starts training.
    scaler = d3rlpy.preprocessing.StandardObservationScaler
    return {
        "cql": d3rlpy.algos.DiscreteCQLConfig(alpha=alpha, target_update_interval=target_update, observation_scaler=scaler()).create(
            device="cpu:0"
        ),
        "bc": d3rlpy.algos.DiscreteBCConfig(observation_scaler=scaler()).create(device="cpu:0"),
    }


def score(policy, run: pathlib.Path, dataset: str, split: str) -> dict:
    """R_S, R_I and R_E of ``policy`` (a d3rlpy algorithm) on a split's tasks, overall and by length."""
    import gymnasium as gym

    tasks = [json.loads(line) for line in (run / "datasets" / dataset / f"{split}.jsonl").read_text().splitlines() if line.strip()]
    server = LocalServer(flags=["--snapshot-key-file", str(run / "snapshot.key")])
    env = gym.make("tal/House-v0", address=server.address, terminate_on_failure=True, step_limit=STEP_LIMIT)
    outcomes: dict[int, list[str]] = {}
    try:
        with sqlite3.connect(f"file:{run / 'kg.sqlite'}?mode=ro", uri=True) as db:

            def node(n):
                graph, snapshot = db.execute("SELECT graph, snapshot FROM nodes WHERE id = ?", (n,)).fetchone()
                # The knowledge graph keeps snapshots LZ4-compressed with their size prepended.
                return scene_pb2.SceneGraph.FromString(graph), lz4.block.decompress(snapshot)

            for task in tasks:
                goal_graph, goal_snapshot = node(task["goal_node"])
                _, start_snapshot = node(task["start_node"])
                goal = flat(to_arrays(goal_graph))
                obs, info = env.reset(seed=0, options={"start": start_snapshot, "goal": goal_snapshot})
                outcome = "success" if info["goal_reached"] else "incorrect"
                for _ in range(STEP_LIMIT):
                    if outcome == "success":
                        break
                    action = int(policy.predict(np.concatenate([flat(obs), goal])[None, :])[0])
                    if action >= env.action_space.n:
                        outcome = "error"
                        break
                    obs, _, terminated, truncated, info = env.step(action)
                    if info["goal_reached"]:
                        outcome = "success"
                    elif not info["ok"]:
                        outcome = "error"
                    if terminated or truncated:
                        break
                outcomes.setdefault(task["length"], []).append(outcome)
    finally:
        env.close()
        server.stop()

    def rates(values: list[str]) -> dict:
        n = max(len(values), 1)
        return {k: round(100.0 * values.count(v) / n, 2) for k, v in (("R_S", "success"), ("R_I", "incorrect"), ("R_E", "error"))}

    everything = [o for v in outcomes.values() for o in v]
    return {"tasks": len(everything), **rates(everything), "R_S_by_length": {n: rates(v)["R_S"] for n, v in sorted(outcomes.items())}}


def main(argv: list[str] | None = None) -> int:
    """The command line (see ``--help``)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", required=True, type=pathlib.Path, help="the run folder (kg.sqlite, datasets/, snapshot.key)")
    parser.add_argument("--dataset", required=True, help="the dataset whose test tasks are scored (I or II)")
    parser.add_argument("--minari-id", required=True, help="the Minari dataset of its training split (tal_gym.minari_export)")
    parser.add_argument("--split", default="test", choices=["val", "test"], help="the split scored (default: test)")
    parser.add_argument(
        "--cql-steps", type=int, default=3000, help="DiscreteCQL's gradient steps (default 3000: about 10 passes at its batch of 32)"
    )
    parser.add_argument(
        "--bc-steps", type=int, default=1000, help="DiscreteBC's gradient steps (default 1000: about 10 passes at its batch of 100)"
    )
    parser.add_argument("--alpha", type=float, default=100.0, help="DiscreteCQL's α (default 100, ours; d3rlpy's is 1)")
    parser.add_argument(
        "--target-update", type=int, default=100, help="DiscreteCQL's target copy interval (default 100, ours; d3rlpy's 8000)"
    )
    parser.add_argument("--seed", type=int, default=0, help="d3rlpy's seed")
    parser.add_argument("--only", choices=["cql", "bc"], help="train and score one algorithm only")
    parser.add_argument("--out", type=pathlib.Path, help="also write the figures as JSON here")
    args = parser.parse_args(argv)
    import d3rlpy
    import structlog

    # d3rlpy logs every parameter (the scaler's 13 104 means among them) at info level.
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.WARNING))
    data = mdp_dataset(args.minari_id)
    steps = {"cql": args.cql_steps, "bc": args.bc_steps}
    results = {"minari_id": args.minari_id, "steps": steps, "alpha": args.alpha, "target_update": args.target_update, "seed": args.seed}
    for name, algo in algorithms(args.alpha, args.target_update, args.seed).items():
        if args.only and name != args.only:
            continue
        started = time.time()
        algo.fit(
            data,
            n_steps=steps[name],
            n_steps_per_epoch=steps[name],
            show_progress=False,
            save_interval=steps[name] + 1,
            logger_adapter=d3rlpy.logging.NoopAdapterFactory(),
        )
        trained = time.time() - started
        figures = score(algo, args.run, args.dataset, args.split)
        results[name] = {**figures, "train_secs": round(trained, 1), "score_secs": round(time.time() - started - trained, 1)}
        print(json.dumps({name: results[name]}), flush=True)
    if args.out:
        args.out.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
