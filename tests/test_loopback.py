"""What the tests and ``--backend ray`` start listens and talks on loopback only.

The sockets of a process are read from ``/proc``: its socket fds (``/proc/PID/fd``) are looked up
in the TCP and UDP tables of its network namespace (``/proc/PID/net/tcp``, ``tcp6``, ``udp``,
``udp6``). A listening or unconnected socket must be bound to 127.0.0.0/8 or ::1 (an IPv4-mapped
``::ffff:127.x`` counts; ``0.0.0.0`` and ``::`` do not), and a connection must have both ends there.
"""

from __future__ import annotations

import ipaddress
import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads sockets from Linux's /proc")

_TCP_STATES = {"01": "ESTABLISHED", "02": "SYN_SENT", "03": "SYN_RECV", "0A": "LISTEN"}


def _address(field: str) -> tuple[ipaddress.IPv4Address | ipaddress.IPv6Address, int]:
    """``/proc/net/tcp*``'s ``HEX_IP:HEX_PORT``: the IP as 32-bit words, each in this machine's byte order."""
    ip, port = field.split(":")
    raw = bytes.fromhex(ip)
    if sys.byteorder == "little":
        raw = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
    return ipaddress.ip_address(raw), int(port, 16)


def _loopback(ip: ipaddress.IPv4Address | ipaddress.IPv6Address) -> bool:
    mapped = getattr(ip, "ipv4_mapped", None)
    return (mapped or ip).is_loopback


def _show(ip, port: int) -> str:
    return f"[{ip}]:{port}" if ip.version == 6 else f"{ip}:{port}"


