"""OpenPIPolicy against a real websocket server on loopback speaking openpi's protocol."""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import numpy as np
import pytest

pytest.importorskip("websockets")
msgpack = pytest.importorskip("msgpack")

from openpi_server import ACTION_DIM, HORIZON, LoopbackServer, decode, encode, prompt_actions  # noqa: E402

from rss_gym.policies.adapters.openpi import (  # noqa: E402
    LIBERO_KEYS,
    OpenPIPolicy,
    OpenPIServerError,
    is_openpi_source,
    pack,
    parse_openpi_source,
    unpack,
)
from rss_gym.policies.protocol import EpisodicPolicy, policy_inputs  # noqa: E402

INSTRUCTIONS = ["put the bowl on the plate", "open the drawer"]


def _ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False


def make_batch(n: int = 2, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    return {
        "instruction": INSTRUCTIONS[:n],
        "image": rng.integers(0, 256, (n, 8, 12, 3), dtype=np.uint8),
        "wrist_image": rng.integers(0, 256, (n, 8, 12, 3), dtype=np.uint8),
        "state": rng.standard_normal((n, 8)),
        "robot0_eef_pos": rng.standard_normal((n, 3)).astype(np.float32),
        "slot": np.arange(n),
    }


@pytest.fixture(autouse=True)
def no_threads_left():
    """Every test ends its servers and connections: no thread it started outlives it."""
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + 2

    def started() -> set[threading.Thread]:  # tqdm's monitor is tqdm's own, once per process
        return {t for t in threading.enumerate() if t.name != "tqdm_monitor"} - before

    while (left := started()) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not left, f"threads left running: {sorted(t.name for t in left)}"


@pytest.fixture
def server():
    s = LoopbackServer()
    yield s
    s.stop()


@pytest.fixture
def client(server):
    with OpenPIPolicy("127.0.0.1", server.port, timeout=5) as policy:
        yield policy


@contextlib.contextmanager
def serving(policy=None, **kwargs):
    """A loopback server answering with ``policy`` and a client of it: ``(server, client)``."""
    with LoopbackServer(policy) as server, OpenPIPolicy(port=server.port, timeout=5, **kwargs) as client:
        yield server, client


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ---- round trips ---------------------------------------------------------------------------


def test_round_trip_of_actions_and_metadata(server, client):
    out = client(make_batch())
    assert isinstance(out, np.ndarray) and out.dtype == np.float32 and out.shape == (2, HORIZON, ACTION_DIM)
    for row, instruction in zip(out, INSTRUCTIONS, strict=True):
        np.testing.assert_array_equal(row, prompt_actions(instruction))
    assert client.metadata == server.metadata
    assert [t["infer_ms"] for t in client.server_timing] == [0.1, 0.1]
    assert server.prompts == INSTRUCTIONS and server.connections == 1


def test_follows_the_protocol(client):
    assert isinstance(client, EpisodicPolicy) and policy_inputs(client) == "numpy"
    assert client.obs_keys == ("image", "wrist_image", "state") and client.null_instruction == ""
    client.reset(0)
    assert "127.0.0.1" in repr(client)


def test_default_libero_keys_reach_the_server_with_the_rows_arrays(server, client):
    batch = make_batch()
    client(batch)
    assert len(server.requests) == 2
    for i, request in enumerate(server.requests):
        assert set(request) == set(LIBERO_KEYS.values())  # no "slot", nor keys the table does not name
        for rss_key in ("image", "wrist_image", "state"):
            got, want = request[LIBERO_KEYS[rss_key]], batch[rss_key][i]
            assert got.dtype == want.dtype and got.shape == want.shape
            np.testing.assert_array_equal(got, want)
        assert request["prompt"] == INSTRUCTIONS[i]


def test_a_custom_key_table_replaces_the_default():
    keys = {"image": "observation/exterior_image_1_left", "robot0_eef_pos": "observation/joint_position"}
    with serving(lambda obs: {"actions": prompt_actions(obs["prompt"], 4, 2)}, keys=keys) as (server, policy):
        batch = make_batch()
        del batch["wrist_image"], batch["state"]
        out = policy(batch)
    assert out.shape == (2, 4, 2)
    assert set(server.requests[1]) == {"observation/exterior_image_1_left", "observation/joint_position", "prompt"}
    np.testing.assert_array_equal(server.requests[1]["observation/joint_position"], batch["robot0_eef_pos"][1])

    table = {"state": "state", "instruction": "task"}
    with serving(lambda obs: {"actions": prompt_actions(obs["task"])}, keys=table) as (server, policy):
        policy(make_batch())
    assert [r["task"] for r in server.requests] == INSTRUCTIONS and set(server.requests[0]) == {"state", "task"}


def test_a_missing_observation_key_is_named_with_the_batchs_keys(server, client):
    batch = make_batch()
    del batch["wrist_image"]
    with pytest.raises(ValueError, match=r"'wrist_image'.*'observation/wrist_image'.*\['image', 'instruction'"):
        client(batch)
    assert server.requests == []
    with pytest.raises(ValueError, match=r"shape \(3, 8\).*2 instructions"):
        client({**make_batch(), "state": np.zeros((3, 8))})
    with pytest.raises(TypeError, match="list of N strings"):
        client({**make_batch(), "instruction": "one string"})


def test_execute_keeps_the_first_actions_of_each_chunk(server):
    with OpenPIPolicy(port=server.port, execute=5, timeout=5) as policy:
        out = policy(make_batch())
    assert out.shape == (2, 5, ACTION_DIM)
    np.testing.assert_array_equal(out[1], prompt_actions(INSTRUCTIONS[1])[:5])
    too_many = pytest.raises(ValueError, match=f"execute={HORIZON + 1}.*chunks of {HORIZON} actions")
    with OpenPIPolicy(port=server.port, execute=HORIZON + 1, timeout=5) as policy, too_many:
        policy(make_batch())


def test_rows_answered_with_different_chunk_shapes_are_an_error():
    different = pytest.raises(ValueError, match="chunks of different shapes")
    with serving(lambda obs: {"actions": np.zeros((len(obs["prompt"]), 3))}) as (_, policy), different:
        policy(make_batch())
    unnamed = pytest.raises(ValueError, match=r"without 'actions': got \['action', 'server_timing'\]")
    with serving(lambda obs: {"action": np.zeros((2, 3))}) as (_, policy), unnamed:
        policy(make_batch())


def test_image_size_resizes_images_with_padding(server):
    with OpenPIPolicy(port=server.port, image_size=6, timeout=5) as policy:
        policy(make_batch())
    image = server.requests[0]["observation/image"]
    assert image.shape == (6, 6, 3) and image.dtype == np.uint8
    assert not image[0].any() and not image[-1].any()  # 8 x 12 scaled to 4 x 6, centred: a zero row each side
    assert server.requests[0]["observation/state"].shape == (8,)


# ---- the codec -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value",
    [
        np.arange(24, dtype=np.uint8).reshape(2, 3, 4),
        np.array([[1.5, -2.0]], dtype=np.float32),
        np.array([1, 2, 3], dtype=np.int16),
        np.array([True, False]),
        np.array(3.25),
        np.array(["asdf", "qw"]),
        np.arange(12.0).reshape(3, 4)[:, ::2],  # not contiguous
        np.float32(1.5),
        np.bool_(True),
        np.int64(7),
    ],
    ids=lambda v: f"{type(v).__name__}-{v.dtype}-{np.shape(v)}",
)
def test_msgpack_numpy_keeps_dtype_and_shape(value):
    for decoded in (unpack(pack({"x": value}))["x"], msgpack.unpackb(pack({"x": value}), object_hook=decode)["x"]):
        assert type(decoded) is type(value) and decoded.dtype == value.dtype and np.shape(decoded) == np.shape(value)
        np.testing.assert_array_equal(decoded, value)
    np.testing.assert_array_equal(unpack(msgpack.packb(value, default=encode)), value)


