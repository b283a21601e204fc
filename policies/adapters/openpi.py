"""OpenPIPolicy: a client for an openpi policy server (pi0, pi0-FAST, pi0.5) that follows
rss-gym's policy protocol (:mod:`rss_gym.policies.protocol`).

openpi serves a policy with ``scripts/serve_policy.py`` over a websocket: on connect the server
sends its metadata; then every request, a msgpack-packed observation dict, gets one reply, a
packed dict holding ``"actions"`` (an action chunk, horizon H x action dim A) and
``"server_timing"``. NumPy arrays travel as openpi's msgpack-numpy maps (``b"__ndarray__"``,
``b"data"``, ``b"dtype"``, ``b"shape"``; numpy scalars as ``b"__npgeneric__"``, ``b"data"``,
``b"dtype"``). A reply that is a text frame instead is the server's traceback: the server failed
on the request, and closes the connection after it. This module speaks that protocol with
``websockets`` and ``msgpack`` itself (``pip install 'rss-gym[openpi]'``) rather than through
``openpi-client``, whose releases pin numpy < 2.

**Keys.** Each rss-gym observation key is sent under the server key a small table names; the
default, :data:`LIBERO_KEYS`, is the one of openpi's LIBERO example (``image`` ->
``observation/image``, ``wrist_image`` -> ``observation/wrist_image``, ``state`` ->
``observation/state``, the instruction -> ``prompt``). ``keys=`` replaces it for servers whose
input transforms read other keys (DROID's, ALOHA's or your own fine-tune's).

**Batches and chunks.** A call with N rows sends N requests, one per row, and returns the
chunks as one float32 array (N, H, A), which rss-gym executes open loop. ``execute=k`` keeps the
first k actions of each chunk, so the server is asked again after k steps: openpi's LIBERO
example replans every 5 steps of its 10-step chunks (``execute=5``).

**Steering.** :class:`~rss_gym.wrappers.ResidualSteering` doubles the batch (the instructions,
then the nulls) and combines ``null + gamma * (cond - null)``; here the null branch is simply a
second request per row whose prompt is ``null_instruction`` (``""`` by default, what the paper's
RSS code sends for the null). Steering an openpi server combines the final action chunks, not
each denoising step: the server runs its sampler's loop internally. Steering every step
(per-step RAS) needs the sampler in-process, as with the LeRobot adapter or rss-gym's flow head.

Usage, with a server running (``uv run scripts/serve_policy.py --env LIBERO`` in openpi; for a
loopback test server, ``python tests/openpi_server.py``):

>>> from rss_gym.wrappers import ResidualSteering
>>> policy = parse_openpi_source("openpi://127.0.0.1:8000?execute=5")  # doctest: +SKIP
>>> policy.metadata  # doctest: +SKIP
{...}
>>> chunks = ResidualSteering(policy, gamma=1.5)(batch)  # doctest: +SKIP

A source that is not an openpi address is refused before anything connects:

>>> parse_openpi_source("http://127.0.0.1:8000")
Traceback (most recent call last):
    ...
ValueError: bad openpi source 'http://127.0.0.1:8000': scheme 'http'; expected openpi://HOST:PORT[?execute=K&...]
"""

from __future__ import annotations

import contextlib
import importlib
import ipaddress
import time
from collections.abc import Mapping
from typing import Any
from urllib.parse import parse_qsl, urlsplit

import numpy as np

__all__ = [
    "DEFAULT_PORT",
    "LIBERO_KEYS",
    "OpenPIPolicy",
    "OpenPIServerError",
    "is_openpi_source",
    "pack",
    "parse_openpi_source",
    "unpack",
]

#: The key table of openpi's LIBERO example (``examples/libero/main.py``): rss-gym observation key
#: -> the key the server reads; ``"instruction"`` names the prompt's key.
LIBERO_KEYS: dict[str, str] = {
    "image": "observation/image",
    "wrist_image": "observation/wrist_image",
    "state": "observation/state",
    "instruction": "prompt",
}

#: The port ``scripts/serve_policy.py`` listens on unless told otherwise.
DEFAULT_PORT = 8000

SCHEME = "openpi"
#: What a source looks like, for error messages.
SOURCE_FORM = "openpi://HOST:PORT[?execute=K&...]"
#: The query options of a source, each parsed into :class:`OpenPIPolicy`'s keyword of the same name.
SOURCE_OPTIONS = ("execute", "image_size", "timeout", "wait", "null_instruction")

