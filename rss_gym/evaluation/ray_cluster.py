"""Connecting this process to Ray: to the cluster the user names, or to a local one started on loopback.

A local cluster that :func:`connect` starts is bound, advertised and reached on ``127.0.0.1``
only, so a ``--backend ray`` run without ``--address`` opens no port to the network. Ray alone
does not do that on Linux: it replaces a loopback node address (``ray.init(_node_ip_address=
"127.0.0.1")``, ``ray start --node-ip-address=127.0.0.1``) with the machine's reachable one
(``ray._private.services.resolve_ip_for_localhost``), and its GCS server, raylet and workers then
listen on all interfaces. Its single-machine mode, the default on macOS and Windows and set on
Linux by ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, keeps the node address ``127.0.0.1``
(``services.get_node_ip_address``), and with that address Ray's servers listen on loopback.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import Any

LOOPBACK = "127.0.0.1"
SINGLE_MACHINE_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"  # "0": Ray's single-machine mode


def connect(address: str | None = None, **init_kwargs: Any) -> None:
    """Connect this process to Ray: ``ray.init(**init_kwargs)`` at ``address``, or on a new local cluster.

    With ``address`` (or, without it, Ray's own ``RAY_ADDRESS`` variable) the cluster is the
    user's: Ray connects to it as they configured it, and nothing here changes how it does.
    Without either, this starts a cluster of this machine alone: its GCS server, raylet, workers
    and agents listen on 127.0.0.1 and every connection among them and to this driver goes there;
    the dashboard is off and no Ray client server runs. It never joins a cluster that ``ray
    start`` left running on this machine.
    """
    import ray

    if address is not None or os.environ.get("RAY_ADDRESS"):
        ray.init(address=address, **init_kwargs)
        return
    with _single_machine_mode():
        ray.init(address="local", _node_ip_address=LOOPBACK, include_dashboard=False, **init_kwargs)


@contextlib.contextmanager
def _single_machine_mode() -> Iterator[None]:
    """Ray's single-machine mode while a local cluster starts, for this process and those it spawns.

    Ray reads ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER`` once, at import, into
    ``ray_constants.ENABLE_RAY_CLUSTER``; with it off, ``services.get_node_ip_address`` answers
    127.0.0.1 instead of the address other machines reach this one at. The constant is set for
    this process (Ray may be imported already) and the variable for the processes ``ray.init``
    starts (GCS server, raylet, agents; the raylet's workers inherit its environment). Both are
    restored afterwards: once connected, Ray takes the node's address from the running node, and
    a later ``ray.init`` at another address resolves it as usual.
    """
    from ray._private import ray_constants

    saved_env, saved_flag = os.environ.get(SINGLE_MACHINE_ENV), ray_constants.ENABLE_RAY_CLUSTER
    os.environ[SINGLE_MACHINE_ENV] = "0"
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = saved_flag
        if saved_env is None:
            os.environ.pop(SINGLE_MACHINE_ENV, None)
        else:
            os.environ[SINGLE_MACHINE_ENV] = saved_env