def test_the_wire_format_is_openpis_msgpack_numpy():
    raw = msgpack.unpackb(pack({"a": np.zeros((2, 3), np.float32), "s": np.int32(4)}))
    assert raw["a"] == {b"__ndarray__": True, b"data": bytes(24), b"dtype": "<f4", b"shape": [2, 3]}
    assert raw["s"] == {b"__npgeneric__": True, b"data": 4, b"dtype": "<i4"}
    with pytest.raises(TypeError, match="dtype object"):
        pack({"x": np.array([None])})


@pytest.mark.parametrize("dtype", [np.uint8, np.int32, np.float16, np.float32, np.float64, np.bool_])
def test_observation_dtypes_arrive_unchanged(server, client, dtype):
    batch = make_batch()
    batch["state"] = (np.arange(2 * 5 * 2).reshape(2, 5, 2) % 3).astype(dtype)
    client(batch)
    got = server.requests[1]["observation/state"]
    assert got.dtype == np.dtype(dtype) and got.shape == (5, 2)
    np.testing.assert_array_equal(got, batch["state"][1])


# ---- errors --------------------------------------------------------------------------------


def test_a_server_error_raises_with_its_traceback_and_the_next_call_reconnects():
    def policy(obs):
        if obs["prompt"] == "fail":
            raise RuntimeError("the model broke")
        return {"actions": prompt_actions(obs["prompt"])}

    with serving(policy) as (server, client):
        with pytest.raises(OpenPIServerError, match=r"(?s)failed on the request.*RuntimeError: the model broke"):
            client({**make_batch(1), "instruction": ["fail"]})
        out = client(make_batch(1))
    np.testing.assert_array_equal(out[0], prompt_actions(INSTRUCTIONS[0]))
    assert server.connections == 2


