"""Connecting to Ray: a local Ray sized to this machine, or an existing cluster by address."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import threading
from typing import Iterator
from urllib.parse import urlparse


def check_address_reachable(address: str, timeout_s: float = 3.0) -> None:
    """Raise ConnectionError unless something answers at ``address`` (``HOST:PORT`` or ``ray://HOST:PORT``).

    ``"auto"`` is left to ``ray.init``, which fails fast when no cluster runs on this machine.
    """
    if address == "auto":
        return
    parsed = urlparse(address if "://" in address else f"tcp://{address}")
    try:
        host, port = parsed.hostname, parsed.port
    except ValueError:
        host = port = None
    if not host or not port:
        raise ConnectionError(f"--address {address!r} is not of the form HOST:PORT or ray://HOST:PORT")
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as error:
        raise ConnectionError(
            f"cannot reach a Ray cluster at {address} ({error.strerror or error}); start one with "
            "`ray start --head` or leave out --address to use a local Ray"
        ) from error


TOKEN_HELP = (
    "copy the cluster's token (`ray get-auth-token` on its head node) to ~/.ray/auth_token here, "
    "or point RAY_AUTH_TOKEN_PATH at a file holding it"
)


def check_cluster_token(address: str) -> None:
    """Raise ConnectionError when Ray's token authentication is on and this machine has no token.

    Ray 2.61 turns token authentication on by default. ``ray.init()`` without an address makes a
    token for the Ray it starts, but joining a cluster needs that cluster's token, which only the
    user can bring; without one ``ray.init(address=...)`` fails deep inside Ray.
    """
    from ray._raylet import AuthenticationMode, AuthenticationTokenLoader, get_authentication_mode

    if get_authentication_mode() != AuthenticationMode.TOKEN:
        return
    try:
        has_token = AuthenticationTokenLoader.instance().has_token(ignore_auth_mode=True)
    except Exception as error:  # e.g. RAY_AUTH_TOKEN_PATH naming a missing file
        raise ConnectionError(f"--address {address}: cannot read a Ray token ({error}); {TOKEN_HELP}") from None
    if not has_token:
        raise ConnectionError(f"--address {address}: the cluster needs its Ray token and this machine has none; "
                              f"{TOKEN_HELP}")


def check_cluster_address(address: str) -> None:
    """Both checks a cluster address gets before Ray starts: something answers there, and a token is at hand."""
    check_address_reachable(address)
    check_cluster_token(address)


def cpus_per_env_runner(cluster_cpus: float, num_env_runners: int) -> float:
    """Logical CPUs per env runner so that one trial fits the cluster.

    A trial needs 1 CPU for its own process plus one per env runner; on a 2-CPU machine a trial
    with 2 runners would wait forever for a third (docs/design.md, "RLlib pitfalls met"), so the runners share what is left.
    """
    if num_env_runners == 0:
        return 1.0
    return max(0.01, min(1.0, (cluster_cpus - 1.0) / num_env_runners))


def init_ray(address: str | None, num_cpus: int | None = None) -> bool:
    """Start a local Ray with ``num_cpus`` logical CPUs (default: this machine's), or connect to ``address``.

    Raises ConnectionError (one line) when the cluster at ``address`` refuses this machine's token.

    Returns True when this call started or connected Ray (so the caller shuts it down), False when
    Ray was already initialised.
    """
    import ray

    if ray.is_initialized():
        return False
    if address is None:
        ray.init(num_cpus=num_cpus or os.cpu_count(), include_dashboard=False)
        return True
    try:
        ray.init(address=address)
    except ray.exceptions.AuthenticationError:
        raise ConnectionError(f"--address {address}: the cluster refused this machine's Ray token; "
                              f"{TOKEN_HELP}") from None
    return True


@contextlib.contextmanager
def sigterm_stops_like_ctrl_c() -> Iterator[None]:
    """While a Tune run is in progress, let SIGTERM (``kill PID``, a batch scheduler's stop) end it as Ctrl+C does.

    Ray's driver answers SIGTERM by dying on the spot: trials lose everything since their last
    checkpoint and the experiment state is not written. Tune answers SIGINT by stopping every trial,
    checkpointing it and writing the experiment state, so ``--resume`` continues where it stopped.
    Signal handlers can only be set from the main thread; elsewhere this changes nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, lambda signum, frame: signal.raise_signal(signal.SIGINT))
    try:
        yield
    finally:
        # None: the handler was set outside Python (Ray's, which only logs and dies).
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def check_num_cpus(num_cpus: int | None, address: str | None) -> None:
    """Raise ValueError unless ``num_cpus`` is None or a positive count for a local Ray (no ``address``)."""
    if num_cpus is None:
        return
    if num_cpus < 1:
        raise ValueError(f"num_cpus must be a positive integer; got {num_cpus}")
    if address is not None:
        raise ValueError("--num-cpus sizes the local Ray this command starts; a cluster at --address has its own CPUs")
