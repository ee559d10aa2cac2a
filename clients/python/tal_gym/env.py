"""``TalHouseEnv``: one instance of the house on a tal-server, as a ``gymnasium.Env``.

- Actions: ``Discrete(n)`` over the server's executable actions (``action_text(i)``,
  ``action_id(text)`` translate); an index outside ``0..n-1`` is a ``ValueError``.
- Observations: the scene graph as fixed-shape arrays (see ``tal_gym.observation``).
- Reward: 1.0 on the step that reaches the goal (set with ``reset(options={"goal": ...})``, a
  goal state, or ``reset(options={"goal_facts": ["milk Inside fridge", ...]})``, facts that must
  hold), else 0.0. Without a goal the reward is always 0.0.
- ``terminated``: the goal is reached, or (with ``terminate_on_failure=True``) an action failed.
  ``truncated``: the step limit (60 by default, the paper's) was reached.
- ``info``: ``ok``, ``failure`` (the server's reason code, ``""`` when ok), ``message``,
  ``action`` (text), ``settle_ticks``, ``has_goal``, ``goal_reached``, ``mismatches``,
  ``mismatch_details`` (each mismatch's ``object``, ``message`` and ``reference``: see
  ``goal_info``), ``unmet_facts`` (a fact goal's facts that do not hold yet); a reset with a goal
  gives the goal check's entries at the start too. Nothing in it changes between
  identical runs.
- Seeding: ``reset(seed=s)`` resets the server instance with seed ``s`` (the same world as the
  Rust ``Scene::new(s)``); ``reset()`` draws the server seed from ``self.np_random``.
- ``clone()``, ``snapshot() -> bytes``, ``restore(bytes)``: exact copies of the instance.
"""

from __future__ import annotations

import base64
import copy

import gymnasium
import numpy as np
from gymnasium import spaces

from ._proto import house_pb2 as pb
from ._proto import scene_pb2
from .connection import CONNECT_TIMEOUT_S, Connection
from .observation import observation_space, to_arrays

#: The paper's step limit.
DEFAULT_STEP_LIMIT = 60
RESET_OPTIONS = ("goal", "goal_facts", "start", "step_limit", "task")


def goal_info(status) -> dict:
    """What a goal check (a ``GoalStatus``, or None without a goal) says, as ``info`` entries.

    ``mismatches`` are the server's sentences; ``mismatch_details`` the same mismatches as
    dicts with the ``object``, the ``message`` and, for a place that differs, the ``reference``
    object it is measured from (``""`` otherwise): the place wanted now is the reference's
    current place plus the goal's offset, so a planner aims there rather than at the goal
    state's absolute place. ``unmet_facts`` are a fact goal's facts that do not hold yet.
    """
    mismatches = tuple(status.mismatches) if status is not None else ()
    return {
        "mismatches": tuple(m.message for m in mismatches),
        "mismatch_details": tuple({"object": m.object, "message": m.message, "reference": m.reference} for m in mismatches),
        "unmet_facts": tuple(status.unmet_facts) if status is not None else (),
    }


def draw_server_seed(rng: np.random.Generator) -> int:
    """The server seed of a reset without a seed: drawn from the env's RNG, so it reproduces."""
    return int(rng.integers(0, 2**63 - 1))


def _goal_facts(value) -> list[str]:
    if isinstance(value, str) or not all(isinstance(f, str) for f in value):
        raise ValueError("options['goal_facts'] must be a list of fact strings, e.g. ['milk Inside fridge', 'fridge is Close']")
    return list(value)


def _snapshot_bytes(value, what: str) -> bytes:
    if isinstance(value, (bytes, bytearray, memoryview)):
        return bytes(value)
    if isinstance(value, str):
        try:
            return base64.b64decode(value, validate=True)
        except ValueError:
            raise ValueError(f"{what} is a string but not base64 snapshot bytes") from None
    raise ValueError(f"{what} must be snapshot bytes (or base64 of them), not {type(value).__name__}")


