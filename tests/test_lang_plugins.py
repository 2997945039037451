"""Plugins: task plugin files, the bt_manip.skills entry-point group, their errors, and wipe.py."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import bt_manip
from bt_manip.errors import TaskError
from bt_manip.runner import run_task

from .conftest import ROOT, SIM, run_cli

GOOD = '''\
from py_trees.common import Status
from bt_manip import NodeSpec
from bt_manip.skills.base import Skill


class PingSpec(NodeSpec):
    """Succeed at once."""


class Ping(Skill):
    """SUCCESS on every tick; never FAILURE or RUNNING."""

    needs_plant = False

    def poll(self):
        self.feedback_message = "pong"
        return Status.SUCCESS


def register(registry):
    registry.register("ping", PingSpec, Ping)
'''


def _task(tmp_path, plugins: str, tree: str = "ping") -> "os.PathLike":
    (tmp_path / "pyproject.toml").touch()  # tasks/ and plugins/ are one project (bt_manip.spec.paths)
    p = tmp_path / "tasks" / "t.yaml"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(f"task: t\nplugins: {plugins}\ntree: {tree}\n")
    return p


def _plugin(tmp_path, text: str, name: str = "ping.py"):
    d = tmp_path / "plugins"
    d.mkdir(exist_ok=True)
    (d / name).write_text(textwrap.dedent(text))
    return d / name


def test_plugin_file_relative_to_the_task(tmp_path):
    _plugin(tmp_path, GOOD)
    spec = bt_manip.load_task(_task(tmp_path, "[../plugins/ping.py]"))
    assert spec.registry.get("ping").source == "../plugins/ping.py"
    assert spec.plugins == (str((tmp_path / "plugins/ping.py").resolve()),)
    assert run_task(spec)["exit_code"] == 0


def test_plugins_do_not_leak_into_other_tasks(tmp_path):
    _plugin(tmp_path, GOOD)
    bt_manip.load_task(_task(tmp_path, "[../plugins/ping.py]"))
    other = tmp_path / "other.yaml"
    other.write_text("task: o\ntree: ping\n")
    with pytest.raises(TaskError) as ei:
        bt_manip.load_task(other)
    assert "unknown node kind 'ping'" in str(ei.value)


@pytest.mark.parametrize("body, expected", [
    ("def register(registry:\n", "failed to import: SyntaxError: '(' was never closed"),
    ("import no_such_module_here\n", "failed to import: ModuleNotFoundError: No module named 'no_such_module_here' (line 1 of"),
    ("X = 1\n", "defines no function register(registry)"),
    ("def register(registry):\n    raise ValueError('broken on purpose')\n",
     "register() raised ValueError: broken on purpose (line 2 of"),
    (GOOD.replace('registry.register("ping"', 'registry.register("lift"'),
     "register() refused: node kind 'lift' is already registered (by builtin)"),
])
def test_bad_plugins_are_invalid_input(tmp_path, body, expected):
    path = _plugin(tmp_path, body, "bad.py")
    task = _task(tmp_path, "[../plugins/bad.py]", "success")
    with pytest.raises(TaskError) as ei:
        bt_manip.load_task(task)
    (msg,) = [str(d) for d in ei.value.diagnostics]
    assert msg.startswith(f"{task}:2:11: plugins[0]: plugin ../plugins/bad.py ({path.resolve()}) ")
    assert expected in msg


def test_missing_plugin_file_names_the_path_tried(tmp_path):
    task = _task(tmp_path, "[nowhere/x.py]", "success")
    with pytest.raises(TaskError) as ei:
        bt_manip.load_task(task)
    assert str(ei.value) == (f"{task}:2:11: plugins[0]: plugin file not found: nowhere/x.py "
                             f"(tried {tmp_path / 'tasks/nowhere/x.py'})")


def test_cli_bad_plugin_exit_2_no_traceback(tmp_path):
    _plugin(tmp_path, GOOD.replace('"ping"', '"lift"'), "taken.py")
    task = _task(tmp_path, "[../plugins/taken.py]", "success")
    r = run_cli("run", str(task), "--no-log", "--report", str(tmp_path / "r.json"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{task}:2:11: plugins[0]: plugin ../plugins/taken.py" in r.stderr
    assert "node kind 'lift' is already registered (by builtin)" in r.stderr
    assert not (tmp_path / "r.json").exists() and r.stdout == ""


def test_nothing_is_loaded_from_the_current_directory(tmp_path):
    _plugin(tmp_path, GOOD)  # tmp_path/plugins/ping.py, and a module of that name in the cwd
    (tmp_path / "ping.py").write_text(GOOD)
    (tmp_path / "t.yaml").write_text("task: t\ntree: ping\n")
    r = subprocess.run([str(ROOT / ".venv/bin/bt") if (ROOT / ".venv/bin/bt").exists() else "bt",
                        "validate", "t.yaml"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 2
    assert "t.yaml:2:7: tree.ping: unknown node kind 'ping'" in r.stderr


def _entry_point_site(tmp_path, module_text: str, value: str):
    """A directory on sys.path with an installed distribution that declares a bt_manip.skills entry point."""
    site = tmp_path / "site"
    dist = site / "demo_plugin-0.1.dist-info"
    dist.mkdir(parents=True)
    (site / "demo_plugin.py").write_text(module_text)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: demo-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(f"[bt_manip.skills]\ndemo = {value}\n")
    return site


def _cli_with(site, *args):
    env = dict(os.environ, PYTHONPATH=str(site))
    return subprocess.run([sys.executable, "-m", "bt_manip", *args], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=300)


def test_entry_point_plugin_is_available_to_every_task(tmp_path):
    site = _entry_point_site(tmp_path, GOOD, "demo_plugin")
    r = _cli_with(site, "skills", "--json")
    assert r.returncode == 0, r.stderr
    kinds = {n["kind"]: n for n in json.loads(r.stdout)["nodes"]}
    assert kinds["ping"]["source"] == "entry point demo (demo-plugin)"
    (tmp_path / "t.yaml").write_text("task: t\ntree: {sequence: [ping, ping]}\n")
    r = _cli_with(site, "run", str(tmp_path / "t.yaml"), "--no-log")
    assert r.returncode == 0, r.stderr
    r = _cli_with(_entry_point_site(tmp_path / "b", GOOD, "demo_plugin:register"), "validate", str(tmp_path / "t.yaml"))
    assert r.returncode == 0, r.stderr


def test_broken_entry_point_breaks_only_the_tasks_that_use_it(tmp_path):
    """An installed plugin that fails to load leaves every other command and task working; a task
    that uses a kind nobody registered is refused, with the broken plugin's error named."""
    site = _entry_point_site(tmp_path, "raise ImportError('broken on purpose')\n", "demo_plugin")
    r = _cli_with(site, "skills")
    assert r.returncode == 0, r.stderr
    assert "close_gripper" in r.stdout
    (tmp_path / "t.yaml").write_text("task: t\ntree: success\n")
    r = _cli_with(site, "validate", str(tmp_path / "t.yaml"))
    assert r.returncode == 0, r.stderr
    assert ("warning: plugins: entry point 'demo = demo_plugin' (group bt_manip.skills, distribution demo-plugin) "
            "failed to import: ImportError: broken on purpose") in r.stderr
    (tmp_path / "u.yaml").write_text("task: u\ntree: ping\n")
    r = _cli_with(site, "validate", str(tmp_path / "u.yaml"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{tmp_path / 'u.yaml'}:2:7: tree.ping: unknown node kind 'ping'" in r.stderr
    assert ("installed plugins that failed to load may provide it: entry point 'demo = demo_plugin' (group "
            "bt_manip.skills, distribution demo-plugin) failed to import: ImportError: broken on purpose") in r.stderr


def test_entry_point_refused_by_the_registry_is_left_out(tmp_path):
    site = _entry_point_site(tmp_path, GOOD.replace('"ping"', '"retry"'), "demo_plugin")
    (tmp_path / "t.yaml").write_text("task: t\ntree: {retry: {attempts: 2, child: success}}\n")
    r = _cli_with(site, "validate", str(tmp_path / "t.yaml"))
    assert r.returncode == 0, r.stderr  # the built-in retry, untouched


# -- the shipped example: plugins/wipe.py ----------------------------------------------------------
class TcpTrace:
    """Observer: the TCP position at every tick."""

    def __init__(self):
        self.points = []

    def on_start(self, run):
        pass

    def on_tick(self, run):
        self.points.append(run.plant.arm.tcp_pose()[0].copy())

    def on_end(self, run, report):
        pass


def test_wipe_sweeps_the_rectangle_at_height(tmp_path):
    task = tmp_path / "wipe.yaml"
    task.write_text(textwrap.dedent(f"""\
        task: wipe_strip
        scene: {SIM}/table_two_cups.yaml
        plugins: [{ROOT}/plugins/wipe.py]
        tree:
          wipe: {{x_m: [0.42, 0.58], y_m: [-0.05, 0.05], height_m: 0.04, spacing_m: 0.05, speed_mps: 0.15}}
        """))
    spec = bt_manip.load_task(task)
    trace = TcpTrace()
    r = run_task(spec, observers=[trace])
    assert r["exit_code"] == 0, r["failure"]
    pts = np.array(trace.points)
    table = 0.625
    low = pts[np.abs(pts[:, 2] - (table + 0.04)) < 0.004]  # the sweep, at 4 cm above the table
    assert low[:, 0].min() < 0.425 and low[:, 0].max() > 0.575
    assert low[:, 1].min() < -0.045 and low[:, 1].max() > 0.045
    assert len(low) > 0.5 * len(pts)
    # three strokes along x at y = -0.05, 0, 0.05: points far from every stroke line are only on the steps
    on_stroke = np.min(np.abs(low[:, 1][:, None] - np.array([-0.05, 0.0, 0.05])[None, :]), axis=1) < 0.003
    assert on_stroke.mean() > 0.7
    # nothing else on the table moved
    for o in r["objects"].values():
        assert np.allclose(o["position_m"], o["initial_position_m"], atol=1e-3)
    # 3 strokes of 0.16 m and 2 steps of 0.05 m at 0.15 m/s take at least 3.9 s, plus the moves in and out
    assert 3.9 < r["sim_time_s"] < 12.0


def test_wipe_refuses_an_unreachable_rectangle(tmp_path):
    task = tmp_path / "far.yaml"
    task.write_text(textwrap.dedent(f"""\
        task: far
        scene: {SIM}/table_two_cups.yaml
        plugins: [{ROOT}/plugins/wipe.py]
        tree:
          wipe: {{x_m: [0.9, 1.1], y_m: [-0.05, 0.05]}}
        """))
    r = run_task(bt_manip.load_task(task))
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "IK_UNREACHABLE"
    assert r["sim_time_s"] < 0.1  # refused before moving


def test_wipe_spec_errors_at_load(tmp_path):
    task = tmp_path / "bad.yaml"
    for body, expected in [
        ("{x_m: [0.4, 0.5], y_m: [0, 0.1], height_m: 0}", "4:52: tree.wipe.height_m: must be >= 0.01 m (got 0 m)"),
        ("{x_m: [0.5, 0.4], y_m: [0, 0.1]}", "4:9: tree.wipe: x_m: low 0.5 must be below high 0.4"),
        ("{x_m: [0.4, 0.5], y_m: [0, 0.5], spacing_m: 0.01}",
         "4:9: tree.wipe: 51 strokes at spacing_m 0.01 m; at most 40 (increase spacing_m or shrink y_m)"),
    ]:
        task.write_text(f"task: b\nplugins: [{ROOT}/plugins/wipe.py]\ntree:\n  wipe: {body}\n")
        with pytest.raises(TaskError) as ei:
            bt_manip.load_task(task)
        assert str(ei.value) == f"{task}:{expected}"


def test_a_plugin_criterion_that_raises_is_judged_failed_and_the_report_kept(tmp_path):
    """A success criterion from a plugin that raises after the run: the criterion is failed with the
    error, the run exits 1, and the report is written (it used to be an internal error, no report)."""
    _plugin(tmp_path, '''\
        from pydantic import BaseModel, ConfigDict


        class NeverSpec(BaseModel):
            model_config = ConfigDict(extra="forbid", frozen=True)


        def never(spec, plant):
            """Raises: a bug in a plugin's criterion."""
            raise RuntimeError("criterion bug")


        def register(registry):
            registry.register_criterion("never", NeverSpec, never)
        ''', "crit.py")
    (tmp_path / "pyproject.toml").touch()  # tasks/ and plugins/ are one project
    p = tmp_path / "tasks" / "t.yaml"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(f"task: t\nscene: {SIM}/table_cup.yaml\nplugins: [../plugins/crit.py]\ntree: success\n"
                 "success:\n  - never: {}\n")
    report = tmp_path / "r.json"
    r = run_cli("run", str(p), "--no-log", "--report", str(report))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr
    rep = json.loads(report.read_text())
    (c,) = rep["criteria"]
    assert c["name"] == "never" and c["ok"] is False and c["value"] == {"error": "RuntimeError: criterion bug"}
    assert rep["failure"]["message"] == "tree succeeded but criteria failed: never"
