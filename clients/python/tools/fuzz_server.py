"""A fuzzer and soak for tal-server, as a hostile or careless remote client would drive it.

It starts the built ``tal-server`` (``TAL_SERVER_BIN``) with a snapshot key file of its own and
small limits, then, from ``--clients`` threads for ``--minutes``, sends every request type of
``tal.v1.House`` (the Session stream included) with valid and invalid inputs drawn from a seeded
generator: unknown ids, bad action ids and texts (long, binary, unicode, wrong arity), missing
fields, oversized and mixed batches, bad goal observations (wrong lengths, NaN, bad edges),
snapshot bytes that are random, truncated, flipped, or a real snapshot with its body changed and
every header field an attacker can compute recomputed (length, and a seal made with a guessed
key), and undecodable protobuf. For each case it records the status code, and, when a request
naming an instance is refused, whether that instance is unchanged (its observation and counters
before and after). It watches the server's memory (``/proc``) and counts:

- crashes: the server process exited;
- INTERNAL: a status that means a bug (the codec class, undecodable protobuf, is reported apart:
  gRPC's own answer to it is INTERNAL in tonic as in grpc-go and grpc-core);
- hangs: a request that did not finish within ``--hang-seconds``;
- changed: a refused request after which its instance was not as before;
- unexpected: a code outside the documented ones for the input class.

Exit status 1 when any of these is not zero. ``scripts/fuzz`` runs it; ``--json`` prints the
summary as one JSON object. The same seed sends the same inputs (thread timing aside).
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import hmac
import json
import os
import random
import struct
import sys
import tempfile
import threading
import time

import grpc

from tal_gym._proto import house_pb2 as pb
from tal_gym._proto import house_pb2_grpc, scene_pb2
from tal_gym.connection import MAX_MESSAGE_BYTES, LocalServer

OK, INVALID, NOT_FOUND, INTERNAL = "OK", "INVALID_ARGUMENT", "NOT_FOUND", "INTERNAL"
EXHAUSTED, PRECONDITION = "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION"
#: The layout of a snapshot header (see server/src/scene/snapshot.rs): what an attacker knows.
SEALED_HEADER, HEADER = 22, 54
NODES = 36
LIMITS = {"max_instances": 48, "max_snapshots": 64, "max_batch": 32}
#: gRPC status names by number (the Session stream carries codes as numbers).
CODE_NAMES = {c.value[0]: c.name for c in grpc.StatusCode}
#: Bytes of action text the server reads at most (longer texts are refused unread).
MAX_TEXT = 256


def rss_kib(pid: int) -> tuple[int, int]:
    """The process's resident memory now and at its peak, KiB."""
    fields = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            key, _, value = line.partition(":")
            fields[key] = value
    return int(fields["VmRSS"].split()[0]), int(fields["VmHWM"].split()[0])