_INSTALL = "pip install 'rss-gym[openpi]' (websockets and msgpack)"


class OpenPIServerError(RuntimeError):
    """The openpi server failed on a request; the message holds the traceback it sent."""


# ---- msgpack-numpy, as openpi_client.msgpack_numpy encodes it ------------------------------


def _encode(obj: Any) -> Any:
    """msgpack's ``default`` hook: a numpy array or scalar as openpi's msgpack-numpy map."""
    if isinstance(obj, np.ndarray | np.generic) and obj.dtype.kind in "VOc":
        raise TypeError(
            f"cannot send a numpy value of dtype {obj.dtype} to an openpi server; valid: bool, int, float, str"
        )
    if isinstance(obj, np.ndarray):
        return {b"__ndarray__": True, b"data": obj.tobytes(), b"dtype": obj.dtype.str, b"shape": obj.shape}
    if isinstance(obj, np.generic):
        return {b"__npgeneric__": True, b"data": obj.item(), b"dtype": obj.dtype.str}
    raise TypeError(f"cannot send a value of type {type(obj).__name__} to an openpi server")


def _decode(obj: dict) -> Any:
    """msgpack's ``object_hook``: openpi's msgpack-numpy maps back to numpy values."""
    if b"__ndarray__" in obj:
        return np.frombuffer(obj[b"data"], dtype=np.dtype(obj[b"dtype"])).reshape(obj[b"shape"])
    if b"__npgeneric__" in obj:
        return np.dtype(obj[b"dtype"]).type(obj[b"data"])
    return obj


def pack(obj: Any) -> bytes:
    """``obj`` (dicts, lists, numbers, strings, numpy arrays and scalars) as openpi's wire bytes."""
    msgpack = _require("msgpack")
    return msgpack.packb(obj, default=_encode)


def unpack(data: bytes) -> Any:
    """openpi's wire bytes back to Python and numpy values (arrays read-only)."""
    msgpack = _require("msgpack")
    return msgpack.unpackb(data, object_hook=_decode)


def _require(name: str) -> Any:
    """The module ``name`` of the client's optional dependencies, or an ImportError saying how to get it."""
    try:
        return importlib.import_module(name)
    except ImportError:
        raise ImportError(f"the openpi client needs {name!r}: {_INSTALL}") from None


# ---- the policy ----------------------------------------------------------------------------


