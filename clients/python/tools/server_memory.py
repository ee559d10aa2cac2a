"""What one live instance and one server-side snapshot cost tal-server in resident memory.

Starts the built ``tal-server`` (``TAL_SERVER_BIN``), makes 20 instances and steps each once
(so they hold contacts, as instances in use do), then clones ``--count`` instances and takes
``--count`` server-side snapshots, reading the server's resident memory (``/proc``) before and
after each. Prints KiB per instance and per snapshot: the figures the README's memory budget
is sized by.
"""

from __future__ import annotations

import argparse

import grpc
from fuzz_server import rss_kib

from tal_gym._proto import house_pb2 as pb
from tal_gym._proto import house_pb2_grpc, scene_pb2
from tal_gym.connection import LocalServer


def main(argv: list[str] | None = None) -> None:
    """Measures and prints the per-instance and per-snapshot memory."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=1000, help="instances and snapshots to add (default 1000)")
    args = parser.parse_args(argv)
    n = args.count
    server = LocalServer(flags=["--max-instances", str(n + 100), "--max-snapshots", str(n + 100)])
    channel = grpc.insecure_channel(server.address)
    stub = house_pb2_grpc.HouseStub(channel)
    try:
        seeds = range(20)
        ids = [stub.CreateInstance(pb.CreateInstanceRequest(seed=s, omit_observation=True)).instance_id for s in seeds]
        action = scene_pb2.ActionRef(text="pickNplaceAonB(book, table2)")
        for i in ids:
            stub.Step(pb.StepRequest(instance_id=i, action=action, omit_observation=True))
        base = rss_kib(server.process.pid)[0]
        for k in range(n):
            stub.CloneInstance(pb.CloneInstanceRequest(instance_id=ids[k % len(ids)]))
        with_instances = rss_kib(server.process.pid)[0]
        for k in range(n):
            stub.CreateSnapshot(pb.CreateSnapshotRequest(instance_id=ids[k % len(ids)]))
        with_snapshots = rss_kib(server.process.pid)[0]
    finally:
        channel.close()
        server.stop()
    print(
        f"per instance {(with_instances - base) / n:.0f} KiB, per snapshot {(with_snapshots - with_instances) / n:.0f} KiB "
        f"({n} of each; the server started at {base / 1024:.0f} MiB)"
    )


if __name__ == "__main__":
    main()