class Tally:
    """What every case got, by input class and code, and the defects found (thread-safe)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.codes = collections.defaultdict(collections.Counter)
        self.unchanged = collections.defaultdict(lambda: [0, 0])  # class -> [checked, unchanged]
        self.defects = collections.defaultdict(list)  # kind -> examples
        self.cases = 0

    def record(self, klass: str, code: str, expected: set[str]):
        """Counts one answer; a bug-meaning code, a hang or an undocumented code is a defect."""
        with self.lock:
            self.cases += 1
            self.codes[klass][code] += 1
            if code == INTERNAL and klass != "codec.undecodable-protobuf":
                self.defect("internal", klass)
            elif code == "DEADLINE_EXCEEDED":
                self.defect("hangs", klass)
            elif code not in expected:
                self.defect("unexpected", f"{klass}: {code}")

    def checked(self, klass: str, same: bool):
        """Counts one unchanged-after-refusal check."""
        with self.lock:
            self.unchanged[klass][0] += 1
            self.unchanged[klass][1] += int(same)
            if not same:
                self.defect("changed", klass)

    def defect(self, kind: str, example: str):
        """Keeps the first 20 examples of a kind of defect, and counts the rest."""
        if len(self.defects[kind]) < 20:
            self.defects[kind].append(example)
        else:
            self.defects[kind + "_more"] = self.defects.get(kind + "_more", 0) + 1


class Worker:
    """One client: its own channel, instances, snapshots and random generator."""

    def __init__(self, address: str, seed: int, tally: Tally, space, hang_s: float, stop_at: float):
        self.rng = random.Random(seed)
        self.tally = tally
        self.hang_s = hang_s
        self.stop_at = stop_at
        options = [("grpc.max_receive_message_length", MAX_MESSAGE_BYTES), ("grpc.max_send_message_length", MAX_MESSAGE_BYTES)]
        self.channel = grpc.insecure_channel(address, options=options)
        self.stub = house_pb2_grpc.HouseStub(self.channel)
        self.actions = list(space.actions)
        self.action_count = space.enumerated  # ids below it are actions, executable or not
        self.instances: list[int] = []
        self.snapshot_ids: list[int] = []
        self.snapshot_bytes: list[bytes] = []
        self.graphs: list[scene_pb2.SceneGraph] = []

    # -- plumbing ---------------------------------------------------------------------------

    def call(self, method: str, request):
        """(code name, response or None)."""
        try:
            return OK, getattr(self.stub, method)(request, timeout=self.hang_s)
        except grpc.RpcError as e:
            return e.code().name, None

    def witness(self, instance: int) -> bytes | None:
        """The instance's observation and counters, as bytes; None if it cannot be observed."""
        code, r = self.call("Observe", pb.ObserveRequest(instance_id=instance))
        return r.SerializeToString(deterministic=True) if code == OK else None

    def case(self, klass: str, method: str, request, expected: set[str], target: int | None = None):
        """Sends one request; records its code and, if it was refused, that `target` is unchanged."""
        before = self.witness(target) if target is not None else None
        code, response = self.call(method, request)
        self.tally.record(klass, code, expected)
        if before is not None and code != OK:
            self.tally.checked(klass, self.witness(target) == before)
        return code, response

    # -- inputs -----------------------------------------------------------------------------

    def instance(self) -> int:
        """One of this client's instances (made as needed, at most four of its own)."""
        if not self.instances or (len(self.instances) < 4 and self.rng.random() < 0.05):
            code, r = self.call("CreateInstance", pb.CreateInstanceRequest(seed=self.rng.randrange(1 << 16), omit_observation=True))
            if code == OK:
                self.instances.append(r.instance_id)
                self.remember(r.instance_id)
        return self.rng.choice(self.instances) if self.instances else 1 << 40

    def remember(self, instance: int):
        """Keeps the instance's exported snapshot and observation as material for later inputs."""
        code, r = self.call("CreateSnapshot", pb.CreateSnapshotRequest(instance_id=instance))
        if code != OK:
            return
        code, e = self.call("ExportSnapshot", pb.ExportSnapshotRequest(snapshot_id=r.snapshot_id))
        self.call("DeleteSnapshot", pb.DeleteSnapshotRequest(snapshot_id=r.snapshot_id))
        if code == OK:
            self.snapshot_bytes = (self.snapshot_bytes + [e.data])[-8:]
        code, o = self.call("Observe", pb.ObserveRequest(instance_id=instance))
        if code == OK:
            self.graphs = (self.graphs + [o.observation])[-8:]

    def unknown_id(self) -> int:
        """An id no server has handed out (ids start at 1 and are never reused)."""
        return self.rng.choice([0, 1 << 40, (1 << 64) - 1, self.rng.randrange(1 << 63, 1 << 64)])

    def valid_action(self) -> scene_pb2.ActionRef:
        """An executable action, by id or by text with odd but allowed spacing."""
        a = self.rng.choice(self.actions)
        if self.rng.random() < 0.5:
            return scene_pb2.ActionRef(id=a.id)
        text = a.text.replace(", ", self.rng.choice([",", " , ", ",  "]))
        return scene_pb2.ActionRef(text=self.rng.choice(["", " "]) + text)

    def bad_text(self) -> str:
        """An action text that is not an action of the house."""
        r = self.rng
        name = r.choice(["pick", "moveTo", "pickNplaceAonB", "changeState", "pushTo", "apply", "stick", "clean", "climbUp"])
        obj = r.choice(self.actions).text.split("(")[1].split(",")[0].rstrip(")")
        choices = [
            "",
            "(",
            f"{name}",
            f"{name}()",
            f"{name}({obj}, {obj}, {obj})",
            f"{name}(unicorn)",
            f"{name}({obj}",
            f"changeState({obj}, sideways)",
            "".join(chr(r.randrange(1, 0x2FFF)) for _ in range(r.randrange(1, 40))),
            "A" * r.randrange(MAX_TEXT + 1, 20_000),
            f"{name}({'x' * r.randrange(200, 256)})",
            bytes(r.randrange(256) for _ in range(r.randrange(1, 60))).decode("latin-1"),
            f"{name}(\u00e9t\u00e9)",
            f"{name}({obj})\x00",
        ]
        return r.choice(choices)

    def bad_action(self) -> scene_pb2.ActionRef | None:
        """A missing action, an id outside the action space, or a bad text."""
        r = self.rng.random()
        if r < 0.1:
            return None
        if r < 0.4:
            n = self.action_count
            return scene_pb2.ActionRef(id=self.rng.choice([n, n + 1, (1 << 32) - 1, self.rng.randrange(n, 1 << 32)]))
        return scene_pb2.ActionRef(text=self.bad_text())

    def bad_snapshot(self) -> tuple[str, bytes]:
        """(input class, bytes): snapshot bytes the server must refuse."""
        r = self.rng
        good = r.choice(self.snapshot_bytes) if self.snapshot_bytes else b"TALSNAP\x00" + bytes(60)
        kind = r.choice(["random", "truncated", "flipped", "header", "body-resealed", "version", "empty", "padded"])
        data = bytearray(good)
        if kind == "random":
            data = bytearray(r.randbytes(r.randrange(0, 4096)))
            if r.random() < 0.5:
                data[:8] = b"TALSNAP\x00"
        elif kind == "truncated":
            data = data[: r.randrange(0, len(data))]
        elif kind == "flipped":
            for _ in range(r.randrange(1, 8)):
                i = r.randrange(len(data))
                data[i] ^= 1 << r.randrange(8)
        elif kind == "header":
            i = r.randrange(min(HEADER, len(data)))
            data[i] ^= r.randrange(1, 256)
        elif kind == "version":
            data[8:10] = struct.pack("<H", r.choice([0, 1, 3, 0xFFFF]))
        elif kind == "empty":
            data = bytearray()
        elif kind == "padded":
            data += r.randbytes(r.randrange(1, 64))
        else:  # A changed body with its length recomputed and a seal under a guessed key.
            body = bytearray(data[HEADER:])
            for _ in range(r.randrange(1, 16)):
                i = r.randrange(len(body))
                body[i] = r.randrange(256)
            if r.random() < 0.3:
                body = body[: r.randrange(len(body))] + r.randbytes(r.randrange(64))
            data[14:22] = struct.pack("<Q", len(body))
            guess = r.choice([b"", b"0" * 32, hashlib.sha256(b"tal").hexdigest().encode()])
            data[SEALED_HEADER:HEADER] = hmac.new(guess, bytes(data[:SEALED_HEADER]) + bytes(body), hashlib.sha256).digest()
            data = data[:HEADER] + body
        return f"snapshot.{kind}", bytes(data)

    def bad_graph(self) -> scene_pb2.SceneGraph:
        """A scene graph that is not one of this house (a real one, damaged)."""
        r = self.rng
        g = scene_pb2.SceneGraph()
        if self.graphs:
            g.CopyFrom(r.choice(self.graphs))
        kind = r.randrange(8)
        if kind == 0:  # a node too few or too many
            if r.random() < 0.5 and len(g.state_bits):
                del g.state_bits[r.randrange(len(g.state_bits)) :]
            else:
                g.state_bits.extend(r.randrange(1 << 32) for _ in range(r.randrange(1, 3)))
        elif kind == 1 and len(g.positions):
            g.positions[r.randrange(len(g.positions))] = r.choice([float("nan"), float("inf"), -float("inf")])
        elif kind == 2:
            g.edge_from.append(r.randrange(NODES, 1 << 32))
            g.edge_to.append(0)
            g.edge_relation.append(1)
        elif kind == 3:
            g.edge_relation.append(r.choice([0, 5, 77]))
            g.edge_from.append(0)
            g.edge_to.append(1)
        elif kind == 4:
            g.edge_from.append(0)
        elif kind == 5:
            g.orientations.extend([0.0] * r.randrange(1, 8))
        elif kind == 6:
            g.state_bits[:] = [0xFFFFFFFF] * NODES
        else:
            g.sizes.extend(r.random() for _ in range(r.randrange(1, 200)))
        return g

    # -- the cases --------------------------------------------------------------------------

    def one(self):
        """One case of a class picked at random."""
        r = self.rng
        pick = r.random()
        inst = self.instance()
        if pick < 0.14:
            req = pb.StepRequest(instance_id=inst, action=self.valid_action(), omit_observation=r.random() < 0.5)
            code, _ = self.case("step.valid", "Step", req, {OK}, inst)
            if code == OK and r.random() < 0.1:
                self.remember(inst)
        elif pick < 0.30:
            action = self.bad_action()
            req = pb.StepRequest(instance_id=inst, omit_observation=True)
            if action is not None:
                req.action.CopyFrom(action)
            self.case("step.bad-action", "Step", req, {INVALID}, inst)
        elif pick < 0.36:
            method, req = self.with_unknown_id()
            self.case("unknown-ids", method, req, {NOT_FOUND, INVALID})
        elif pick < 0.46:
            steps = []
            for _ in range(r.randrange(1, LIMITS["max_batch"] + 4)):
                target = inst if r.random() < 0.7 else r.choice(self.instances + [self.unknown_id()])
                good = r.random() < 0.8
                action = self.valid_action() if good else self.bad_action()
                steps.append(pb.StepRequest(instance_id=target, action=action, omit_observation=True))
            expected = {OK, INVALID, NOT_FOUND, EXHAUSTED}
            self.case("batch.mixed", "BatchStep", pb.BatchStepRequest(steps=steps), expected, inst)
        elif pick < 0.66:
            klass, data = self.bad_snapshot()
            which = r.randrange(3)
            if which == 0:
                req = pb.RestoreRequest(instance_id=inst, data=data, omit_observation=True)
                self.case(klass, "Restore", req, {INVALID}, inst)
            elif which == 1:
                code, resp = self.case(klass, "ImportSnapshot", pb.ImportSnapshotRequest(data=data), {INVALID, EXHAUSTED})
                if code == OK:
                    self.tally.defect("changed", f"{klass}: imported")
            else:
                req = pb.SetGoalRequest(instance_id=inst, goal_snapshot_data=data)
                self.case(klass, "SetGoal", req, {INVALID}, inst)
        elif pick < 0.70 and self.snapshot_bytes:
            data = r.choice(self.snapshot_bytes)
            req = pb.RestoreRequest(instance_id=inst, data=data, omit_observation=r.random() < 0.5)
            self.case("snapshot.valid", "Restore", req, {OK}, inst)
        elif pick < 0.78:
            req = pb.SetGoalRequest(instance_id=inst, goal_observation=self.bad_graph())
            self.case("goal.bad-observation", "SetGoal", req, {INVALID}, inst)
        elif pick < 0.81 and self.graphs:
            req = pb.SetGoalRequest(instance_id=inst, goal_observation=r.choice(self.graphs))
            self.case("goal.valid", "SetGoal", req, {OK}, inst)
            self.case("goal.valid", "CheckGoal", pb.CheckGoalRequest(instance_id=inst), {OK})
        elif pick < 0.90:
            self.lifecycle(inst)
        elif pick < 0.95:
            self.session(inst)
        elif pick < 0.98:
            self.undecodable()
        else:
            self.case("info", "GetActionSpace", pb.GetActionSpaceRequest(), {OK})
            self.case("info", "GetServerInfo", pb.GetServerInfoRequest(), {OK})

    def with_unknown_id(self):
        """(method, request) of any kind that names an id that does not exist."""
        u = self.unknown_id()
        return self.rng.choice(
            [
                ("Step", pb.StepRequest(instance_id=u, action=self.valid_action())),
                ("Observe", pb.ObserveRequest(instance_id=u)),
                ("CloneInstance", pb.CloneInstanceRequest(instance_id=u)),
                ("DestroyInstance", pb.DestroyInstanceRequest(instance_id=u)),
                ("Reset", pb.ResetRequest(instance_id=u, seed=1)),
                ("CreateSnapshot", pb.CreateSnapshotRequest(instance_id=u)),
                ("ExportSnapshot", pb.ExportSnapshotRequest(snapshot_id=u)),
                ("DeleteSnapshot", pb.DeleteSnapshotRequest(snapshot_id=u)),
                ("Restore", pb.RestoreRequest(instance_id=u, snapshot_id=u)),
                ("SetGoal", pb.SetGoalRequest(instance_id=u, goal_snapshot_id=u)),
                ("CheckGoal", pb.CheckGoalRequest(instance_id=u)),
                ("ClearGoal", pb.ClearGoalRequest(instance_id=u)),
            ]
        )

    def lifecycle(self, inst: int):
        """Clones, destroys, resets, server-side snapshots and goal checks: the churn."""
        r = self.rng
        k = r.randrange(7)
        if k == 0:
            code, resp = self.case("lifecycle", "CloneInstance", pb.CloneInstanceRequest(instance_id=inst), {OK, EXHAUSTED})
            if code == OK:
                self.instances.append(resp.instance_id)
        elif k == 1 and len(self.instances) > 1:
            victim = self.instances.pop(r.randrange(len(self.instances)))
            self.case("lifecycle", "DestroyInstance", pb.DestroyInstanceRequest(instance_id=victim), {OK})
        elif k == 2:
            seed = r.choice([0, (1 << 64) - 1, r.randrange(1 << 64)])
            self.case("lifecycle", "Reset", pb.ResetRequest(instance_id=inst, seed=seed, omit_observation=True), {OK})
        elif k == 3:
            code, resp = self.case("lifecycle", "CreateSnapshot", pb.CreateSnapshotRequest(instance_id=inst), {OK, EXHAUSTED})
            if code == OK:
                self.snapshot_ids.append(resp.snapshot_id)
                if len(self.snapshot_ids) > 6:  # keep a few; the others are deleted, not leaked
                    self.call("DeleteSnapshot", pb.DeleteSnapshotRequest(snapshot_id=self.snapshot_ids.pop(0)))
        elif k == 4 and self.snapshot_ids:
            sid = r.choice(self.snapshot_ids)
            self.case("lifecycle", "Restore", pb.RestoreRequest(instance_id=inst, snapshot_id=sid, omit_observation=True), {OK, NOT_FOUND})
        elif k == 5 and self.snapshot_ids:
            sid = self.snapshot_ids.pop(r.randrange(len(self.snapshot_ids)))
            self.case("lifecycle", "DeleteSnapshot", pb.DeleteSnapshotRequest(snapshot_id=sid), {OK, NOT_FOUND})
        else:
            self.case("lifecycle", "CheckGoal", pb.CheckGoalRequest(instance_id=inst), {OK, PRECONDITION})
            self.case("lifecycle", "ClearGoal", pb.ClearGoalRequest(instance_id=inst), {OK})

    def session(self, inst: int):
        """A Session stream of mixed requests; each inner answer is counted under `session.*`."""
        r = self.rng
        requests = []
        for tag in range(r.randrange(1, 16)):
            k = r.randrange(6)
            if k == 0:
                step = pb.StepRequest(instance_id=inst, action=self.valid_action(), omit_observation=True)
                requests.append(pb.SessionRequest(tag=tag, step=step))
            elif k == 1:
                bad = pb.StepRequest(instance_id=inst, omit_observation=True)
                action = self.bad_action()
                if action is not None:
                    bad.action.CopyFrom(action)
                requests.append(pb.SessionRequest(tag=tag, step=bad))
            elif k == 2:
                requests.append(pb.SessionRequest(tag=tag, observe=pb.ObserveRequest(instance_id=r.choice([inst, self.unknown_id()]))))
            elif k == 3:
                _, data = self.bad_snapshot()
                requests.append(pb.SessionRequest(tag=tag, restore=pb.RestoreRequest(instance_id=inst, data=data, omit_observation=True)))
            elif k == 4:
                requests.append(pb.SessionRequest(tag=tag))  # no request at all
            else:
                requests.append(pb.SessionRequest(tag=tag, check_goal=pb.CheckGoalRequest(instance_id=inst)))
        try:
            answers = list(self.stub.Session(iter(requests), timeout=self.hang_s))
        except grpc.RpcError as e:
            self.tally.record("session.stream", e.code().name, {OK})
            return
        self.tally.record("session.stream", OK if len(answers) == len(requests) else "LOST_ANSWERS", {OK})
        for answer in answers:
            kind = answer.WhichOneof("response")
            code = OK if kind != "error" else CODE_NAMES.get(answer.error.code, f"CODE_{answer.error.code}")
            self.tally.record("session.item", code, {OK, INVALID, NOT_FOUND, PRECONDITION})

    def undecodable(self):
        """Bytes that are not the method's protobuf message, sent on a raw channel call."""
        method = self.rng.choice(["Step", "Restore", "BatchStep", "SetGoal", "CreateInstance", "ImportSnapshot"])
        call = self.channel.unary_unary(f"/tal.v1.House/{method}", request_serializer=None, response_deserializer=None)
        data = self.rng.randbytes(self.rng.randrange(1, 200))
        try:
            call(data, timeout=self.hang_s)
            code = OK
        except grpc.RpcError as e:
            code = e.code().name
        # Random bytes may decode as a valid request of the method: any of its codes may come back.
        self.tally.record("codec.undecodable-protobuf", code, {OK, INVALID, INTERNAL, NOT_FOUND, EXHAUSTED, PRECONDITION})

    def run(self):
        """Sends cases until the time is up; an error of the fuzzer itself is reported, not hidden."""
        try:
            while time.monotonic() < self.stop_at:
                self.one()
        except Exception as e:  # noqa: BLE001 - reported as a failure of the run
            with self.tally.lock:
                self.tally.defect("fuzzer_error", f"{type(e).__name__}: {e}")
        finally:
            self.channel.close()


