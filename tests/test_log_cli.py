"""``bt-run`` and its recording: on by default, off with ``--no-log``, complete after Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from rerun_bindings import check_for_rrd_footer

import bt_manip
from bt_manip.log.rrd import read_recording
from bt_manip.runner import run_task

from .conftest import ROOT, TASKS, run_cli


def test_default_recording_path_and_open_command(tmp_path):
    r = run_cli("run", str(TASKS / "pick_cup.yaml"), "--seed", "2", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    files = list((tmp_path / "runs" / "pick_cup").glob("*-seed2.rrd"))
    assert len(files) == 1
    rel = files[0].relative_to(tmp_path)
    assert f"recording: {rel}  (open with: rerun {rel})" in r.stdout
    rrd = read_recording(files[0])
    assert rrd.texts("log/events")[-1][2].startswith("SUCCESS")

    r = run_cli("run", str(TASKS / "pick_cup.yaml"), "--seed", "2", "--no-log", cwd=tmp_path / "runs")
    assert r.returncode == 0 and "recording:" not in r.stdout
    assert not (tmp_path / "runs" / "runs").exists()


def test_bad_flags_are_invalid_input(tmp_path):
    r = run_cli("run", str(TASKS / "pick_cup.yaml"), "--no-log", "--rerun", str(tmp_path / "x.rrd"))
    assert r.returncode == 2 and "not allowed with argument" in r.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_mid_run_leaves_a_complete_recording(tmp_path, write_task, sig):
    task = write_task("""\
        task: wait_forever
        scene: {SIM}/table_cup.yaml
        max_sim_time_s: 600
        tree:
          running: {}
        """)
    rrd_path, report_path, mcap_path = tmp_path / "w.rrd", tmp_path / "w.json", tmp_path / "w.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "bt_manip", "run", str(task), "--rerun", str(rrd_path), "--report", str(report_path),
         "--mcap", str(mcap_path)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        # Wait until ticks are reaching the file (it is written as the run goes), then press Ctrl-C.
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (not rrd_path.exists() or rrd_path.stat().st_size < 60_000):
            time.sleep(0.05)
        assert rrd_path.exists(), "no recording appeared while the run was going"
        time.sleep(0.3)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == (143 if sig == signal.SIGTERM else 130), out + err
    report = json.loads(report_path.read_text())
    assert report["status"] == "INTERRUPTED" and report["log"] == str(rrd_path)
    assert report["interrupted"] == sig.name
    assert report["ticks"] > 10
    assert check_for_rrd_footer(rrd_path)  # closed properly, not cut off
    rrd = read_recording(rrd_path)
    last = rrd.texts("log/events")[-1][2]
    assert last.startswith("FAILED: tree INTERRUPTED")
    assert ("SIGTERM" if sig == signal.SIGTERM else "Ctrl-C") in last
    # Every tick up to the interruption is there, with its status and forces.
    ticks = [t for t, _ in rrd.series("signals/force/wrist_n")]
    assert ticks == list(range(1, report["ticks"] + 1))
    assert list(rrd.node_statuses(report["ticks"]).values()) == ["RUNNING"]
    # The ROS 2 bag is finished too: a summary, and every topic up to the same control step.
    from mcap.reader import make_reader

    with open(mcap_path, "rb") as f:
        counts = make_reader(f).get_summary().statistics.channel_message_counts
    assert len(counts) == 5 and len(set(counts.values())) == 1
    assert min(counts.values()) >= (report["ticks"] - 1) * 8 + 1  # the start, 8 physics steps per tick


def test_signals_wait_until_a_record_is_written():
    from bt_manip.log.signals import deferred_signals

    done = []
    # A shell without job control starts background jobs with SIGINT ignored (`make test &` in a
    # script): install Python's own handler for this test, as an interactive run has it.
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with deferred_signals():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
                done.append("rest of the block ran")
        assert done == ["rest of the block ran"]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, before)


PLUGIN = '''\
from py_trees.common import Status

from bt_manip.skills.base import Skill
from bt_manip.spec.base import NodeSpec


class BoomSpec(NodeSpec):
    """Runs for a few ticks, then raises."""


class Boom(Skill):
    """RUNNING for 5 ticks, then raises ZeroDivisionError; never SUCCESS or FAILURE."""

    needs_plant = False

    def initialise(self):
        self.n = 0

    def update(self):
        self.n += 1
        self.feedback_message = f"counting [{self.n}/5]"
        if self.n > 5:
            return 1 / 0
        return Status.RUNNING


def register(registry):
    registry.register("boom", BoomSpec, Boom)
'''


def test_exception_in_a_plugin_is_printed_and_recorded(tmp_path, write_task):
    (tmp_path / "boom.py").write_text(PLUGIN)
    task = write_task("""\
        task: boom
        scene: {SIM}/table_cup.yaml
        plugins: [boom.py]
        tree:
          sequence:
            - success: {}
            - boom: {}
        """)
    rrd_path = tmp_path / "b.rrd"
    r = run_cli("run", str(task), "--rerun", str(rrd_path))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "exception: tree.sequence[1].boom: ZeroDivisionError: division by zero" in r.stdout
    assert "boom.py" in r.stdout and "return 1 / 0" in r.stdout  # where it raised
    assert f"recording: {rrd_path}" in r.stdout
    assert check_for_rrd_footer(rrd_path)
    rrd = read_recording(rrd_path)
    assert rrd.node_statuses(5)["tree.sequence[1].boom"] == "RUNNING"  # raised during tick 6
    assert rrd.node_statuses(6)["tree.sequence[1].boom"] == "EXCEPTION"
    assert "ZeroDivisionError" in rrd.texts("log/events")[-1][2]
    # The recording's closing line says which tick failed, as bt-run does (it said "5 ticks").
    assert "FAILED: tree ERROR, exit 1, failed in tick 6, " in rrd.texts("log/events")[-1][2]


FIRST_TICK_PLUGIN = PLUGIN.replace("if self.n > 5:", "if self.n > 0:")


def test_the_tick_that_raised_is_named(tmp_path, write_task):
    # A run whose first tick raised completed no tick: the summary says it failed in tick 1 (it used
    # to say "tree ERROR, 0 ticks"), the report keeps ticks 0 and has ended_in_tick 1.
    (tmp_path / "boom.py").write_text(FIRST_TICK_PLUGIN)
    text = "task: boom\nscene: {SIM}/table_cup.yaml\nplugins: [boom.py]\ntree:\n  boom: {}\n"
    report = tmp_path / "r.json"
    r = run_cli("run", str(write_task(text)), "--no-log", "--report", str(report))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "FAILED: boom seed 0: tree ERROR, failed in tick 1, 0.00 s sim," in r.stdout, r.stdout
    rep = json.loads(report.read_text())
    assert (rep["status"], rep["ticks"], rep["ended_in_tick"]) == ("ERROR", 0, 1)
    # raised in its sixth tick (five completed); a run that ends normally counts its ticks
    from bt_manip.log.summary import ticks_text

    (tmp_path / "boom.py").write_text(PLUGIN)
    rep = run_task(bt_manip.load_task(write_task(text)))
    assert (rep["status"], rep["ticks"], rep["ended_in_tick"]) == ("ERROR", 5, 6)
    assert ticks_text(rep) == "failed in tick 6"
    rep = run_task(bt_manip.load_task(write_task("task: ok\ntree: success\n")))
    assert (rep["status"], rep["ticks"], rep["ended_in_tick"]) == ("SUCCESS", 1, None)
    assert ticks_text(rep) == "1 tick"


def test_gui_without_a_display_is_exit_2():
    import subprocess
    import sys

    from .conftest import ROOT

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "bt_manip", "run", "tasks/pick_cup.yaml", "--gui", "--no-log"],
                       capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "error: --gui: needs a display (DISPLAY is not set); leave out --gui to run headless" in r.stderr
    assert "Traceback" not in r.stderr and "X server" not in r.stderr


def test_bt_show_reads_back_a_run_report(tmp_path, write_task):
    """A failed run is inspected afterwards from its report: `bt show REPORT.json` prints the final
    tree (each node's last status, reason and feedback) and the outcome; a recording or a report of
    the wrong kind is an exit-2 error that says what to use."""
    import shutil

    task = write_task("task: t\ntree:\n  sequence:\n    - success: {}\n    - failure: {reason: NOT_TODAY}\n")
    report = tmp_path / "r.json"
    r = run_cli("run", str(task), "--no-log", "--report", str(report))
    assert r.returncode == 1, r.stdout + r.stderr
    rep = json.loads(report.read_text())
    assert rep["final_tree"] == ["[FAIL] sequence", "[OK ]   success  | success",
                                 "[FAIL]   failure  <- NOT_TODAY  | NOT_TODAY: failure leaf"], rep["final_tree"]
    shown = run_cli("show", str(report))
    assert shown.returncode == 0, shown.stderr
    out = shown.stdout.splitlines()
    assert out[:3] == rep["final_tree"]
    assert any(line.startswith("FAILED: t seed 0: tree FAILURE, 1 tick,") for line in out), out
    assert "failure: tree.sequence[1].failure: NOT_TODAY: failure leaf" in shown.stdout
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(b"RRF2\x00\xe9")
    bad = run_cli("show", str(rrd))
    assert bad.returncode == 2 and f"{rrd} is a rerun recording: open it with 'rerun {rrd}'" in bad.stderr
    other = tmp_path / "o.json"
    other.write_text('{"a": 1}')
    bad = run_cli("show", str(other))
    assert bad.returncode == 2 and "is not a bt_manip run report" in bad.stderr
    if shutil.which("dot") is None:  # --png without graphviz: the error, and nothing printed before it
        r = run_cli("show", str(task), "--png", str(tmp_path / "t.png"))
        assert r.returncode == 2 and r.stdout == "" and "graphviz 'dot' was not found" in r.stderr