def _tables(pid: int) -> dict[str, tuple]:
    """The sockets of ``pid``'s network namespace by inode: (protocol, local, remote, state)."""
    sockets = {}
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        try:
            lines = Path(f"/proc/{pid}/net/{proto}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            sockets[f[9]] = (proto, _address(f[1]), _address(f[2]), f[3])
    return sockets


def _command(pid: int) -> str:
    """A short name of ``pid``'s program: ``gcs_server``, ``python3 -m ray.util.client.server``, ``ray::IDLE``."""
    argv = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    argv = [a.strip() for a in argv if a.strip()] or ["?"]
    name = os.path.basename(argv[0])
    if name.startswith("python") and len(argv) > 1:
        rest = argv[1:]
        if rest[0] == "-c":
            return f"{name} -c ..."
        if "-m" in rest and rest.index("-m") + 1 < len(rest):
            return f"{name} -m {rest[rest.index('-m') + 1]}"
        script = next((a for a in rest if not a.startswith("-")), "")
        return f"{name} {'/'.join(Path(script).parts[-2:])}".strip()
    return name


def sockets_of(pids: list[int]) -> list[tuple[int, str, str, tuple, tuple, str]]:
    """The TCP and UDP sockets the processes ``pids`` hold: (pid, command, protocol, local, remote, state)."""
    held = []  # (pid, command, network namespace, socket inode)
    for pid in pids:
        try:
            command, netns = _command(pid), os.readlink(f"/proc/{pid}/ns/net")
            fds = list(Path(f"/proc/{pid}/fd").iterdir())
        except OSError:  # it ended meanwhile
            continue
        for fd in fds:
            try:
                link = os.readlink(fd)
            except OSError:  # closed meanwhile
                continue
            if link.startswith("socket:["):
                held.append((pid, command, netns, link[8:-1]))
    tables = {netns: _tables(pid) for pid, _, netns, _ in reversed(held)}  # read after the fds: none is missed
    found = []
    for pid, command, netns, inode in held:
        if inode in tables[netns]:  # TCP or UDP (not a Unix socket)
            proto, local, remote, state = tables[netns][inode]
            if proto.startswith("udp"):
                state = "UNCONNECTED" if remote[1] == 0 else "CONNECTED"
            else:
                state = _TCP_STATES.get(state, f"state {state}")
            found.append((pid, command, proto, local, remote, state))
    return found


def assert_on_loopback_only(pids: list[int]) -> list[tuple]:
    """Fail naming every socket of ``pids`` bound or connected beyond loopback; return them all."""
    found = sockets_of(pids)
    offending = [
        f"pid {pid} ({command}): {proto} {state} {_show(*local)}" + ("" if remote[1] == 0 else f" -> {_show(*remote)}")
        for pid, command, proto, local, remote, state in found
        if not _loopback(local[0]) or (remote[1] != 0 and not _loopback(remote[0]))
    ]
    assert not offending, "sockets beyond loopback:\n  " + "\n  ".join(sorted(offending))
    return found


def test_the_test_ray_cluster_listens_and_talks_on_loopback_only(ray_cluster, ray_cluster_pids):
    import ray

    from rss_gym.evaluation.ray_cluster import connect

    def worker_pid() -> int:  # a nested function travels by value: workers need not import this module
        return os.getpid()

    if not ray.is_initialized():
        connect(ray_cluster, log_to_driver=False)
    worker = ray.get(ray.remote(num_cpus=1)(worker_pid).remote())
    pids = ray_cluster_pids()
    assert worker in pids
    found = assert_on_loopback_only([*pids, os.getpid()])
    port = int(ray_cluster.rsplit(":", 1)[1])
    assert any(state == "LISTEN" and local[1] == port for *_, local, _, state in found), found  # the GCS server's


_LOCAL_RUN = textwrap.dedent(
    """
    import os, sys
    import ray
    from rss_gym.evaluation.ray_cluster import connect

    @ray.remote(num_cpus=1)
    def worker_pid():
        return os.getpid()

    connect(None, log_to_driver=False)
    print(ray.get(worker_pid.remote()), flush=True)
    sys.stdin.readline()
    ray.shutdown()
    """
)


def _stat(pid: int) -> list[str]:
    """``/proc/PID/stat``'s fields after the command: state, ppid, ..., start time (index 19)."""
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()


def _descendants(root: int) -> dict[int, str]:
    """``root`` and every process under it, each with its start time."""
    children: dict[int, list[tuple[int, str]]] = {}
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                fields = _stat(int(proc.name))
            except (OSError, IndexError):  # ended meanwhile
                continue
            children.setdefault(int(fields[1]), []).append((int(proc.name), fields[19]))
    out, todo = {}, [(root, "")]
    while todo:
        pid, started = todo.pop()
        out[pid] = started
        todo.extend(children.get(pid, []))
    return out


def test_a_local_ray_run_listens_and_talks_on_loopback_only():
    """``--backend ray`` without ``--address``: the cluster ``connect(None)`` starts, in a fresh driver."""
    pytest.importorskip("ray")
    from rss_gym.evaluation.ray_cluster import SINGLE_MACHINE_ENV

    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", SINGLE_MACHINE_ENV)}
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    driver = subprocess.Popen(
        [sys.executable, "-c", _LOCAL_RUN], env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    watchdog = threading.Timer(300, driver.kill)
    watchdog.start()
    started: dict[int, str] = {}
    try:
        worker = driver.stdout.readline().strip()
        assert worker.isdigit(), f"the local run did not run its task (exit code {driver.poll()})"
        started = _descendants(driver.pid)
        assert int(worker) in started
        found = assert_on_loopback_only(list(started))
        assert any(state == "LISTEN" and "gcs_server" in command for _, command, *_, state in found), found
    finally:
        driver.stdin.close()  # the driver shuts its cluster down and exits
        try:
            driver.wait(timeout=60)
        finally:
            watchdog.cancel()
            driver.kill()
            for pid, start in started.items():  # any the driver's ray.shutdown() left, by id
                try:
                    fields = _stat(pid)
                    if pid != driver.pid and fields[19] == start and fields[0] != "Z":
                        os.kill(pid, signal.SIGKILL)
                except (OSError, IndexError):
                    pass