class OpenPIPolicy:
    """A policy served by an openpi websocket server, as an rss-gym policy (numpy in, numpy out).

    Args:
        host: the server's host name or address (an IPv6 address with or without brackets).
        port: the server's port.
        keys: rss-gym observation key -> server key (default :data:`LIBERO_KEYS`); its
            ``"instruction"`` entry names the prompt's key, ``"prompt"`` when left out.
        execute: how many actions of each chunk to execute before asking again (default: all).
        null_instruction: the prompt of steering's null branch.
        image_size: when given, images ((N, H, W, 3) arrays) are resized with padding to this
            square size before they are sent, as openpi's LIBERO example does (224); the server
            resizes them to its model's size either way.
        timeout: seconds to wait for the connection and for each reply (None: no limit). The
            first request may be slow while the server compiles its model.
        wait: seconds to keep retrying while the server refuses connections (still starting).

    The connection opens here (and again on the next call after the server closed it).
    ``reset(slot)`` has nothing to clear: openpi servers keep no state between requests.
    """

    inputs = "numpy"

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
        *,
        keys: Mapping[str, str] | None = None,
        execute: int | None = None,
        null_instruction: str = "",
        image_size: int | None = None,
        timeout: float | None = 120.0,
        wait: float = 0.0,
    ):
        if not isinstance(host, str):
            raise TypeError(f"host must be a str (a host name or address), got {type(host).__name__}")
        if not host.strip("[]"):
            raise ValueError(f"host must be a host name or address, got {host!r}")
        self.host = host.strip("[]")
        self.port = _positive_int("port", port)
        if self.port > 65535:
            raise ValueError(f"port must be in 1..65535, got {port!r}")
        self.keys = _key_table(LIBERO_KEYS if keys is None else keys)
        self.obs_keys = tuple(k for k in self.keys if k != "instruction")
        self.execute = None if execute is None else _positive_int("execute", execute)
        if not isinstance(null_instruction, str):
            raise TypeError(f"null_instruction must be a str, got {type(null_instruction).__name__}")
        self.null_instruction = null_instruction
        self.image_size = None if image_size is None else _positive_int("image_size", image_size)
        self.timeout = None if timeout is None else _positive_number("timeout", timeout)
        self.wait = 0.0 if not wait else _positive_number("wait", wait)
        #: the ``"server_timing"`` of each row of the last call (empty dicts when the server sent none)
        self.server_timing: list[dict] = []
        self._ws: Any = None
        self._closing = contextlib.ExitStack()  # closes the open connection
        self._metadata: dict = {}
        self._connect()

    # ---- the protocol ----

    def __call__(self, batch: Mapping[str, Any]) -> np.ndarray:
        """The action chunks (N, H, A), float32, of the N rows of ``batch``: one request per row."""
        instructions = batch.get("instruction")
        if isinstance(instructions, str) or not isinstance(instructions, list | tuple | np.ndarray):
            raise TypeError(
                f"batch['instruction'] must be a list of N strings, got {type(instructions).__name__}; "
                f"the batch has keys {sorted(batch)}"
            )
        n = len(instructions)
        arrays = {key: self._column(batch, key, n) for key in self.obs_keys}
        prompt_key = self.keys["instruction"]
        chunks, timing = [], []
        for i in range(n):
            obs = {self.keys[key]: a[i] for key, a in arrays.items()}
            obs[prompt_key] = str(instructions[i])
            reply = self._infer(obs)
            chunks.append(self._chunk(reply, i))
            timing.append(dict(reply.get("server_timing") or {}))
        self.server_timing = timing
        if not chunks:
            return np.zeros((0, 0, 0), np.float32)
        shapes = {c.shape for c in chunks}
        if len(shapes) > 1:
            raise ValueError(
                f"the openpi server at {self.address} answered rows with chunks of different shapes "
                f"{[c.shape for c in chunks]}; every row needs the same (horizon, action_dim)"
            )
        out = np.stack(chunks).astype(np.float32, copy=False)
        if self.execute is not None:
            if out.shape[1] < self.execute:
                raise ValueError(
                    f"execute={self.execute}, but the openpi server at {self.address} answers chunks of "
                    f"{out.shape[1]} actions; use execute <= {out.shape[1]}"
                )
            out = out[:, : self.execute]
        return out

    def reset(self, slot: int) -> None:
        """Nothing to clear: an openpi server answers each request on its own."""

    @property
    def metadata(self) -> dict:
        """The metadata the server sent on connect (its policy's, e.g. the action horizon)."""
        return self._metadata

    @property
    def address(self) -> str:
        """``HOST:PORT``, an IPv6 address in brackets."""
        return f"[{self.host}]:{self.port}" if ":" in self.host else f"{self.host}:{self.port}"

    @classmethod
    def from_source(cls, source: str, **kwargs: Any) -> OpenPIPolicy:
        """The policy of an ``openpi://HOST:PORT?...`` source (see :func:`parse_openpi_source`)."""
        return parse_openpi_source(source, **kwargs)

    def close(self) -> None:
        """Closes the connection (the next call opens a new one)."""
        self._ws = None
        self._closing.close()

    def __enter__(self) -> OpenPIPolicy:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        options = "".join(
            f", {name}={getattr(self, name)!r}"
            for name, default in (("execute", None), ("image_size", None))
            if getattr(self, name) != default
        )
        return f"OpenPIPolicy({self.host!r}, {self.port}{options})"

    # ---- requests ----

    def _column(self, batch: Mapping[str, Any], key: str, n: int) -> np.ndarray:
        if key not in batch:
            raise ValueError(
                f"the key table sends observation {key!r} as {self.keys[key]!r}, but the batch has no {key!r}; "
                f"the batch has {sorted(batch)}: pass keys= (rss-gym key -> server key) to send others"
            )
        a = np.asarray(batch[key])
        if a.ndim == 0 or a.shape[0] != n:
            raise ValueError(f"batch[{key!r}] has shape {a.shape}, but the batch has {n} instructions")
        if self.image_size is not None and a.ndim == 4 and a.shape[-1] == 3:
            a = np.stack([_resize_with_pad(im, self.image_size) for im in a]) if n else a
        return a

    def _chunk(self, reply: Any, row: int) -> np.ndarray:
        if not isinstance(reply, Mapping) or "actions" not in reply:
            got = sorted(reply) if isinstance(reply, Mapping) else type(reply).__name__
            raise ValueError(f"the openpi server at {self.address} answered row {row} without 'actions': got {got}")
        actions = np.asarray(reply["actions"])
        if actions.ndim == 1:  # a single action
            actions = actions[None]
        if actions.ndim != 2 or not np.issubdtype(actions.dtype, np.number) or actions.size == 0:
            raise ValueError(
                f"the openpi server at {self.address} answered row {row} with actions of shape {actions.shape} "
                f"and dtype {actions.dtype}; expected a chunk (horizon, action_dim) of numbers"
            )
        return actions

    def _infer(self, obs: dict) -> Any:
        """One request and its reply."""
        if self._ws is None:
            self._connect()
        closed = _require("websockets.exceptions").ConnectionClosed
        try:
            self._ws.send(pack(obs))
            reply = self._ws.recv(timeout=self.timeout)
        except TimeoutError:
            self.close()  # a late reply would answer the next request
            raise TimeoutError(
                f"the openpi server at {self.address} sent no reply within {self.timeout} s; "
                "raise timeout= if its model is slow (the first request compiles it)"
            ) from None
        except closed as e:
            self.close()
            raise ConnectionError(f"the openpi server at {self.address} closed the connection ({e})") from None
        if isinstance(reply, str):  # a text frame: the server's traceback, then it closes
            self.close()
            raise OpenPIServerError(f"the openpi server at {self.address} failed on the request:\n{reply}")
        return unpack(reply)

    def _connect(self) -> None:
        """Opens the connection and reads the server's metadata."""
        errors = _require("websockets.exceptions")
        connect = _require("websockets.sync.client").connect
        uri = f"ws://{self.address}"
        proxy = None if _is_loopback(self.host) else True  # loopback traffic bypasses any system proxy
        deadline = time.monotonic() + self.wait
        stack = contextlib.ExitStack()  # connect()'s documented form is a context manager
        while True:
            try:
                ws = stack.enter_context(
                    connect(uri, compression=None, max_size=None, open_timeout=self.timeout, proxy=proxy)
                )
                break
            except ConnectionRefusedError as e:
                if time.monotonic() < deadline:
                    time.sleep(min(1.0, max(0.0, deadline - time.monotonic())))
                    continue
                raise self._unreachable(f"connection refused: {e}") from None
            except TimeoutError:
                raise self._unreachable(f"no handshake within {self.timeout} s") from None
            except (OSError, errors.InvalidHandshake, errors.InvalidURI) as e:
                raise self._unreachable(f"{type(e).__name__}: {e}") from None
        try:
            metadata = self._read_metadata(ws, errors.ConnectionClosed)
        except BaseException:
            stack.close()
            raise
        self._ws, self._metadata, self._closing = ws, metadata, stack

    def _read_metadata(self, ws: Any, closed: type[Exception]) -> dict:
        """The metadata message the server sends first."""
        try:
            first = ws.recv(timeout=self.timeout)
        except TimeoutError:
            raise self._unreachable(f"connected, but no metadata within {self.timeout} s") from None
        except closed as e:
            raise self._unreachable(f"connected, but the server closed the connection ({e})") from None
        if isinstance(first, str):
            raise OpenPIServerError(f"the openpi server at {self.address} sent an error instead of metadata:\n{first}")
        metadata = unpack(first)
        if not isinstance(metadata, Mapping):
            raise ValueError(
                f"the server at {self.address} sent {type(metadata).__name__} as its metadata, not a dict: "
                "is it an openpi policy server?"
            )
        return dict(metadata)

    def _unreachable(self, reason: str) -> ConnectionError:
        return ConnectionError(
            f"no openpi policy server at ws://{self.address} ({reason}): start one (in openpi, "
            f"`uv run scripts/serve_policy.py --env LIBERO` listens on port {DEFAULT_PORT}) or give the host and "
            "port it listens on"
        )