class Episode:
    """One server instance and its episode's bookkeeping (steps, limit, goal). The single env
    and the vector env both drive instances through this, so they behave the same.
    """

    def __init__(self, connection: Connection, step_limit: int, terminate_on_failure: bool):
        if step_limit < 1:
            raise ValueError(f"step_limit must be at least 1, not {step_limit}")
        self.connection = connection
        self.default_step_limit = step_limit
        self.step_limit = step_limit
        self.terminate_on_failure = terminate_on_failure
        self.instance_id: int | None = None
        self.steps = 0
        self.has_goal = False

    def reset(self, server_seed: int, options: dict | None) -> tuple[dict, dict]:
        """Starts an episode: a new or reset instance with ``server_seed``, then the options' start and goal."""
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; known: {', '.join(RESET_OPTIONS)}")
        task = options.pop("task", None) or {}
        if not isinstance(task, dict):
            raise ValueError("options['task'] must be a dict with 'start' and/or 'goal' snapshots")
        start = options.get("start", task.get("start"))
        goal = options.get("goal", task.get("goal"))
        facts = options.get("goal_facts", task.get("goal_facts"))
        if goal is not None and facts is not None:
            raise ValueError("give options['goal'] (a goal state) or options['goal_facts'], not both")
        step_limit = int(options.get("step_limit", task.get("step_limit", self.default_step_limit)))
        if step_limit < 1:
            raise ValueError(f"options['step_limit'] must be at least 1, not {step_limit}")
        call = self.connection.call
        if self.instance_id is None:
            created = call("CreateInstance", pb.CreateInstanceRequest(seed=server_seed))
            self.instance_id, graph = created.instance_id, created.observation
        else:
            graph = call("Reset", pb.ResetRequest(instance_id=self.instance_id, seed=server_seed)).observation
        if start is not None:
            data = _snapshot_bytes(start, "the start snapshot")
            graph = call("Restore", pb.RestoreRequest(instance_id=self.instance_id, data=data)).observation
        status = None
        if goal is not None:
            request = pb.SetGoalRequest(instance_id=self.instance_id, goal_snapshot_data=_snapshot_bytes(goal, "the goal snapshot"))
            status = call("SetGoal", request).status
        elif facts is not None:
            request = pb.SetGoalRequest(instance_id=self.instance_id, goal_facts=pb.GoalFacts(facts=_goal_facts(facts)))
            status = call("SetGoal", request).status
        self.step_limit, self.steps, self.has_goal = step_limit, 0, status is not None
        info = {"has_goal": self.has_goal, "goal_reached": bool(status and status.reached)}
        if status is not None:
            info["task_objects"] = tuple(status.task_objects)
            info.update(goal_info(status))
        return to_arrays(graph), info

    def step_request(self, action_id: int) -> pb.StepRequest:
        """The request that steps this episode's instance with ``action_id``."""
        if self.instance_id is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        return pb.StepRequest(instance_id=self.instance_id, action=scene_pb2.ActionRef(id=action_id))

    def transition(self, response: pb.StepResponse) -> tuple[dict, float, bool, bool, dict]:
        """The Gymnasium step tuple of a step's response; counts the step."""
        self.steps += 1
        o = response.outcome
        reached = response.HasField("goal") and response.goal.reached
        info = {
            "ok": o.ok,
            "failure": o.failure_code,
            "message": o.failure_message,
            "action": o.action_text,
            "settle_ticks": o.settle_ticks,
            "has_goal": self.has_goal,
            "goal_reached": reached,
            **goal_info(response.goal if response.HasField("goal") else None),
        }
        terminated = reached or (self.terminate_on_failure and not o.ok)
        truncated = not terminated and self.steps >= self.step_limit
        return to_arrays(response.observation), 1.0 if reached else 0.0, terminated, truncated, info

    def destroy(self) -> None:
        """Frees the server instance (quietly, if the server is gone)."""
        if self.instance_id is not None:
            try:
                self.connection.call("DestroyInstance", pb.DestroyInstanceRequest(instance_id=self.instance_id))
            except Exception:  # the server may be gone already; closing must not fail
                pass
            self.instance_id = None


def check_action(action, n: int) -> int:
    """The action as an index, or a ValueError naming the valid range."""
    index = int(action)
    if index != action or not 0 <= index < n:
        raise ValueError(f"action {action!r} is out of range: valid actions are 0..{n - 1} (Discrete({n}))")
    return index