def test_connection_refused_names_the_address_and_says_to_start_a_server():
    port = free_port()
    with pytest.raises(ConnectionError, match=rf"127\.0\.0\.1:{port} \(connection refused.*start one"):
        OpenPIPolicy("127.0.0.1", port, timeout=2)
    start = time.monotonic()
    with pytest.raises(ConnectionError, match="connection refused"):
        OpenPIPolicy("127.0.0.1", port, wait=0.3)
    assert 0.25 < time.monotonic() - start < 3


def test_a_silent_server_times_out_with_a_clear_error():
    with socket.socket() as listener:  # accepts TCP, never answers the handshake
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        port = listener.getsockname()[1]
        with pytest.raises(ConnectionError, match=rf"127\.0\.0\.1:{port} \(no handshake within 0\.2 s\).*start one"):
            OpenPIPolicy("127.0.0.1", port, timeout=0.2)


def test_a_slow_reply_times_out_and_the_connection_is_dropped():
    with LoopbackServer(lambda obs: time.sleep(0.4) or {"actions": np.zeros((2, 2))}) as server:
        client = OpenPIPolicy(port=server.port, timeout=0.1)
        with pytest.raises(TimeoutError, match="no reply within 0.1 s"):
            client(make_batch(1))
        assert client._ws is None
        client.close()


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"port": "8000"}, TypeError, "port must be a positive int"),
        ({"port": 70000}, ValueError, "1..65535"),
        ({"execute": 0}, ValueError, "execute must be a positive int, got 0"),
        ({"keys": ["state"]}, TypeError, "keys must be a dict"),
        ({"keys": {"image": "x", "state": "x"}}, ValueError, r"two observations as \['x'\]"),
        ({"timeout": -1}, ValueError, "timeout must be a positive number"),
        ({"null_instruction": None}, TypeError, "null_instruction must be a str"),
        ({"host": ""}, ValueError, "host must be"),
    ],
)
def test_bad_arguments_are_refused_before_connecting(kwargs, error, match):
    with pytest.raises(error, match=match):
        OpenPIPolicy(**{"port": free_port(), **kwargs})


# ---- sources -------------------------------------------------------------------------------


def test_parse_openpi_source(server):
    assert is_openpi_source("openpi://h:1") and is_openpi_source("OPENPI://h") and not is_openpi_source("pkg:attr")
    source = f"openpi://127.0.0.1:{server.port}?execute=5&timeout=5&null_instruction=do+nothing"
    with parse_openpi_source(source) as policy:
        assert (policy.host, policy.port, policy.execute) == ("127.0.0.1", server.port, 5)
        assert policy.timeout == 5.0 and policy.null_instruction == "do nothing"
        assert policy(make_batch()).shape == (2, 5, ACTION_DIM)
    with OpenPIPolicy.from_source(f"openpi://localhost:{server.port}/", execute=2, keys={"state": "s"}) as policy:
        assert policy.execute == 2 and policy.keys == {"state": "s", "instruction": "prompt"}