# ---- sources -------------------------------------------------------------------------------


def is_openpi_source(source: str) -> bool:
    """Whether ``source`` names an openpi server (``openpi://...``)."""
    return isinstance(source, str) and source.lower().startswith(f"{SCHEME}://")


def parse_openpi_source(source: str, **kwargs: Any) -> OpenPIPolicy:
    """The :class:`OpenPIPolicy` of ``openpi://HOST[:PORT][?execute=K&image_size=S&timeout=T&wait=W&null_instruction=N]``.

    The port defaults to 8000; an IPv6 host goes in brackets (``openpi://[::1]:8000``). Keyword
    arguments (``keys=``, ...) are passed to :class:`OpenPIPolicy` and win over the query.
    """

    def bad(why: str) -> ValueError:
        return ValueError(f"bad openpi source {source!r}: {why}; expected {SOURCE_FORM}")

    if not isinstance(source, str):
        raise TypeError(f"an openpi source is a str like {SOURCE_FORM}, got {type(source).__name__}")
    parts = urlsplit(source.strip())
    if parts.scheme.lower() != SCHEME:
        raise bad(f"scheme {parts.scheme!r}" if parts.scheme else "no scheme")
    if parts.path not in ("", "/") or parts.fragment or parts.username or parts.password:
        raise bad("only a host, a port and options go in it")
    if parts.netloc.count(":") > 1 and "[" not in parts.netloc:
        raise bad("an IPv6 host goes in brackets, like openpi://[::1]:8000")
    host = parts.hostname
    if not host:
        raise bad("no host")
    try:
        port = parts.port
    except ValueError:
        port = None
    if port == 0 or (port is None and parts.netloc.rpartition("]")[2].count(":")):
        raise bad(f"port {parts.netloc.rpartition(':')[2]!r} is not a number in 1..65535")
    options: dict[str, Any] = {}
    for name, value in parse_qsl(parts.query, keep_blank_values=True):
        if name not in SOURCE_OPTIONS:
            raise bad(f"unknown option {name!r} (valid: {', '.join(SOURCE_OPTIONS)})")
        if name == "null_instruction":
            options[name] = value
            continue
        if name == "timeout" and value.lower() == "none":
            options[name] = None
            continue
        try:
            options[name] = int(value) if name in ("execute", "image_size") else float(value)
        except ValueError:
            kind = "an int" if name in ("execute", "image_size") else "a number"
            raise bad(f"{name}={value!r} is not {kind}") from None
    return OpenPIPolicy(host, DEFAULT_PORT if port is None else port, **{**options, **kwargs})


