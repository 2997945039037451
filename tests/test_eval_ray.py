"""``bt eval --backend ray`` on a local ray instance gives the local backend's results."""

from __future__ import annotations

import os

import pytest

from bt_manip.eval import evaluate
from bt_manip.eval.episode import run_episode

from .conftest import TASKS

ray = pytest.importorskip("ray")


def crash_on_21(job):
    """Seed 21's worker dies mid-episode; the others are ordinary episodes."""
    if job.seed == 21:
        os._exit(9)
    return run_episode(job)


def _det(report: dict) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in ("wall_time_s", "message")} for r in report["per_episode"]]


def test_ray_backend_matches_local():
    local = evaluate(TASKS / "pick_cup.yaml", 3, seed=20, workers=2, episode=crash_on_21)
    remote = evaluate(TASKS / "pick_cup.yaml", 3, seed=20, workers=2, backend="ray", episode=crash_on_21)
    assert remote["backend"] == "ray" and not ray.is_initialized()  # started and shut down here
    assert [r["seed"] for r in remote["per_episode"]] == [20, 21, 22]
    assert _det(remote) == _det(local)
    assert remote["successes"] == local["successes"] and remote["wilson95"] == local["wilson95"]
    crashed = remote["per_episode"][1]
    assert crashed["reason"] == "EXCEPTION" and "ray task failed" in crashed["message"]
    assert remote["failures_by_reason"] == {"EXCEPTION": 1}
    for r in (remote["per_episode"][0], remote["per_episode"][2]):
        assert r["success"] and r["ticks"] > 30


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_ray_backend_on_a_running_cluster(tmp_path):
    """``bt eval --backend ray --address`` joins a cluster started apart (``ray start --head``), as on
    a real cluster: the episodes run in that cluster's workers, not in a ray started by the command,
    the results are the local backend's, and the command leaves the cluster running. Then the cluster is stopped and the same address is an
    exit-2 error that names it."""
    import shutil
    import signal
    import subprocess
    import sys
    import tempfile
    import time
    from pathlib import Path

    bin_dir = Path(sys.executable).parent
    port = _free_port()
    address = f"127.0.0.1:{port}"
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    # The cluster's session files under a short path (ray's sockets must fit in 107 bytes), away
    # from /tmp/ray of any other ray; --block keeps the head in this process group, so stopping it
    # stops this cluster only.
    temp = tempfile.mkdtemp(prefix="btray")
    head = subprocess.Popen(
        [str(bin_dir / "ray"), "start", "--head", "--block", f"--port={port}", "--num-cpus=2",
         "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp}"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    status = None
    for _ in range(60):
        status = subprocess.run([str(bin_dir / "ray"), "status", f"--address={address}"],
                                env=env, capture_output=True, text=True, timeout=60)
        if status.returncode == 0 and "2.0 CPU" in status.stdout:
            break
        assert head.poll() is None, head.stderr.read()[-2000:]
        time.sleep(1.0)
    assert status is not None and status.returncode == 0, status.stderr[-2000:]
    try:
        out = tmp_path / "cluster.json"
        r = subprocess.run(
            [str(bin_dir / "bt"), "eval", str(TASKS / "pick_cup.yaml"), "--episodes", "3", "--seed", "30",
             "--backend", "ray", "--address", address, "--report", str(out)],
            env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
        assert "ray backend, cluster workers" in r.stdout
        report = __import__("json").loads(out.read_text())
        status = subprocess.run([str(bin_dir / "ray"), "status", f"--address={address}"],
                                env=env, capture_output=True, text=True, timeout=60)
        assert status.returncode == 0 and "2.0 CPU" in status.stdout  # still up after the command
    finally:
        # Every process of this cluster (head, GCS, raylet, workers) is in the head's process group:
        # killed at once. SIGTERM would wait for the workers to shut down (measured: 33 s).
        os.killpg(head.pid, signal.SIGKILL)
        head.wait(timeout=60)
        shutil.rmtree(temp, ignore_errors=True)
    local = evaluate(TASKS / "pick_cup.yaml", 3, seed=30, workers=2)
    assert report["backend"] == "ray" and report["workers"] is None
    assert _det(report) == _det(local) and report["successes"] == local["successes"] == 3
    gone = subprocess.run(
        [str(bin_dir / "bt"), "eval", str(TASKS / "pick_cup.yaml"), "--episodes", "1", "--backend", "ray",
         "--address", address], env=env, capture_output=True, text=True, timeout=300)
    assert gone.returncode == 2
    assert f"could not reach ray cluster at {address}: nothing accepts a connection" in gone.stderr
    assert "ray start --head" in gone.stderr and "Traceback" not in gone.stderr


@pytest.mark.parametrize("address, message", [
    ("nonsense", "'nonsense' is not a ray address; give host:port"),
    ("ray://", "'ray://' is not a ray address"),
    ("127.0.0.1:1", "could not reach ray cluster at 127.0.0.1:1: nothing accepts a connection at 127.0.0.1:1"),
])
def test_bad_ray_address_is_exit_2_at_once(address, message, capsys):
    """A wrong --address is an exit-2 error within seconds, before any episode or progress bar:
    ray.init itself retries a dead head node's address for minutes."""
    import time

    from bt_manip.cli.main import main

    t0 = time.monotonic()
    assert main(["eval", str(TASKS / "pick_cup.yaml"), "--episodes", "1", "--backend", "ray",
                 "--address", address]) == 2
    assert time.monotonic() - t0 < 30
    err = capsys.readouterr().err
    assert f"--address: {message}" in err and "ep/s" not in err and not ray.is_initialized()
