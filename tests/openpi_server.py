"""A loopback stand-in for an openpi policy server, to test and try ``OpenPIPolicy`` without a model.

It speaks openpi's websocket protocol (``src/openpi/serving/websocket_policy_server.py``): it
sends its metadata on connect, answers each msgpack-numpy request with ``{"actions": chunk,
"server_timing": {...}}``, and when its policy raises it sends the traceback as a text frame and
closes the connection with code 1011. Its codec is written here, apart from the client's, so
the tests check the client against the wire format rather than against itself.

The default policy's chunk depends only on the prompt (:func:`prompt_actions`), so a test can
compute what steering should give. The server records every request and prompt it received.
It listens on 127.0.0.1 (or ::1) only, on a free port unless given one; websockets and msgpack are
imported when a server starts, so that collecting this module (pytest's doctests) needs neither.
To try the client by hand::

    python tests/openpi_server.py            # serves on 127.0.0.1:8000 until Ctrl-C
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import threading
import traceback
import zlib
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from websockets.sync.server import ServerConnection

HORIZON, ACTION_DIM = 10, 7
LOOPBACK = ("127.0.0.1", "::1")


def prompt_actions(prompt: str, horizon: int = HORIZON, action_dim: int = ACTION_DIM) -> np.ndarray:
    """A chunk (horizon, action_dim), float32, that only ``prompt`` decides: ``""`` gives another one."""
    base = zlib.crc32(prompt.encode()) % 1000 / 1000 - 0.5  # "" -> -0.5
    steps = np.arange(horizon, dtype=np.float32)[:, None] * 0.01
    dims = np.arange(action_dim, dtype=np.float32)[None, :] * 0.001
    return (base + steps + dims).astype(np.float32)


def encode(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return {b"__ndarray__": True, b"data": obj.tobytes(), b"dtype": obj.dtype.str, b"shape": list(obj.shape)}
    if isinstance(obj, np.generic):
        return {b"__npgeneric__": True, b"data": obj.item(), b"dtype": obj.dtype.str}
    raise TypeError(type(obj).__name__)


def decode(obj: dict) -> Any:
    if obj.get(b"__ndarray__"):
        return np.ndarray(buffer=obj[b"data"], dtype=np.dtype(obj[b"dtype"]), shape=tuple(obj[b"shape"]))
    if obj.get(b"__npgeneric__"):
        return np.dtype(obj[b"dtype"]).type(obj[b"data"])
    return obj


class LoopbackServer:
    """An openpi-protocol server in a background thread; ``policy(obs) -> dict with "actions"``.

    Use it as a context manager (or call :meth:`stop`): the thread and its connections end there.
    """

    def __init__(
        self,
        policy: Callable[[dict], dict] | None = None,
        metadata: dict | None = None,
        host: str = "127.0.0.1",
        port: int = 0,
    ):
        if host not in LOOPBACK:
            raise ValueError(f"the test server listens on loopback only: host must be one of {LOOPBACK}, got {host!r}")
        self.policy = policy or (lambda obs: {"actions": prompt_actions(obs["prompt"])})
        self.metadata = {"action_horizon": HORIZON, "name": "loopback"} if metadata is None else metadata
        self.requests: list[dict] = []
        self.connections = 0
        self._lock = threading.Lock()
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        from websockets.sync.server import serve

        self._server = serve(self._handle, host, port, family=family, compression=None, max_size=None)
        self.host, self.port = host, self._server.socket.getsockname()[1]
        self._thread = threading.Thread(target=self._server.serve_forever, name="openpi-loopback", daemon=True)
        self._thread.start()

    @property
    def prompts(self) -> list[str]:
        """The prompt of every request, in order."""
        with self._lock:
            return [r.get("prompt") for r in self.requests]

    def _handle(self, ws: ServerConnection) -> None:
        import msgpack
        from websockets.exceptions import ConnectionClosed
        from websockets.frames import CloseCode

        with self._lock:
            self.connections += 1
        ws.send(msgpack.packb(self.metadata, default=encode))
        while True:
            try:
                obs = msgpack.unpackb(ws.recv(), object_hook=decode)
            except ConnectionClosed:
                return
            with self._lock:
                self.requests.append(obs)
            try:
                reply = dict(self.policy(obs))
            except Exception:  # as openpi's server: the traceback as text, then close
                ws.send(traceback.format_exc())
                ws.close(CloseCode.INTERNAL_ERROR, "Internal server error. Traceback included in previous frame.")
                return
            reply["server_timing"] = {"infer_ms": 0.1}
            try:
                ws.send(msgpack.packb(reply, default=encode))
            except ConnectionClosed:
                return

    def stop(self) -> None:
        """Closes the connections and the listening socket, and joins the thread."""
        self._server.shutdown()
        self._thread.join(timeout=5)

    def __enter__(self) -> LoopbackServer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1", choices=LOOPBACK)
    parser.add_argument("--port", type=int, default=8000)
    args = parser.parse_args()
    with LoopbackServer(host=args.host, port=args.port) as server:
        print(f"serving openpi://{'[::1]' if ':' in server.host else server.host}:{server.port} (Ctrl-C stops)")
        with contextlib.suppress(KeyboardInterrupt):
            threading.Event().wait()


if __name__ == "__main__":
    main()