@pytest.mark.skipif(not _ipv6_loopback(), reason="no IPv6 loopback")
def test_an_ipv6_source_connects():
    with LoopbackServer(host="::1") as server, parse_openpi_source(f"openpi://[::1]:{server.port}?timeout=5") as policy:
        assert policy.address == f"[::1]:{server.port}" and policy.metadata == server.metadata
        np.testing.assert_array_equal(policy(make_batch(1))[0], prompt_actions(INSTRUCTIONS[0]))


@pytest.mark.parametrize(
    ("source", "match"),
    [
        ("http://127.0.0.1:8000", "scheme 'http'"),
        ("127.0.0.1:8000", "no scheme"),
        ("//127.0.0.1:8000", "no scheme"),
        ("openpi://", "no host"),
        ("openpi://:8000", "no host"),
        ("openpi://host:abc", "port 'abc'"),
        ("openpi://host:", "port ''"),
        ("openpi://host:0", "port '0'"),
        ("openpi://host:99999", "port '99999'"),
        ("openpi://::1:8000", "IPv6 host goes in brackets"),
        ("openpi://host:8000/policy", "only a host"),
        ("openpi://host:8000?exec=5", r"unknown option 'exec' \(valid: execute, "),
        ("openpi://host:8000?execute=five", "execute='five' is not an int"),
        ("openpi://host:8000?timeout=soon", "timeout='soon' is not a number"),
    ],
)
def test_bad_sources_name_the_value_and_the_expected_form(source, match):
    with pytest.raises(ValueError, match=match) as e:
        parse_openpi_source(source)
    assert repr(source) in str(e.value) and "expected openpi://HOST:PORT" in str(e.value)


# ---- steering ------------------------------------------------------------------------------


def test_residual_steering_combines_the_instruction_and_null_chunks(server, client):
    from rss_gym.wrappers import ResidualSteering

    out = ResidualSteering(client, gamma=3.0)(make_batch())
    cond = np.stack([prompt_actions(t) for t in INSTRUCTIONS])
    null = prompt_actions("")[None]
    assert isinstance(out, np.ndarray) and out.shape == (2, HORIZON, ACTION_DIM)
    np.testing.assert_allclose(out, null + 3.0 * (cond - null), rtol=1e-5, atol=1e-6)
    assert server.prompts == [*INSTRUCTIONS, "", ""]
    for i in range(2):  # the null branch sees the same observation as the cond branch
        np.testing.assert_array_equal(
            server.requests[2 + i]["observation/image"], server.requests[i]["observation/image"]
        )


# ---- through the harness -------------------------------------------------------------------


def test_rss_gym_evaluates_and_steers_a_served_policy_on_the_cameras_it_reads():
    """``load_actor("openpi://...")`` through ``evaluate()``: the env renders both cameras (the
    key table's), each row's actions are the server's chunks executed 2 at a time, and at gamma 2
    they are null + 2 (cond - null) of the chunks the server gave for the prompt and for ""."""
    import hashlib

    from rss_gym.evaluation import evaluate
    from rss_gym.evaluation.policy_source import load_actor

    def chunk(prompt: str) -> np.ndarray:
        return prompt_actions(prompt, horizon=4, action_dim=4)

    with LoopbackServer(lambda obs: {"actions": chunk(obs["prompt"])}) as server:
        actor = load_actor(f"openpi://127.0.0.1:{server.port}?execute=2")
        assert actor.observation == ("state+pixels", 128, True, ())
        rows = {g: evaluate(actor.policy, "goal", tasks=[0], episodes_per_task=1, num_envs=1, gamma=g) for g in (1, 2)}
        first = server.requests[0]
        assert first["observation/image"].shape == (128, 128, 3) and first["observation/state"].shape == (184,)
        assert "" in server.prompts  # the null branch's requests
        actor.policy.close()
    for gamma, (row,) in rows.items():
        cond, null = chunk(row.instruction)[:2], chunk("")[:2]
        executed = np.clip(null + gamma * (cond - null) if gamma != 1 else cond, -1, 1)
        h = hashlib.sha256()
        for step in range(row.steps):
            h.update(executed[step % 2].astype(np.float32).tobytes())
        assert row.actions_digest == h.hexdigest()[:16], (gamma, row)
