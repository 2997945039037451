"""A run always ends and keeps what it has: tick and episode wall-time limits, SIGINT/SIGTERM on
bt-run and bt eval, plugins that raise in setup(), output files that are locked, written whole,
or cut short by a full disk or SIGKILL, and the small command-line promises (--version,
--report -, the progress bar, -j).

Every run here is a real ``python -m bt_manip`` process; the misbehaving leaves are in
tests/hardening_plugin.py. Timeouts on the subprocesses are only a safety net, never asserted.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rerun_bindings import check_for_rrd_footer

from bt_manip.log.rrd import read_recording, rrd_status
from bt_manip.log.trace import read_trace

from .conftest import ROOT, SIM, run_cli

PLUGIN = ROOT / "tests" / "hardening_plugin.py"
SAFETY_NET_S = 300


def _task(write_task, body: str, *, scene: bool = False, name: str = "t.yaml", extra: str = "") -> Path:
    head = f"task: h\nplugins: [{PLUGIN}]\n" + (f"scene: {SIM}/table_cup.yaml\n" if scene else "") + extra
    return write_task(head + "tree:\n" + body, name)


HANG = "  sequence:\n    - success: {{}}\n    - hang: {{how: {how}}}\n"


def _popen(*args: str, cwd: Path = ROOT) -> subprocess.Popen:
    # SIGINT as an interactive shell leaves it: a background job of a script has it ignored.
    return subprocess.Popen([sys.executable, "-m", "bt_manip", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for(pred, proc: subprocess.Popen, what: str) -> None:
    deadline = time.monotonic() + SAFETY_NET_S
    while not pred():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the run ended before {what}: exit {proc.returncode}\n{out}\n{err}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def _trace_lines(path: Path) -> int:
    try:
        return len(read_trace(path))
    except (OSError, ValueError):
        return 0


# -- time limits ---------------------------------------------------------------------------------
@pytest.mark.parametrize("how", ["spin", "sleep"])
def test_a_tick_that_never_returns_is_abandoned(tmp_path, write_task, how):
    task = _task(write_task, HANG.format(how=how))
    rrd, rep, trace = tmp_path / "h.rrd", tmp_path / "h.json", tmp_path / "h.jsonl"
    r = subprocess.run([sys.executable, "-m", "bt_manip", "run", str(task), "--tick-limit-s", "1", "--rerun", str(rrd),
                        "--report", str(rep), "--trace", str(trace)], capture_output=True, text=True, cwd=ROOT,
                       timeout=SAFETY_NET_S)
    assert r.returncode == 1, r.stdout + r.stderr
    report = json.loads(rep.read_text())
    assert report["status"] == "TIMEOUT" and report["exit_code"] == 1
    assert report["failure"] == {"node": "tree.sequence[1].hang", "reason": "TICK_TIME_LIMIT",
                                 "message": "tick 4 did not return within tick_limit_s = 1 s of wall time; "
                                            "it was abandoned"}
    assert (report["ticks"], report["ended_in_tick"], report["phase"]) == (3, 4, "run")
    assert report["final_tree"][-1].startswith("[TIME]   hang  <- TICK_TIME_LIMIT")
    assert "FAILED: h seed 0: tree TIMEOUT, timed out in tick 4," in r.stdout
    assert [row["tick"] for row in read_trace(trace)] == [1, 2, 3]
    assert check_for_rrd_footer(rrd)
    assert "TICK_TIME_LIMIT" in read_recording(rrd).texts("log/events")[-1][2]


def test_code_that_swallows_the_interruption_still_ends_with_a_report(tmp_path, write_task):
    task = _task(write_task, "  sequence:\n    - success: {}\n    - stubborn: {}\n")
    rrd, rep = tmp_path / "s.rrd", tmp_path / "s.json"
    r = run_cli("run", str(task), "--tick-limit-s", "1", "--rerun", str(rrd), "--report", str(rep))
    assert r.returncode == 1, r.stdout + r.stderr
    report = json.loads(rep.read_text())
    assert report["status"] == "TIMEOUT" and report["failure"]["reason"] == "TICK_TIME_LIMIT"
    assert report["failure"]["node"] == "tree.sequence[1].stubborn"
    assert report["abandoned"].startswith("the code running in tick 1 did not give way")
    assert "writing the report from the watchdog" in r.stderr
    assert check_for_rrd_footer(rrd)


def test_the_episode_wall_time_limit(tmp_path, write_task):
    task = _task(write_task, HANG.format(how="spin"))
    rep = tmp_path / "h.json"
    r = run_cli("run", str(task), "--tick-limit-s", "0", "--wall-limit-s", "2", "--no-log", "--report", str(rep))
    assert r.returncode == 1, r.stdout + r.stderr
    report = json.loads(rep.read_text())
    assert report["status"] == "TIMEOUT" and report["failure"]["reason"] == "WALL_TIME_LIMIT"
    assert report["failure"]["node"] == "tree.sequence[1].hang"  # the code that was running
    assert "over wall_limit_s = 2 s" in report["failure"]["message"]


def test_settling_that_never_ends_is_bounded(tmp_path, write_task):
    """A physics step of 1e-300 s: either the scene is refused at load (exit 2, naming the field) or
    the run ends at the wall-time limit while the plant starts; it never hangs."""
    scene = tmp_path / "tiny.yaml"
    scene.write_text((SIM / "table_cup.yaml").read_text() + "\nphysics: {time_step_s: 1.0e-300}\n")
    task = write_task(f"task: tiny\nscene: {scene}\ntree: success\n")
    rep = tmp_path / "r.json"
    r = run_cli("run", str(task), "--wall-limit-s", "2", "--no-log", "--report", str(rep))
    assert "internal error" not in r.stderr
    if r.returncode == 2:
        assert "time_step_s" in r.stderr, r.stderr
        return
    assert r.returncode == 1, r.stdout + r.stderr
    report = json.loads(rep.read_text())
    assert (report["status"], report["phase"], report["ticks"]) == ("TIMEOUT", "setup", 0)
    assert report["failure"]["reason"] == "WALL_TIME_LIMIT"
    assert "while starting the plant" in report["failure"]["message"]


def test_limit_flags_are_checked(write_task):
    task = _task(write_task, "  success: {}\n")
    for bad in ("-1", "nan", "inf", "soon"):
        r = run_cli("run", str(task), "--tick-limit-s", bad, "--no-log")
        assert r.returncode == 2 and "--tick-limit-s" in r.stderr, (bad, r.stderr)
    r = run_cli("eval", str(task), "-n", "1", "--wall-limit-s", "-3")
    assert r.returncode == 2 and "--wall-limit-s" in r.stderr


# -- signals --------------------------------------------------------------------------------------
@pytest.mark.parametrize("sig, code, name", [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM")])
def test_one_signal_ends_a_stuck_run_and_keeps_its_files(tmp_path, write_task, sig, code, name):
    task = _task(write_task, HANG.format(how="sleep"), scene=True)
    rrd, rep, trace, mcap = tmp_path / "h.rrd", tmp_path / "h.json", tmp_path / "h.jsonl", tmp_path / "h.mcap"
    proc = _popen("run", str(task), "--tick-limit-s", "0", "--rerun", str(rrd), "--report", str(rep),
                  "--trace", str(trace), "--mcap", str(mcap))
    try:
        _wait_for(lambda: _trace_lines(trace) >= 3, proc, "three ticks")  # tick 4 sleeps for good
        time.sleep(1.0)  # a few physics steps after tick 3, and tick 4 has begun
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=SAFETY_NET_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == code, out + err
    report = json.loads(rep.read_text())
    assert (report["status"], report["interrupted"], report["exit_code"]) == ("INTERRUPTED", name, code)
    assert (report["ticks"], report["ended_in_tick"]) == (3, 4)
    assert report["failure"]["reason"] == "INTERRUPTED"
    assert f"interrupted by {name}" in out
    assert check_for_rrd_footer(rrd)
    assert "tree INTERRUPTED" in read_recording(rrd).texts("log/events")[-1][2]
    assert len(read_trace(trace)) == 3
    from mcap.reader import make_reader

    with open(mcap, "rb") as f:
        assert make_reader(f).get_summary() is not None  # the bag was finished


def test_sigterm_on_eval_writes_every_finished_episode(tmp_path, write_task):
    # Seeds 0 and 1 succeed at once; seed 2 hangs in its first tick until the signal.
    task = _task(write_task, "  hang: {how: sleep, after_ticks: 0, seeds: [2, 3]}\n", scene=True)
    rep, rec = tmp_path / "ev.json", tmp_path / "rec"
    proc = _popen("eval", str(task), "-n", "4", "-j", "1", "--tick-limit-s", "0", "--report", str(rep),
                  "--record", "all", "--record-dir", str(rec))
    try:
        _wait_for(lambda: (rec / "seed2.rrd").exists(), proc, "episode 2 to start")
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=SAFETY_NET_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, out + err
    report = json.loads(rep.read_text())
    assert (report["interrupted"], report["episodes"], report["episodes_requested"]) == ("SIGTERM", 2, 4)
    assert [row["seed"] for row in report["per_episode"]] == [0, 1]
    assert report["successes"] == 2 and report["passed"] is False
    assert "interrupted by SIGTERM after 2 of 4 episodes" in out


def test_a_hung_episode_in_eval_is_a_time_limit_failure(tmp_path, write_task):
    task = _task(write_task, "  hang: {how: spin, after_ticks: 0, seeds: [1]}\n", scene=True)
    rep = tmp_path / "ev.json"
    r = run_cli("eval", str(task), "-n", "2", "-j", "1", "--tick-limit-s", "1", "--record", "none",
                "--report", str(rep))
    assert r.returncode == 0, r.stdout + r.stderr
    rows = json.loads(rep.read_text())["per_episode"]
    assert [(x["seed"], x["success"], x["reason"]) for x in rows] == [(0, True, None), (1, False, "TICK_TIME_LIMIT")]
    assert rows[1]["node"] == "tree.hang"


# -- plugins that raise -----------------------------------------------------------------------
def test_a_plugin_raising_in_setup_is_reported_with_its_node(tmp_path, write_task):
    task = _task(write_task, "  sequence:\n    - success: {}\n    - setup_raises: {}\n", scene=True)
    rrd, rep = tmp_path / "s.rrd", tmp_path / "s.json"
    r = run_cli("run", str(task), "--rerun", str(rrd), "--report", str(rep))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "internal error" not in r.stderr and "Traceback" not in r.stderr
    assert "tree.sequence[1].setup_raises: RuntimeError in setup(): no gripper driver" in r.stdout
    assert "FAILED: h seed 0: tree ERROR, failed in setup, before the first tick" in r.stdout
    report = json.loads(rep.read_text())
    assert (report["status"], report["phase"], report["ticks"]) == ("ERROR", "setup", 0)
    assert report["failure"]["node"] == "tree.sequence[1].setup_raises"
    assert report["failure"]["reason"] == "EXCEPTION"
    assert check_for_rrd_footer(rrd)
    assert "no gripper driver" in read_recording(rrd).texts("log/events")[-1][2]


def test_a_plugin_raising_in_initialise_names_its_node(tmp_path, write_task):
    task = _task(write_task, "  init_raises: {}\n")
    rep = tmp_path / "i.json"
    r = run_cli("run", str(task), "--no-log", "--report", str(rep))
    assert r.returncode == 1 and "internal error" not in r.stderr, r.stdout + r.stderr
    report = json.loads(rep.read_text())
    assert report["failure"]["node"] == "tree.init_raises"
    assert "ValueError: bad start" in report["failure"]["message"]
    assert (report["ticks"], report["ended_in_tick"]) == (0, 1)


def test_an_internal_error_exits_70(monkeypatch, capsys):
    """A bug in bt_manip (here: a command that raises) is exit 70, not 1 (a failed task)."""
    from bt_manip.cli import main as cli_main
    from bt_manip.cli import skills_cmd

    def broken(args):
        raise AssertionError("a bug")

    monkeypatch.setattr(skills_cmd, "main", broken)
    assert cli_main.main(["skills"]) == 70
    assert "internal error: AssertionError: a bug" in capsys.readouterr().err


# -- output files -----------------------------------------------------------------------------
def test_a_second_run_on_the_same_recording_is_refused(tmp_path, write_task):
    task = _task(write_task, HANG.format(how="sleep"))
    rrd, trace = tmp_path / "same.rrd", tmp_path / "a.jsonl"
    first = _popen("run", str(task), "--tick-limit-s", "0", "--rerun", str(rrd), "--trace", str(trace))
    try:
        _wait_for(lambda: _trace_lines(trace) >= 3, first, "the first run to tick")
        size = rrd.stat().st_size
        second = run_cli("run", str(task), "--rerun", str(rrd), "--report", str(tmp_path / "b.json"))
        assert second.returncode == 2, second.stdout + second.stderr
        assert f"error: --rerun: {rrd} is being written by another run" in second.stderr
        assert rrd.stat().st_size >= size and not (tmp_path / "b.json").exists()
        for flag in ("--trace", "--mcap"):
            r = run_cli("run", str(task), flag, str(trace), "--no-log")
            assert r.returncode == 2 and "is being written by another run" in r.stderr, (flag, r.stderr)
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=SAFETY_NET_S)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 143
    assert check_for_rrd_footer(rrd)  # the first run's file, untouched by the second
    assert len(read_trace(trace)) == 3


def test_a_second_eval_on_the_same_record_dir_is_refused(tmp_path, write_task):
    from bt_manip.log.outputs import lock_output, release_outputs

    task = _task(write_task, "  success: {}\n")
    rec = tmp_path / "rec"
    lock_output("--record-dir", rec, directory=True)  # as a running bt eval holds it
    try:
        r = run_cli("eval", str(task), "-n", "1", "--record", "all", "--record-dir", str(rec))
    finally:
        release_outputs()
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"error: --record-dir: {rec} is being written by another run" in r.stderr
    assert list(rec.iterdir()) == []


def test_reports_are_replaced_whole(tmp_path, write_task):
    task = _task(write_task, "  success: {}\n")
    rep = tmp_path / "r.json"
    rep.write_text("not json, the previous content\n")
    r = run_cli("run", str(task), "--no-log", "--report", str(rep))
    assert r.returncode == 0, r.stdout + r.stderr
    assert json.loads(rep.read_text())["status"] == "SUCCESS"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "t.yaml"]  # no temporary file left


def test_a_trace_on_a_full_device_is_exit_4(tmp_path, write_task):
    task = _task(write_task, "  success: {}\n")
    rep = tmp_path / "r.json"
    r = run_cli("run", str(task), "--no-log", "--trace", "/dev/full", "--report", str(rep))
    assert r.returncode == 4, r.stdout + r.stderr
    assert "error: output incomplete: trace /dev/full: incomplete (No space left on device)" in r.stderr
    assert "internal error" not in r.stderr
    report = json.loads(rep.read_text())
    assert report["status"] == "SUCCESS" and report["exit_code"] == 4 and len(report["output_errors"]) == 1


def test_a_report_to_a_full_device_is_exit_4_and_the_device_stays(write_task):
    import stat

    task = _task(write_task, "  success: {}\n")
    r = run_cli("run", str(task), "--no-log", "--report", "/dev/full")
    assert r.returncode == 4, r.stdout + r.stderr
    assert "--report: cannot write /dev/full: No space left on device" in r.stderr
    assert "SUCCESS: h seed 0" in r.stdout
    r = run_cli("schema", "-o", "/dev/full")
    assert r.returncode == 4 and "-o: cannot write /dev/full: No space left on device" in r.stderr
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)  # written in place, never renamed over


def _tmpfs(tmp_path: Path, size: str):
    mnt = tmp_path / f"tiny-{size}"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.fixture
def full_disk(tmp_path):
    """A 64 kB tmpfs (root only): files written there run out of space."""
    yield from _tmpfs(tmp_path, "64k")


@pytest.fixture
def small_disk(tmp_path):
    """A 160 kB tmpfs (root only): room for a few MCAP chunks."""
    yield from _tmpfs(tmp_path, "160k")


def test_an_mcap_bag_on_a_full_disk_is_exit_4_and_readable_up_to_its_last_chunk(small_disk, tmp_path, write_task):
    from mcap.exceptions import EndOfFile
    from mcap.reader import NonSeekingReader

    task = _task(write_task, "  running: {}\n", scene=True, extra="max_sim_time_s: 12\n")
    bag = small_disk / "w.mcap"
    r = run_cli("run", str(task), "--no-log", "--mcap", str(bag))
    assert r.returncode == 4, r.stdout + r.stderr
    assert f"error: output incomplete: MCAP {bag}: incomplete (No space left on device)" in r.stderr
    times = []
    with open(bag, "rb") as f, pytest.raises(EndOfFile):  # no summary or footer: streamed to its end
        for _schema, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
            if channel.topic == "/arm/current_pose":
                times.append(message.log_time)
    assert len(times) > 100 and times == sorted(times)
    assert times[-1] < 12e9  # the bag stops where the disk filled up


def test_a_recording_on_a_full_disk_is_exit_4_and_readable(full_disk, tmp_path, write_task):
    task = _task(write_task, "  running: {}\n", scene=True, extra="max_sim_time_s: 3\n")
    rrd, rep = full_disk / "w.rrd", tmp_path / "w.json"
    r = run_cli("run", str(task), "--rerun", str(rrd), "--report", str(rep))
    assert r.returncode == 4, r.stdout + r.stderr
    assert f"error: output incomplete: recording {rrd}: incomplete (No space left on device" in r.stderr
    report = json.loads(rep.read_text())
    assert report["failure"]["reason"] == "SIM_TIME_LIMIT" and report["log"] == str(rrd)  # the run itself went on
    complete, good = rrd_status(rrd)
    assert not complete and good == rrd.stat().st_size  # cut at its last complete message
    assert read_recording(rrd).entities()  # and readable


def test_a_report_on_a_full_disk_keeps_the_old_one(full_disk, write_task):
    task = _task(write_task, "  success: {}\n")
    rep = full_disk / "r.json"
    rep.write_text('{"old": true}\n')
    with open(full_disk / "fill", "wb", buffering=0) as f:  # fill the disk
        with pytest.raises(OSError):
            while True:
                f.write(b"\0" * 1024)
    r = run_cli("run", str(task), "--no-log", "--report", str(rep))
    assert r.returncode == 4, r.stdout + r.stderr
    assert f"--report: cannot write {rep}: No space left on device (the file is unchanged)" in r.stderr
    assert "internal error" not in r.stderr
    assert "SUCCESS: h seed 0" in r.stdout  # the result is still printed
    assert json.loads(rep.read_text()) == {"old": True}
    assert sorted(p.name for p in full_disk.iterdir()) == ["fill", "r.json"]


def test_a_recording_cut_by_sigkill_is_readable(tmp_path, write_task):
    task = _task(write_task, "  running: {}\n", scene=True, extra="max_sim_time_s: 600\n")
    rrd = tmp_path / "k.rrd"
    proc = _popen("run", str(task), "--rerun", str(rrd))
    try:
        _wait_for(lambda: rrd.exists() and rrd.stat().st_size > 200_000, proc, "the recording to grow")
        proc.kill()
        proc.communicate(timeout=SAFETY_NET_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    complete, good = rrd_status(rrd)
    assert not complete  # no footer: the process had no chance to close it
    rec = read_recording(rrd)
    ticks = [t for t, _ in rec.series("signals/force/wrist_n")]
    assert ticks and ticks == list(range(1, len(ticks) + 1))
    # A file cut inside a message (a full disk) is read up to its last complete message too.
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(rrd.read_bytes()[: good - 7])
    assert rrd_status(cut)[1] < good - 7
    assert read_recording(cut).entities()
    r = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", "--check-footers", "false",
                        str(rrd)], capture_output=True, text=True, timeout=SAFETY_NET_S)
    assert r.returncode == 0, r.stderr


# -- small command-line promises ----------------------------------------------------------------
def test_version():
    from importlib.metadata import version

    r = run_cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"bt {version('bt_manip')}"
    r = subprocess.run([sys.executable, "-c", "from bt_manip.cli.main import console_run_main; console_run_main()",
                        "--version"], capture_output=True, text=True, cwd=ROOT, timeout=SAFETY_NET_S)
    assert r.returncode == 0 and r.stdout.strip() == f"bt-run {version('bt_manip')}"


def test_report_to_stdout(write_task):
    task = _task(write_task, "  sequence:\n    - success: {}\n    - failure: {reason: NOPE}\n", scene=True)
    r = run_cli("run", str(task), "--no-log", "--report", "-")
    assert r.returncode == 1, r.stderr
    report = json.loads(r.stdout)  # stdout is the report and nothing else
    assert report["failure"]["reason"] == "NOPE"
    assert "FAILED: h seed 0: tree FAILURE" in r.stderr and "[FAIL]" in r.stderr
    r = run_cli("eval", str(task), "-n", "2", "-j", "1", "--record", "none", "--report", "-")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["episodes"] == 2 and "h: 0/2 succeeded" in r.stderr


def test_progress_bar_only_on_a_terminal_and_workers_capped(write_task):
    import pty

    task = _task(write_task, "  success: {}\n")
    r = run_cli("eval", str(task), "-n", "2", "-j", "64", "--record", "none", "--report", "-")
    assert r.returncode == 0, r.stderr
    cores = len(os.sched_getaffinity(0))
    assert f"--workers 64: this process may use {cores} core" in r.stderr
    assert json.loads(r.stdout)["workers"] == min(cores, 2)
    assert "ep/s" not in r.stderr and "\r" not in r.stderr  # no bar in a pipe
    master, slave = pty.openpty()
    try:
        p = subprocess.run([sys.executable, "-m", "bt_manip", "eval", str(task), "-n", "3", "-j", "3",
                            "--force-workers", "--record", "none", "--report", "-"], cwd=ROOT, stdout=subprocess.PIPE,
                           stderr=slave, text=True, timeout=SAFETY_NET_S)
        os.close(slave)
        slave = None
        chunks = []
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
    finally:
        if slave is not None:
            os.close(slave)
        os.close(master)
    err = b"".join(chunks).decode(errors="replace")
    assert p.returncode == 0, err
    assert json.loads(p.stdout)["workers"] == 3  # forced past the cores
    assert "3/3" in err and "ep" in err  # the bar, on the terminal
