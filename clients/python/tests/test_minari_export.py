"""The Minari export round-trips: a small run's Dataset-I training split, written by
``tal-agent episodes`` and ``tal_gym.minari_export``, loads with ``minari.load_dataset`` with
one episode per task, observations that are the knowledge graph's states, the Eq. 16 rewards, and
an environment that is ``tal/House-v0``.
"""

import json
import os
import pathlib
import sqlite3
import subprocess

import numpy as np
import pytest

from tal_gym import minari_export
from tal_gym._proto import scene_pb2
from tal_gym.observation import to_arrays

minari = pytest.importorskip("minari")


def agent(*args):
    binary = os.environ.get("TAL_AGENT_BIN", str(pathlib.Path(os.environ["TAL_SERVER_BIN"]).with_name("tal-agent")))
    subprocess.run([binary, *args], check=True, capture_output=True)


@pytest.fixture(scope="module")
def run(tmp_path_factory, server_bin):
    path = tmp_path_factory.mktemp("minari-run") / "run"
    agent("explore", "--out", str(path), "--rounds", "60", "--json")
    agent("dataset", "--run", str(path), "--kind", "1", "--per-length", "5", "--max-length", "3")
    agent("episodes", "--run", str(path), "--dataset", "I", "--split", "train")
    return path


@pytest.fixture
def minari_root(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    return tmp_path / "minari"


def graph(run, node):
    with sqlite3.connect(run / "kg.sqlite") as db:
        return scene_pb2.SceneGraph.FromString(db.execute("SELECT graph FROM nodes WHERE id = ?", (node,)).fetchone()[0])


def same(observation, step, arrays):
    return all(np.array_equal(observation[key][step], value) for key, value in arrays.items())


def test_the_export_loads_with_minari_and_matches_the_knowledge_graph(run, minari_root):
    tasks = [json.loads(line) for line in (run / "datasets" / "I" / "train.jsonl").read_text().splitlines()]
    lines = [json.loads(line) for line in (run / "episodes" / "I" / "train.jsonl").read_text().splitlines()]
    assert minari_export.main(["--run", str(run), "--dataset", "I", "--id", "tal/house-I-train-v0"]) == 0
    data = minari.load_dataset("tal/house-I-train-v0")
    assert data.total_episodes == len(tasks) == len(lines)
    assert data.total_steps == sum(t["length"] for t in tasks)
    for task, line, episode in zip(tasks, lines, data.iterate_episodes()):
        steps = task["length"]
        assert len(episode.actions) == steps and len(episode.rewards) == steps
        obs = episode.observations
        assert obs["states"].shape[0] == steps + 1
        assert same(obs, 0, to_arrays(graph(run, task["start_node"])))
        assert same(obs, steps, to_arrays(graph(run, task["goal_node"])))
        assert same(obs["goal"], 0, to_arrays(graph(run, task["goal_node"])))
        np.testing.assert_array_equal(episode.rewards, line["rewards"])
        assert episode.rewards[-1] == 100.0 and set(episode.rewards[:-1]) <= {0.0, 1.0}
        assert list(episode.terminations) == [False] * (steps - 1) + [True]
        assert not episode.truncations.any()
    env = data.recover_environment()
    try:
        assert env.spec.id == "tal/House-v0"
        first = next(data.iterate_episodes())
        assert [env.unwrapped.action_text(int(a)) for a in first.actions] == tasks[0]["actions"]
    finally:
        env.close()


def test_missing_episodes_and_an_existing_id_are_refused_with_what_to_do(run, minari_root, tmp_path):
    with pytest.raises(FileNotFoundError, match="tal-agent episodes --run .* --split val"):
        minari_export.load_episodes(run, "I", "val")
    assert minari_export.main(["--run", str(run), "--dataset", "I", "--id", "tal/twice-v0"]) == 0
    with pytest.raises(ValueError, match="exists already"):
        minari_export.export(run, "I", "train", "tal/twice-v0")
    assert minari_export.main(["--run", str(tmp_path / "nowhere"), "--dataset", "I"]) == 2
