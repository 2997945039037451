"""The ray backend: the same episodes as ray tasks, on a local ray instance or a cluster.

``address=None`` starts a local ray instance with ``workers`` CPUs and shuts it down afterwards;
an address (``ray://host:10001``, ``auto``, ``host:6379``) connects to a running cluster, where
every node needs bt_manip installed and the task and scene files at the same paths. Each task runs
one episode with its seed, so the results are those of the local backend. Ray is not retried on a
crash (``max_retries=0``): a worker that dies makes that episode an ``EXCEPTION`` failure.
"""

from __future__ import annotations

import logging
import os
import socket
from collections import deque
from collections.abc import Callable, Iterable

from ..errors import TaskError
from .episode import EpisodeJob, exception_row, run_episode

INSTALL_HINT = "the ray backend needs ray: pip install 'bt_manip[ray]'"


def import_ray():
    """The ray module, or a TaskError (exit 2) saying how to install it."""
    try:
        import ray
    except ImportError as exc:
        raise TaskError.at(None, "--backend", f"{INSTALL_HINT} ({exc})") from None
    return ray


def check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A TaskError (exit 2) unless something accepts a TCP connection at ``address``'s host:port.

    ``ray.init`` given the address of a head node that is not running retries for minutes before it
    gives up (measured with ray 2.61: over 5 minutes), so the address is tried first, once, with a
    short timeout. ``auto`` (the address file of a cluster on this machine) is left to ray, which
    says at once when there is none.
    """
    if address == "auto":
        return
    hostport = address.split("://", 1)[-1].rstrip("/")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise TaskError.at(None, "--address", f"{address!r} is not a ray address; give host:port (the head's GCS "
                                              f"port, 6379 by default), ray://host:10001 or auto")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise TaskError.at(None, "--address", f"could not reach ray cluster at {address}: nothing accepts a "
                                              f"connection at {host}:{port} ({exc}); is its head node running "
                                              f"(ray start --head)?") from None


def _ray_episode(job: EpisodeJob, episode) -> dict:
    from .worker import run_job

    return run_job(job, episode)


def run_ray(
    jobs: Iterable[EpisodeJob],
    workers: int | None,
    on_row: Callable[[dict], None],
    address: str | None = None,
    episode: Callable[[EpisodeJob], dict] = run_episode,
) -> list[dict]:
    """Run ``jobs`` as ray tasks, at most ``workers`` at a time (default: the cluster's CPUs)."""
    ray = import_ray()
    pending = deque(jobs)
    rows: list[dict] = []
    started_here = False
    if not ray.is_initialized():
        # No usage statistics sent anywhere unless the user asked for them.
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        kwargs = dict(include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
        if address is None:
            kwargs["num_cpus"] = workers  # (an address was tried by evaluate(), before the progress bar)
        try:
            ray.init(address=address, **kwargs)
        except Exception as exc:  # a wrong address, an unreachable cluster
            where = f"ray cluster at {address}" if address else "a local ray instance"
            raise TaskError.at(None, "--address" if address else "--backend",
                               f"could not start or reach {where}: {type(exc).__name__}: {exc}") from None
        started_here = True
    try:
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        remote = ray.remote(num_cpus=1, max_retries=0)(_ray_episode)
        in_flight: dict = {}
        while pending or in_flight:
            while pending and len(in_flight) < limit:
                job = pending.popleft()
                in_flight[remote.remote(job, episode)] = job
            done, _ = ray.wait(list(in_flight), num_returns=1)
            for ref in done:
                job = in_flight.pop(ref)
                try:
                    row = ray.get(ref)
                except Exception as exc:  # the worker died, or ray lost the task
                    row = exception_row(job, f"ray task failed: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
                rows.append(row)
                on_row(row)
    finally:
        if started_here:
            ray.shutdown()
    return rows