class TalHouseEnv(gymnasium.Env):
    """The TAL house as a Gymnasium env.

    ## Description

    The TAL house: one instance of an indoor scene with a mobile robot and 35 objects (a fridge,
    cupboards, a light, chairs, a table, cubes, milk, a book...), simulated with Rapier3d on a
    tal-server and driven by symbolic actions, as in "Task-Agnostic Learning to Accomplish New
    Tasks". A task is a goal state (a snapshot of another state of the house): reach it.

    ## Action Space

    ``Discrete(n)``: the server's executable actions in id order (``n == 1053`` for the default
    house), of 11 kinds: ``pushTo``, ``pickNplaceAonB``, ``moveTo``, ``drop``, ``pick``,
    ``climbUp``, ``climbDown``, ``clean``, ``changeState``, ``apply`` and ``stick``, each with
    one or two parameters (objects, or an object and a state), e.g. ``pushTo(tape, orange)``,
    ``changeState(fridge, Open)``. ``action_text(i)`` and ``action_id(text)``
    translate; an index outside ``0..n-1`` is a ``ValueError``. An action the house refuses
    (out of reach, hand full, blocked) leaves the world unchanged and says why in ``info``.

    ## Observation Space

    The scene graph as a ``Dict`` of fixed-shape arrays (``tal_gym.observation``); rows are the
    35 objects in catalog order, then the robot:

    | Key            | Shape        | Type    | Meaning                                           |
    |----------------|--------------|---------|---------------------------------------------------|
    | ``states``     | (36, 28)     | int8    | multi-hot states (Open, On, Grabbed...)           |
    | ``sizes``      | (36, 3)      | float32 | bounding-box size, metres                         |
    | ``positions``  | (36, 3)      | float32 | centre, metres, z up, clipped to ±100             |
    | ``orientations`` | (36, 4)    | float32 | quaternion (x, y, z, w)                           |
    | ``adjacency``  | (4, 36, 36)  | int8    | one matrix per relation: Close, Inside, On, Stuck |

    ## Rewards

    1.0 on the step that reaches the goal, else 0.0. Without a goal the reward is always 0.0.

    ## Starting State

    ``reset(seed=s)`` resets the server instance with seed ``s`` (the same world as the Rust
    ``Scene::new(s)``); ``reset()`` draws the server seed from ``self.np_random``. Options:
    ``goal`` (snapshot bytes, or base64 of them), ``goal_facts`` (instead of ``goal``: a list of
    facts that must hold, in the scene graph's fact text, e.g. ``["milk Inside fridge", "fridge
    is Close", "not light is On"]``; the server checks only them and refuses a bad one with a
    ``ServerError`` naming the word), ``start`` (snapshot bytes to start from), ``step_limit``,
    or ``task`` (a dict of those, e.g. a line of a tal-agent dataset).

    ## Episode End

    - Termination: the goal is reached, or (with ``terminate_on_failure=True``) an action failed.
    - Truncation: ``step_limit`` steps were taken (60 by default, the paper's).

    ``info`` holds ``ok``, ``failure`` (the server's reason code, ``""`` when ok), ``message``,
    ``action`` (text), ``settle_ticks``, ``has_goal``, ``goal_reached``, ``mismatches`` (what does
    not match the goal yet), ``mismatch_details`` (the same as dicts of ``object``, ``message``
    and ``reference``, the object a place is measured from) and ``unmet_facts`` (a fact goal's
    facts that do not hold yet). Nothing in it changes between identical runs.

    ## Arguments

    - ``address`` (``host:port``) and ``token``: a running tal-server. Without ``address`` a
      local ``tal-server`` is started (``TAL_SERVER_BIN`` or the PATH) and stopped on ``close()``.
    - ``tls``: for a server started with ``--tls-cert``: ``True`` trusts the system's roots, a
      path trusts the CA certificate in that PEM file (False: plaintext, for loopback).
    - ``step_limit``: steps before truncation (60).
    - ``terminate_on_failure``: end the episode at the first failed action (False).
    - ``render_mode``: none is supported (the house has no renderer).
    - ``connection``: share one ``Connection`` between envs (``clone()`` does).
    - ``connect_timeout_s``: a server that does not answer in time is a ``ConnectionError``
      naming the address.

    Beyond Gymnasium: ``clone()``, ``snapshot() -> bytes`` and ``restore(bytes)`` make exact
    copies of the instance (planning runs candidate plans side by side in clones).

    ## Version History

    - v0: the first version (``gymnasium.make("tal/House-v0")``).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        address: str | None = None,
        token: str | None = None,
        step_limit: int = DEFAULT_STEP_LIMIT,
        terminate_on_failure: bool = False,
        render_mode: str | None = None,
        connection: Connection | None = None,
        connect_timeout_s: float = CONNECT_TIMEOUT_S,
        tls: bool | str = False,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported: the house has no renderer")
        self._connection = (connection or Connection(address, token, connect_timeout_s, tls)).acquire()
        self._episode = Episode(self._connection, step_limit, terminate_on_failure)
        self.observation_space = observation_space()
        self.action_space = spaces.Discrete(len(self._connection.actions))
        self._closed = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Resets the env (see Starting State); returns ``(observation, info)``."""
        super().reset(seed=seed)
        server_seed = seed if seed is not None else draw_server_seed(self.np_random)
        return self._episode.reset(server_seed, options)

    def step(self, action):
        """Executes action ``action`` (an index into the action space); returns ``(obs, reward, terminated, truncated, info)``."""
        index = check_action(action, self.action_space.n)
        request = self._episode.step_request(self._connection.action_ids[index])
        return self._episode.transition(self._connection.call("Step", request))

    def action_text(self, index: int) -> str:
        """The text of action ``index``, e.g. ``pickNplaceAonB(book, table2)``."""
        return self._connection.actions[check_action(index, self.action_space.n)].text

    def action_id(self, text: str) -> int:
        """The index of an action given as text; a ValueError for text that is not an executable action."""
        index = self._connection.index_of_text.get(text)
        if index is None:
            raise ValueError(f"{text!r} is not an executable action (see action_text(i) for i in 0..{self.action_space.n - 1})")
        return index

    def snapshot(self) -> bytes:
        """The instance's whole state as versioned bytes, sealed with the server's snapshot key: they
        restore on this server, or on one started with the same ``--snapshot-key-file``.
        """
        call = self._connection.call
        snapshot_id = call("CreateSnapshot", pb.CreateSnapshotRequest(instance_id=self._require_instance())).snapshot_id
        try:
            return call("ExportSnapshot", pb.ExportSnapshotRequest(snapshot_id=snapshot_id)).data
        finally:
            call("DeleteSnapshot", pb.DeleteSnapshotRequest(snapshot_id=snapshot_id))

    def restore(self, data: bytes) -> dict:
        """Replaces the instance's world by a snapshot; returns the observation. The episode's
        step count and goal are kept.
        """
        request = pb.RestoreRequest(instance_id=self._require_instance(), data=_snapshot_bytes(data, "the snapshot"))
        return to_arrays(self._connection.call("Restore", request).observation)

    def clone(self) -> "TalHouseEnv":
        """A new env on the same server whose instance is an exact copy of this one (world, goal,
        step count and RNG); stepping both the same way gives the same results.
        """
        copy_id = self._connection.call("CloneInstance", pb.CloneInstanceRequest(instance_id=self._require_instance())).instance_id
        mine = self._episode
        twin = TalHouseEnv(step_limit=mine.default_step_limit, terminate_on_failure=mine.terminate_on_failure, connection=self._connection)
        episode = twin._episode
        episode.instance_id, episode.steps, episode.step_limit, episode.has_goal = copy_id, mine.steps, mine.step_limit, mine.has_goal
        twin._np_random = copy.deepcopy(self._np_random)
        twin._np_random_seed = self._np_random_seed
        return twin

    def _require_instance(self) -> int:
        if self._episode.instance_id is None:
            raise gymnasium.error.ResetNeeded("call reset() first")
        return self._episode.instance_id

    def close(self):
        """Frees the instance and, with the last env of a local server, stops the server."""
        if self._closed:
            return
        self._closed = True
        self._episode.destroy()
        self._connection.release()