# ---- helpers -------------------------------------------------------------------------------


def _key_table(keys: Mapping[str, str]) -> dict[str, str]:
    if not isinstance(keys, Mapping):
        raise TypeError(f"keys must be a dict of rss-gym key -> server key, got {type(keys).__name__}")
    table = dict(keys)
    for k, v in table.items():
        if not isinstance(k, str) or not isinstance(v, str) or not v:
            raise TypeError(f"keys must map str to a non-empty str, got {k!r}: {v!r}")
    table.setdefault("instruction", "prompt")
    sent = list(table.values())
    twice = sorted({v for v in sent if sent.count(v) > 1})
    if twice:
        raise ValueError(f"keys sends two observations as {twice}: each server key can take one ({table})")
    return table


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be a positive int, got {value!r}")
    if value < 1:
        raise ValueError(f"{name} must be a positive int, got {value!r}")
    return int(value)


def _positive_number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{name} must be a positive number of seconds, got {value!r}")
    if not value > 0 or value == float("inf"):
        raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
    return float(value)


def _is_loopback(host: str) -> bool:
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _resize_with_pad(image: np.ndarray, size: int) -> np.ndarray:
    """``image`` (H, W, C) scaled to fit ``size`` x ``size`` without distortion, centred on zeros
    (as openpi_client.image_tools.resize_with_pad does, bilinear)."""
    import cv2

    h, w = image.shape[:2]
    if (h, w) == (size, size):
        return image
    ratio = max(w / size, h / size)
    rh, rw = max(1, int(h / ratio)), max(1, int(w / ratio))
    resized = cv2.resize(np.ascontiguousarray(image), (rw, rh), interpolation=cv2.INTER_LINEAR)
    out = np.zeros((size, size, *image.shape[2:]), image.dtype)
    top, left = (size - rh) // 2, (size - rw) // 2
    out[top : top + rh, left : left + rw] = resized.reshape(rh, rw, *image.shape[2:])
    return out