def main(argv: list[str] | None = None) -> int:
    """Runs the fuzzer; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=1.0, help="how long to run (default 1)")
    parser.add_argument("--clients", type=int, default=1, help="concurrent clients, each its own channel (8 for the soak)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the inputs (client k uses seed + k)")
    parser.add_argument("--hang-seconds", type=float, default=30.0, help="a request taking longer counts as a hang")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    parser.add_argument("--out", help="also write the summary (JSON) to this file")
    args = parser.parse_args(argv)
    if args.minutes <= 0 or args.clients < 1:
        parser.error("--minutes must be positive and --clients at least 1")

    key_dir = tempfile.mkdtemp(prefix="tal-fuzz-")
    key_file = os.path.join(key_dir, "snapshot.key")
    with open(key_file, "w") as f:
        f.write(os.urandom(32).hex())
    flags = ["--snapshot-key-file", key_file, "--physics-threads", "2"]
    for name, value in LIMITS.items():
        flags += [f"--{name.replace('_', '-')}", str(value)]
    server = LocalServer(flags=flags)
    pid = server.process.pid
    tally = Tally()
    probe = grpc.insecure_channel(server.address)
    space = house_pb2_grpc.HouseStub(probe).GetActionSpace(pb.GetActionSpaceRequest(), timeout=10)
    started = time.monotonic()
    stop_at = started + args.minutes * 60
    workers = [Worker(server.address, args.seed + k, tally, space, args.hang_seconds, stop_at) for k in range(args.clients)]
    threads = [threading.Thread(target=w.run, daemon=True) for w in workers]
    memory = []  # (seconds, rss KiB)
    for t in threads:
        t.start()
    crashed = None
    while any(t.is_alive() for t in threads):
        if server.process.poll() is not None:
            crashed = server.process.returncode
            break
        memory.append((round(time.monotonic() - started, 1), rss_kib(pid)[0]))
        time.sleep(1.0)
    peak = rss_kib(pid)[1] if crashed is None else None
    for t in threads:
        t.join(timeout=args.hang_seconds + 5)
    if any(t.is_alive() for t in threads):
        tally.defect("hangs", "a client thread did not finish")
    elapsed = time.monotonic() - started
    logs = server.logs()
    server.stop()
    probe.close()

    def median_rss(lo: float, hi: float):
        xs = sorted(m for s, m in memory if lo <= s < hi)
        return xs[len(xs) // 2] if xs else None

    minute = min(60.0, elapsed / 4)
    summary = {
        "minutes": round(elapsed / 60, 2),
        "clients": args.clients,
        "seed": args.seed,
        "cases": tally.cases,
        "cases_per_second": round(tally.cases / elapsed, 1),
        "crashes": 0 if crashed is None else 1,
        "internal": len(tally.defects.get("internal", [])) + tally.defects.get("internal_more", 0),
        "hangs": len(tally.defects.get("hangs", [])) + tally.defects.get("hangs_more", 0),
        "changed": len(tally.defects.get("changed", [])) + tally.defects.get("changed_more", 0),
        "unexpected": len(tally.defects.get("unexpected", [])) + tally.defects.get("unexpected_more", 0),
        "peak_rss_mib": None if peak is None else round(peak / 1024, 1),
        "rss_first_minute_mib": (lambda v: v and round(v / 1024, 1))(median_rss(0, minute)),
        "rss_last_minute_mib": (lambda v: v and round(v / 1024, 1))(median_rss(elapsed - minute, elapsed + 1)),
        "by_class": {k: dict(v) for k, v in sorted(tally.codes.items())},
        "unchanged_after_refusal": {k: {"checked": c, "unchanged": u} for k, (c, u) in sorted(tally.unchanged.items())},
        "defects": {k: v for k, v in tally.defects.items() if v},
    }
    if crashed is not None:
        summary["defects"]["crash"] = [f"tal-server exited with {crashed}", logs[-2000:]]
    if args.out:
        with open(args.out + ".tmp", "w") as f:
            json.dump(summary, f, indent=1)
        os.replace(args.out + ".tmp", args.out)
    if args.json:
        print(json.dumps(summary))
    else:
        print(render(summary))
    bad = summary["crashes"] + summary["internal"] + summary["hangs"] + summary["changed"] + summary["unexpected"]
    bad += len(summary["defects"].get("fuzzer_error", []))
    return 1 if bad else 0


def render(s: dict) -> str:
    """The summary as a Markdown table and a line of totals."""
    rows = ["| input class | status codes (count) | refused, instance unchanged |", "|---|---|---|"]
    for klass, codes in s["by_class"].items():
        cells = ", ".join(f"{c} {n}" for c, n in sorted(codes.items(), key=lambda x: -x[1]))
        u = s["unchanged_after_refusal"].get(klass)
        unchanged = f"{u['unchanged']}/{u['checked']}" if u else "–"
        rows.append(f"| {klass} | {cells} | {unchanged} |")
    totals = (
        f"{s['cases']} cases in {s['minutes']} min ({s['cases_per_second']}/s, {s['clients']} clients): "
        f"{s['crashes']} crashes, {s['internal']} INTERNAL, {s['hangs']} hangs, {s['changed']} changed, "
        f"{s['unexpected']} unexpected; server memory peak {s['peak_rss_mib']} MiB "
        f"(median first minute {s['rss_first_minute_mib']}, last minute {s['rss_last_minute_mib']})"
    )
    defects = "".join(f"\n{k}: {v}" for k, v in s["defects"].items())
    return "\n".join(rows) + "\n\n" + totals + defects


if __name__ == "__main__":
    sys.exit(main())
