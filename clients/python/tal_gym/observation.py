"""The observation space: a scene graph as a Dict of fixed-shape arrays, so that it flattens
for standard RL libraries.

- ``states``: (36, 28) int8 multi-hot, rows in node order (the 35 objects, then the robot),
  columns in the paper's state order (``Connection.state_names``);
- ``sizes``, ``positions``: (36, 3) float32, metres, z up; ``orientations``: (36, 4) float32
  quaternions (x, y, z, w);
- ``adjacency``: (4, 36, 36) int8, one matrix per relation (Close, Inside, On, Stuck):
  ``adjacency[r, i, j] == 1`` when the graph has the edge i -r-> j.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

NODES = 36
STATES = 28
RELATIONS = ("Close", "Inside", "On", "Stuck")
#: Positions are bounded by the world box the server reports objects escaping from.
POSITION_BOUND = 100.0


def observation_space() -> spaces.Dict:
    """The ``Dict`` space of a scene graph's arrays (see the module docstring)."""
    return spaces.Dict(
        {
            "states": spaces.MultiBinary((NODES, STATES)),
            "sizes": spaces.Box(0.0, 20.0, (NODES, 3), np.float32),
            "positions": spaces.Box(-POSITION_BOUND, POSITION_BOUND, (NODES, 3), np.float32),
            "orientations": spaces.Box(-1.0, 1.0, (NODES, 4), np.float32),
            "adjacency": spaces.MultiBinary((len(RELATIONS), NODES, NODES)),
        }
    )


_BITS = (1 << np.arange(STATES, dtype=np.uint32)).astype(np.uint32)


def to_arrays(graph) -> dict[str, np.ndarray]:
    """A ``tal.v1.SceneGraph`` message as the space's arrays."""
    bits = np.asarray(graph.state_bits, dtype=np.uint32)
    adjacency = np.zeros((len(RELATIONS), NODES, NODES), dtype=np.int8)
    relation = np.asarray(graph.edge_relation, dtype=np.int64) - 1
    adjacency[relation, np.asarray(graph.edge_from, dtype=np.int64), np.asarray(graph.edge_to, dtype=np.int64)] = 1
    return {
        "states": ((bits[:, None] & _BITS[None, :]) != 0).astype(np.int8),
        "sizes": np.asarray(graph.sizes, dtype=np.float32).reshape(NODES, 3),
        "positions": np.clip(np.asarray(graph.positions, dtype=np.float32).reshape(NODES, 3), -POSITION_BOUND, POSITION_BOUND),
        # Unit quaternions, but rounding may put a component a hair outside [-1, 1].
        "orientations": np.clip(np.asarray(graph.orientations, dtype=np.float32).reshape(NODES, 4), -1.0, 1.0),
        "adjacency": adjacency,
    }
