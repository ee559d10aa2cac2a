"""``python -m tal_gym.minari_export``: a dataset split of a tal-agent run as a Minari dataset.

It reads ``RUN/episodes/DATASET/SPLIT.jsonl`` (``tal-agent episodes --run RUN --dataset DATASET
--split SPLIT`` writes it: each task's path with the paper's Eq. 16 rewards, computed by the same
code as the CQL baseline's replay buffer) and the scene graphs of its states from
``RUN/kg.sqlite``, and writes one Minari episode per task:

- ``observations``: the ``tal/House-v0`` arrays of each state (``tal_gym.observation``) and, under
  ``"goal"``, the same arrays of the task's goal state (the same on every step);
- ``actions``: ``tal/House-v0``'s ``Discrete`` index of each action among the executable actions;
- ``rewards``: Eq. 16 (100 on reaching the goal, 1 for a state closer to it than every earlier
  one, 0 otherwise); ``terminations``: the step that reaches the goal; ``truncations``: none.

The dataset's environment is ``tal/House-v0``: ``minari.load_dataset(ID).recover_environment()``
makes it (starting a local tal-server, as ``gym.make`` does; ``TAL_SERVER_BIN`` or ``PATH``). The
environment's own observations have no goal: a goal is set with ``reset(options={"goal": ...})``.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sqlite3
import sys
import warnings

import gymnasium
import numpy as np
from gymnasium import spaces

from ._proto import scene_pb2
from .observation import observation_space, to_arrays

ENV_ID = "tal/House-v0"


def observation_space_with_goal() -> spaces.Dict:
    """The episodes' observation space: ``tal/House-v0``'s, with the goal state's under ``"goal"``."""
    return spaces.Dict({**observation_space().spaces, "goal": observation_space()})


def episodes_path(run: pathlib.Path, dataset: str, split: str) -> pathlib.Path:
    """Where ``tal-agent episodes`` writes a split's episodes."""
    return run / "episodes" / dataset / f"{split}.jsonl"


def load_episodes(run: pathlib.Path, dataset: str, split: str) -> list[dict]:
    """The JSON lines of a split's episodes; a clear error when they were not written."""
    path = episodes_path(run, dataset, split)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no episodes; run `tal-agent episodes --run {run} --dataset {dataset} --split {split}` first")
    with path.open() as f:
        return [json.loads(line) for line in f if line.strip()]


def load_graphs(kg: pathlib.Path, nodes: set[int]) -> dict[int, scene_pb2.SceneGraph]:
    """The scene graphs of ``nodes`` from a knowledge graph's SQLite file."""
    if not kg.is_file():
        raise FileNotFoundError(f"{kg}: no knowledge graph; run `tal-agent explore --out {kg.parent}` first")
    graphs = {}
    with sqlite3.connect(f"file:{kg}?mode=ro", uri=True) as db:
        for node in sorted(nodes):
            row = db.execute("SELECT graph FROM nodes WHERE id = ?", (node,)).fetchone()
            if row is None:
                raise ValueError(f"{kg}: no node {node}; the episodes are of another run's knowledge graph")
            graphs[node] = scene_pb2.SceneGraph.FromString(row[0])
    return graphs


def stacked(graphs: list) -> dict[str, np.ndarray]:
    """The arrays of several scene graphs, each stacked along a new first axis."""
    arrays = [to_arrays(g) for g in graphs]
    return {key: np.stack([a[key] for a in arrays]) for key in arrays[0]}


def episode_buffers(episodes: list[dict], graphs: dict[int, scene_pb2.SceneGraph]) -> list:
    """Minari's episode buffers of the episodes, in order (episode ``k`` is line ``k``)."""
    from minari.data_collector import EpisodeBuffer

    buffers = []
    for k, e in enumerate(episodes):
        steps = len(e["action_indices"])
        observations = stacked([graphs[n] for n in e["nodes"]])
        observations["goal"] = stacked([graphs[e["goal"]]] * (steps + 1))
        buffers.append(
            EpisodeBuffer(
                id=k,
                observations=observations,
                actions=np.asarray(e["action_indices"], dtype=np.int64),
                rewards=np.asarray(e["rewards"], dtype=np.float64),
                terminations=np.asarray(e["terminations"], dtype=bool),
                truncations=np.zeros(steps, dtype=bool),
                infos={},
            )
        )
    return buffers


def export(run: pathlib.Path, dataset: str, split: str, dataset_id: str, env=None):
    """Writes the Minari dataset ``dataset_id`` of a run's split; returns it.

    ``env`` is a made ``tal/House-v0`` whose action space the indices are of (one is made, with a
    local tal-server, when it is ``None``).
    """
    import minari

    episodes = load_episodes(run, dataset, split)
    if not episodes:
        raise ValueError(f"{episodes_path(run, dataset, split)}: no episodes to export")
    graphs = load_graphs(run / "kg.sqlite", {n for e in episodes for n in e["nodes"] + [e["goal"]]})
    if dataset_id in minari.list_local_datasets():
        raise ValueError(f"a Minari dataset {dataset_id} exists already; choose another --id or delete it (minari delete {dataset_id})")
    made = env is None
    env = env if env is not None else gymnasium.make(ENV_ID)
    try:
        for e in episodes:
            for index, text in zip(e["action_indices"], e["actions"]):
                if env.unwrapped.action_text(index) != text:
                    raise ValueError(
                        f"task {e['task']}: action {index} is {env.unwrapped.action_text(index)!r} on this server, not {text!r}"
                    )
        buffers = episode_buffers(episodes, graphs)
        with warnings.catch_warnings():
            # Minari asks every dataset for a contact e-mail and a link to versioned code, which a
            # dataset made from a local run does not have.
            warnings.filterwarnings("ignore", message="`(author_email|code_permalink)` is set to None")
            return minari.create_dataset_from_buffers(
                dataset_id=dataset_id,
                buffer=buffers,
                env=env,
                eval_env=env.spec,
                author="tal-agent",
                algorithm_name="tal-agent task-agnostic exploration (shortest paths of the knowledge graph)",
                observation_space=observation_space_with_goal(),
                action_space=env.action_space,
                description=f"Dataset-{dataset} {split} split of {run}: one episode per task, Eq. 16 rewards",
                data_format="hdf5",
            )
    except BaseException:
        # Nothing half-written: a dataset that failed is removed, so the same id can be written again.
        if dataset_id in minari.list_local_datasets():
            minari.delete_dataset(dataset_id)
        raise
    finally:
        if made:
            env.close()


def main(argv: list[str] | None = None) -> int:
    """The command line (see ``--help``)."""
    parser = argparse.ArgumentParser(prog="python -m tal_gym.minari_export", description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", required=True, type=pathlib.Path, help="the run folder (holding kg.sqlite and episodes/)")
    parser.add_argument("--dataset", required=True, help="the dataset: I, II, or a --name given to `tal-agent dataset`")
    parser.add_argument("--split", default="train", choices=["train", "val", "test"], help="the split (default: train)")
    parser.add_argument("--id", dest="dataset_id", help="the Minari dataset id (default: tal/house-DATASET-SPLIT-v0)")
    args = parser.parse_args(argv)
    dataset_id = args.dataset_id or f"tal/house-{args.dataset}-{args.split}-v0"
    try:
        data = export(args.run, args.dataset, args.split, dataset_id)
    except (FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote Minari dataset {dataset_id}: {data.total_episodes} episodes, {data.total_steps} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
