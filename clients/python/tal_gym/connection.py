"""One connection to a tal-server: the channel, the token, and (when no address is given) a
local ``tal-server`` process started on a free port and stopped when the last user closes.

Server errors become :class:`ServerError` carrying the server's code and message.
"""

from __future__ import annotations

import os
import select
import shutil
import subprocess
import tempfile
import threading

import grpc

from ._proto import house_pb2 as pb
from ._proto import house_pb2_grpc

#: How long to wait for a server to answer (or a local one to start) before giving up.
CONNECT_TIMEOUT_S = 10.0
#: Largest message either way (the server's default limit).
MAX_MESSAGE_BYTES = 64 << 20


class ServerError(RuntimeError):
    """A request the server refused or failed: ``code`` is the gRPC status code name
    (``"INVALID_ARGUMENT"``, ``"NOT_FOUND"``, ...), ``message`` the server's explanation.
    """

    def __init__(self, code: str, message: str, method: str):
        super().__init__(f"{method}: {code}: {message}")
        self.code = code
        self.message = message
        self.method = method


def _server_binary() -> str:
    path = os.environ.get("TAL_SERVER_BIN") or shutil.which("tal-server")
    if not path:
        raise FileNotFoundError(
            "no tal-server to start: set TAL_SERVER_BIN to the binary (cargo build --release -p tal-server "
            "builds target/release/tal-server), put it on the PATH, or pass address= to connect to a running server"
        )
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"TAL_SERVER_BIN={path} is not an executable file")
    return path


def tls_credentials(tls: bool | str) -> grpc.ChannelCredentials:
    """TLS credentials trusting the system's roots (``True``) or the CA in a PEM file (its path)."""
    if tls is True:
        return grpc.ssl_channel_credentials()
    try:
        with open(tls, "rb") as f:
            return grpc.ssl_channel_credentials(root_certificates=f.read())
    except OSError as e:
        raise FileNotFoundError(f"tls={tls!r}: cannot read the CA certificate: {e.strerror}") from None


class LocalServer:
    """A ``tal-server`` child process on a free loopback port; ``flags`` are passed on (e.g.
    ``["--snapshot-key-file", path]``).
    """

    def __init__(self, timeout_s: float = CONNECT_TIMEOUT_S, flags: tuple[str, ...] | list[str] = ()):
        binary = _server_binary()
        self._log = tempfile.TemporaryFile()
        self.process = subprocess.Popen(
            [binary, "--addr", "127.0.0.1:0", *flags], stdout=subprocess.PIPE, stderr=self._log, stdin=subprocess.DEVNULL
        )
        # The first line on stdout is the bound address.
        ready, _, _ = select.select([self.process.stdout], [], [], timeout_s)
        line = self.process.stdout.readline().decode().strip() if ready else ""
        if not line:
            self.stop()
            raise ConnectionError(f"{binary} did not print its address within {timeout_s:.0f} s:\n{self.logs()}")
        self.address = line

    def logs(self) -> str:
        """Everything the server wrote to stdout and stderr so far."""
        self._log.seek(0)
        return self._log.read().decode(errors="replace")

    def stop(self) -> None:
        """Stops the server (terminates it, then kills it if it does not exit)."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stdout:
            self.process.stdout.close()


class Connection:
    """A channel to a tal-server, shared by every env that uses it (clones included) and closed
    with the last of them. Without ``address`` it starts a local server.
    """

    def __init__(
        self,
        address: str | None = None,
        token: str | None = None,
        timeout_s: float = CONNECT_TIMEOUT_S,
        tls: bool | str = False,
    ):
        self.local = LocalServer(timeout_s) if address is None else None
        self.address = address if address is not None else self.local.address
        self._metadata = (("authorization", f"Bearer {token}"),) if token else ()
        options = [("grpc.max_receive_message_length", MAX_MESSAGE_BYTES), ("grpc.max_send_message_length", MAX_MESSAGE_BYTES)]
        if tls:
            self.channel = grpc.secure_channel(self.address, tls_credentials(tls), options=options)
        else:
            self.channel = grpc.insecure_channel(self.address, options=options)
        try:
            grpc.channel_ready_future(self.channel).result(timeout=timeout_s)
        except grpc.FutureTimeoutError:
            self._shutdown()
            raise ConnectionError(f"no tal-server answers at {self.address} (waited {timeout_s:.0f} s)") from None
        self.stub = house_pb2_grpc.HouseStub(self.channel)
        self._users = 0
        self._lock = threading.Lock()
        info = self.call("GetServerInfo", pb.GetServerInfoRequest())
        space = self.call("GetActionSpace", pb.GetActionSpaceRequest())
        self.node_names = list(info.node_names)
        self.state_names = list(info.state_names)
        #: The executable actions, by position (the env's action index) and by text.
        self.actions = list(space.actions)
        self.action_ids = [a.id for a in self.actions]
        self.index_of_text = {a.text: i for i, a in enumerate(self.actions)}

    def call(self, method: str, request):
        """Calls an RPC; a refusal is raised as :class:`ServerError` with the server's message."""
        try:
            return getattr(self.stub, method)(request, metadata=self._metadata)
        except grpc.RpcError as e:
            raise ServerError(e.code().name, e.details() or "", method) from None

    def acquire(self) -> "Connection":
        """Counts one more user of this connection; returns it."""
        with self._lock:
            self._users += 1
        return self

    def release(self) -> None:
        """Counts one user less; the last one closes the channel (and a local server)."""
        with self._lock:
            self._users -= 1
            last = self._users <= 0
        if last:
            self._shutdown()

    def _shutdown(self) -> None:
        self.channel.close()
        if self.local is not None:
            self.local.stop()
            self.local = None
