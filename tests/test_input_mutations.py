"""Mutation catalogue: invalid scenes and tasks, each refused at load with the field and file:line.

One valid scene and one valid task (written to a tmp dir together); each case changes one value
(NaN, infinity, a negative or out-of-range number, a bad path, a bad name) and asserts that loading
fails with a diagnostic at the changed value's line naming its field. Load-time only: nothing runs.
A few cases go through ``bt validate`` in a subprocess for the exit code and the absence of
``internal error`` and tracebacks.
"""

from __future__ import annotations

import copy
import math
import subprocess
import sys

import pytest
import yaml

from bt_manip.errors import TaskError
from bt_manip.plant.scene import MAX_OBJECTS, load_scene
from bt_manip.spec.loader import load_task
from bt_manip.yamlpos import MAX_FILE_BYTES, MAX_NODES

from .conftest import ROOT

NAN, INF = math.nan, math.inf

SCENE = {
    "scene": "mut",
    "physics": {"time_step_s": 0.004, "solver_iterations": 50, "gravity_mps2": 9.81},
    "robot": {"base_position_m": [0.0, 0.0, 0.625], "base_yaw_rad": 0.0, "finger_friction": 1.0,
              "wrist_force_noise_n": 0.0},
    "table": {"urdf": "table/table.urdf", "position_m": [0.5, 0.0, 0.0], "top_height_m": 0.625,
              "size_m": [1.5, 1.0]},
    "camera": {"position_m": [0.95, 0.0, 1.45], "target_m": [0.45, 0.0, 0.63], "up": [0.0, 0.0, 1.0],
               "vertical_fov_deg": 45.0, "near_m": 0.05, "far_m": 4.0, "depth_noise_std_m": 0.001},
    "objects": [
        {"name": "cup", "shape": "cylinder", "radius_m": 0.035, "height_m": 0.1, "mass_kg": 0.2,
         "friction": 1.0, "yaw_rad": 0.0, "color_rgba": [0.2, 0.4, 0.8, 1.0],
         "region": {"x_m": [0.45, 0.6], "y_m": [-0.1, 0.1]}},
        {"name": "box", "shape": "box", "size_m": [0.05, 0.05, 0.05], "mass_kg": 0.1, "position_m": [0.5, 0.3]},
        {"name": "mug", "shape": "urdf", "urdf": "objects/mug.urdf", "footprint_m": 0.05, "scale": 1.0,
         "position_m": [0.3, -0.3]},
    ],
    "handover_partner": {"rest_position_m": [0.45, -0.9, 0.9], "pull_direction": [0.0, -1.0, 0.0],
                         "reach_radius_m": 0.35, "delay_s": 0.5, "pull_force_n": 10.0, "ramp_s": 0.3,
                         "size_m": [0.09, 0.05, 0.025]},
    "humans": [{"name": "ann", "start_m": [1.7, -1.7], "height_m": 1.75,
                "path": [{"wait_s": 0.5}, {"walk_to_m": [0.6, -0.7], "speed_mps": 1.0},
                         {"reach": [0.5, 0.0, 0.9], "hold_s": 1.0}]}],
    "obstacles": [{"name": "bar", "center_m": [0.5, 0.0, 1.2], "size_m": [0.1, 0.5, 0.03],
                   "color_rgba": [0.4, 0.4, 0.4, 1.0]}],
    "min_separation_m": 0.03,
}

TASK = {
    "task": "mut",
    "scene": "scene.yaml",
    "tick_hz": 30.0,
    "max_sim_time_s": 60.0,
    "safety": {"max_force_n": 40.0},
    "blackboard": {"count": 1},
    "subtrees": {"up": {"params": {"h": {"type": "float", "default": 0.1}}, "tree": {"lift": {"height_m": "$h"}}}},
    "tree": {"sequence": [
        {"detect_object": {"target": "cup", "output": "{cup}"}},
        {"plan_grasp": {"object": "{cup}", "output": "{grasps}"}},
        {"approach": {"grasp": "{grasps}", "standoff_m": 0.1}},
        {"close_gripper": {"max_force_n": 20.0}},
        {"lift": {"height_m": 0.15}},
        {"up": {"h": 0.05}},
        {"retreat": {"distance_m": 0.1, "direction": [0.0, 0.0, 1.0]}},
        {"timeout": {"duration_s": 5.0, "child": "success"}},
        {"set_value": {"key": "{v}", "value": 3}},
    ]},
    "success": [{"object_lifted": {"object": "cup", "min_height_m": 0.1}}],
}


def _set(data: dict, path: tuple, value) -> dict:
    out = copy.deepcopy(data)
    cur = out
    for part in path[:-1]:
        cur = cur[part]
    cur[path[-1]] = value
    return out


def _fmt(path: tuple) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else ("." if out else "") + str(p)
    return out


def _write(tmp_path, name: str, data: dict):
    f = tmp_path / name
    f.write_text(yaml.safe_dump(data, sort_keys=False, width=1000))
    return f


def _line_of(path_file, data: dict, path: tuple) -> int:
    """The line the value at ``path`` is written on (the YAML reader's own positions)."""
    from bt_manip.yamlpos import load

    doc = load(path_file, collect=True)
    return doc.pos(path).line


# -- the numbers: NaN, +inf and -inf in every numeric field, and values out of their range ---------
SCENE_NUMBERS = [
    ("physics", "time_step_s"), ("physics", "gravity_mps2"),
    ("robot", "base_position_m", 0), ("robot", "base_position_m", 2), ("robot", "base_yaw_rad"),
    ("robot", "finger_friction"), ("robot", "wrist_force_noise_n"),
    ("table", "position_m", 1), ("table", "top_height_m"), ("table", "size_m", 0), ("table", "size_m", 1),
    ("camera", "position_m", 0), ("camera", "target_m", 2), ("camera", "up", 1), ("camera", "vertical_fov_deg"),
    ("camera", "near_m"), ("camera", "far_m"), ("camera", "depth_noise_std_m"),
    ("objects", 0, "region", "x_m", 0), ("objects", 0, "region", "y_m", 1), ("objects", 0, "radius_m"),
    ("objects", 0, "height_m"), ("objects", 0, "mass_kg"), ("objects", 0, "yaw_rad"), ("objects", 0, "friction"),
    ("objects", 0, "color_rgba", 0), ("objects", 1, "position_m", 0), ("objects", 1, "size_m", 2),
    ("objects", 2, "scale"), ("objects", 2, "footprint_m"),
    ("handover_partner", "rest_position_m", 0), ("handover_partner", "pull_direction", 0),
    ("handover_partner", "reach_radius_m"), ("handover_partner", "delay_s"), ("handover_partner", "pull_force_n"),
    ("handover_partner", "size_m", 1),
    ("humans", 0, "start_m", 0), ("humans", 0, "height_m"), ("humans", 0, "path", 0, "wait_s"),
    ("humans", 0, "path", 1, "walk_to_m", 1), ("humans", 0, "path", 2, "reach", 2),
    ("obstacles", 0, "center_m", 0), ("obstacles", 0, "size_m", 0), ("obstacles", 0, "color_rgba", 3),
    ("min_separation_m",),
]

#: (path, value, words the message must hold): out of the documented range.
SCENE_RANGES = [
    (("physics", "time_step_s"), 1e-300, ">= 0.0001"),
    (("physics", "time_step_s"), 0.0, ">= 0.0001"),
    (("physics", "time_step_s"), 0.05, "<= 0.01"),
    (("physics", "gravity_mps2"), -9.81, "> 0"),
    (("physics", "gravity_mps2"), 98.1, "<= 30"),
    (("robot", "base_yaw_rad"), 90.0, "<= 6.2832"),
    (("robot", "base_position_m", 0), 500.0, "<= 10"),
    (("table", "size_m", 0), -1.5, "> 0"),
    (("table", "size_m", 1), 0.0, "> 0"),
    (("table", "top_height_m"), -0.1, "> 0"),
    (("table", "top_height_m"), 62.5, "<= 2"),
    (("camera", "position_m", 2), 145.0, "<= 10"),
    (("camera", "up", 0), 1000.0, "<= 100"),
    (("objects", 0, "color_rgba", 0), 1.5, "<= 1"),
    (("objects", 0, "color_rgba", 3), -0.1, ">= 0"),
    (("objects", 0, "yaw_rad"), 180.0, "6.2832"),
    (("objects", 0, "region", "x_m", 0), -20.0, ">= -10"),
    (("objects", 1, "position_m", 1), 30.0, "<= 10"),
    (("objects", 1, "size_m", 0), -0.05, "every extent"),
    (("handover_partner", "size_m", 0), -0.01, "> 0"),
    (("handover_partner", "size_m", 2), 0.0, "> 0"),
    (("handover_partner", "size_m", 1), 5.0, "<= 0.5"),
    (("handover_partner", "rest_position_m", 1), -50.0, ">= -10"),
    (("handover_partner", "pull_direction"), [0.0, 0.0, 0.0], "zero vector"),
    (("humans", 0, "start_m", 0), 170.0, "<= 10"),
    (("humans", 0, "path", 1, "walk_to_m", 0), -60.0, ">= -10"),
    (("humans", 0, "path", 0, "wait_s"), 1e9, "3600"),
    (("obstacles", 0, "center_m", 2), 120.0, "<= 10"),
    (("obstacles", 0, "size_m", 1), 50.0, "(0, 5]"),
    (("obstacles", 0, "color_rgba", 1), 2.0, "<= 1"),
    (("min_separation_m",), -0.01, ">= 0"),
]

#: (path, value, words): names that are not names, paths that are not what they must be.
SCENE_OTHER = [
    (("objects", 0, "name"), "../cup", "pattern"),
    (("objects", 1, "name"), "cup", "two objects are named 'cup' (objects[0] and objects[1])"),
    (("humans", 0, "name"), "a b", "pattern"),
    (("obstacles", 0, "name"), "", "pattern"),
    (("table", "urdf"), "no/such/table.urdf", "URDF file not found"),
    (("table", "urdf"), "", "the URDF path is empty"),
    (("table", "urdf"), "/etc/passwd", "outside the allowed directories"),
    (("table", "urdf"), "../" * 30 + "etc/hostname", "outside the allowed directories"),
    (("table", "urdf"), "notes.txt", "is not a URDF file: it does not parse as XML"),
    (("table", "urdf"), "page.urdf", "its XML root is <html>, not <robot>"),
    (("table", "urdf"), "adir", "is a directory, not a file"),
    (("objects", 2, "urdf"), "notes.txt", "is not a URDF file"),
    (("objects", 2, "urdf"), "/etc/passwd", "outside the allowed directories"),
]


def _scene_cases():
    for path in SCENE_NUMBERS:
        for v, name in ((NAN, "nan"), (INF, "inf"), (-INF, "-inf")):
            yield pytest.param(path, v, "not a finite number", id=f"{_fmt(path)}={name}")
    for path, v, words in SCENE_RANGES:
        yield pytest.param(path, v, words, id=f"{_fmt(path)}={v}")
    for path, v, words in SCENE_OTHER:
        yield pytest.param(path, v, words, id=f"{_fmt(path)}={v!r}")


def _scene_dir(tmp_path):
    (tmp_path / "pyproject.toml").touch()
    (tmp_path / "notes.txt").write_text("not xml at all\n")
    (tmp_path / "page.urdf").write_text("<html><body>hello</body></html>\n")
    (tmp_path / "adir").mkdir(exist_ok=True)


def test_the_base_scene_and_task_are_valid(tmp_path):
    _scene_dir(tmp_path)
    load_scene(_write(tmp_path, "scene.yaml", SCENE))
    spec = load_task(_write(tmp_path, "task.yaml", TASK))
    assert spec.task == "mut"


@pytest.mark.parametrize("path, value, words", list(_scene_cases()))
def test_bad_scene_value_is_refused_at_its_line(tmp_path, path, value, words):
    _scene_dir(tmp_path)
    data = _set(SCENE, path, value)
    f = _write(tmp_path, "scene.yaml", data)
    with pytest.raises(TaskError) as ei:
        load_scene(f)
    line = _line_of(f, data, path)
    # the field (or, for a list, the list holding the value) is named, at the value's line; two
    # objects of one name are reported at the objects list
    field = _fmt(path if isinstance(path[-1], str) else path[:-1])
    if "two objects" in words:
        field, line = "objects", _line_of(f, data, ("objects",))
    lines = {line, _line_of(f, data, path[:-1])} if isinstance(path[-1], int) else {line}
    hits = [d for d in ei.value.diagnostics if d.pos and d.pos.file == str(f) and field in d.path
            and words in d.message]
    assert hits, [str(d) for d in ei.value.diagnostics]
    assert any(d.pos.line in lines for d in hits), ([str(d) for d in hits], lines)
    assert all("internal error" not in d.message for d in ei.value.diagnostics)


# -- tasks ---------------------------------------------------------------------------------------------
TASK_NUMBERS = [
    ("tick_hz",), ("max_sim_time_s",), ("safety", "max_force_n"), ("blackboard", "count"),
    ("subtrees", "up", "params", "h", "default"),
    ("tree", "sequence", 2, "approach", "standoff_m"), ("tree", "sequence", 3, "close_gripper", "max_force_n"),
    ("tree", "sequence", 4, "lift", "height_m"), ("tree", "sequence", 5, "up", "h"),
    ("tree", "sequence", 6, "retreat", "distance_m"), ("tree", "sequence", 6, "retreat", "direction", 0),
    ("tree", "sequence", 7, "timeout", "duration_s"), ("tree", "sequence", 8, "set_value", "value"),
    ("success", 0, "object_lifted", "min_height_m"),
]

TASK_OTHER = [
    (("blackboard",), {"../bt1/cup": 1}, "blackboard['../bt1/cup']", "is not a key name"),
    (("blackboard",), {"a/b": 1}, "blackboard['a/b']", "is not a key name"),
    (("blackboard",), {"1st": 1}, "blackboard['1st']", "is not a key name"),
    (("blackboard",), {"two words": 1}, "blackboard['two words']", "is not a key name"),
    (("blackboard",), {"": 1}, "blackboard['']", "is not a key name"),
    (("tree", "sequence", 8, "set_value", "key"), "{../x}", "set_value.key", "braces and quotes"),
    (("tree", "sequence", 0, "detect_object", "output"), "{a/b}", "detect_object.output", "braces and quotes"),
    (("scene",), "/etc/hostname", "scene", "outside the allowed directories"),
    (("scene",), "adir", "scene", "is a directory, not a scene file"),
    (("scene",), "missing.yaml", "scene", "scene file not found"),
    (("include",), ["adir"], "include[0]", "is a directory, not a file"),
    (("include",), ["/etc/hostname"], "include[0]", "outside the allowed directories"),
    (("include",), ["../" * 30 + "etc/hostname"], "include[0]", "outside the allowed directories"),
    (("include",), ["nope.yaml"], "include[0]", "include file not found"),
    (("plugins",), ["/etc/hostname"], "plugins[0]", "outside the allowed directories"),
    (("plugins",), ["notes.txt"], "plugins[0]", "is not a Python file"),
    (("plugins",), ["adir"], "plugins[0]", "plugin file not found"),
    (("task",), "../evil", "task", "pattern"),
    (("tick_hz",), 0.0, "tick_hz", ">= 1"),
    (("max_sim_time_s",), -1.0, "max_sim_time_s", "> 0"),
    (("tree", "sequence", 4, "lift", "height_m"), -0.1, "lift.height_m", ""),
]


def _task_cases():
    for path in TASK_NUMBERS:
        for v, name in ((NAN, "nan"), (INF, "inf"), (-INF, "-inf")):
            field = _fmt(path if isinstance(path[-1], str) else path[:-1])
            yield pytest.param(path, v, field, "not a finite number", id=f"{_fmt(path)}={name}")
    for path, v, field, words in TASK_OTHER:
        yield pytest.param(path, v, field, words, id=f"{_fmt(path)}={v!r}")


@pytest.mark.parametrize("path, value, field, words", list(_task_cases()))
def test_bad_task_value_is_refused_at_its_line(tmp_path, path, value, field, words):
    _scene_dir(tmp_path)
    _write(tmp_path, "scene.yaml", SCENE)
    data = _set(TASK, path, value)
    f = _write(tmp_path, "task.yaml", data)
    with pytest.raises(TaskError) as ei:
        load_task(f)
    line = _line_of(f, data, path)
    hits = [d for d in ei.value.diagnostics if d.pos and d.pos.file == str(f) and field in d.path
            and words in d.message]
    assert hits, [str(d) for d in ei.value.diagnostics]
    assert any(d.pos.line == line for d in hits), ([str(d) for d in hits], line)


# -- size: refused after bounded work, with a message about the limit that was passed --------------------
def test_a_10_mb_task_is_refused_unread(tmp_path):
    f = tmp_path / "big.yaml"
    row = "    - timeout: {duration_s: 0.1, child: success, name: a_step_with_a_long_name_to_fill_it}\n"
    f.write_text("task: big\ntree:\n  sequence:\n" + row * (10_000_000 // len(row)))
    with pytest.raises(TaskError) as ei:
        load_task(f)
    assert f"limited to {MAX_FILE_BYTES} bytes" in str(ei.value)


@pytest.mark.parametrize("body", [
    "tree:\n  sequence:\n" + "    - success\n" * 60_000,
    "blackboard:\n  x: [" + ", ".join(["0"] * 200_000) + "]\ntree: success\n",
], ids=["100k-node sequence", "long flat list"])
def test_a_task_of_too_many_values_is_refused_after_bounded_work(tmp_path, monkeypatch, body):
    """Refused by the event count: nothing is built (no node is composed or constructed)."""
    from bt_manip import yamlpos

    composed = []
    monkeypatch.setattr(yamlpos, "_compose", lambda text: composed.append(1) or [])
    f = tmp_path / "many.yaml"
    f.write_text("task: many\n" + body)
    with pytest.raises(TaskError) as ei:
        load_task(f)
    assert f"the document holds more than {MAX_NODES} values" in str(ei.value)
    assert "alias" not in str(ei.value) and composed == []


def test_a_10000_object_scene_is_refused_by_the_object_limit(tmp_path):
    rows = "".join(f"  - {{name: o{i}, shape: box, size_m: [0.05, 0.05, 0.05], mass_kg: 0.1, "
                   f"position_m: [0.5, 0.0]}}\n" for i in range(10_000))
    f = tmp_path / "big_scene.yaml"
    f.write_text("scene: big\nobjects:\n" + rows)
    with pytest.raises(TaskError) as ei:
        load_scene(f)
    (d,) = ei.value.diagnostics
    assert d.pos.line == 2 + MAX_OBJECTS + 1 and d.path == f"objects[{MAX_OBJECTS}]"
    assert f"a scene holds at most {MAX_OBJECTS} objects" in d.message and "alias" not in d.message


# -- the command line: exit 2, no traceback, no internal error --------------------------------------------
CLI_CASES = [
    ("scene", ("humans", 0, "start_m", 0), INF, "not a finite number"),
    ("scene", ("objects", 0, "region", "x_m"), [NAN, NAN], "not a finite number"),
    ("scene", ("robot", "base_yaw_rad"), INF, "not a finite number"),
    ("scene", ("table", "urdf"), "/etc/passwd", "outside the allowed directories"),
    ("scene", ("physics", "time_step_s"), 1e-300, ">= 0.0001"),
    ("task", ("blackboard",), {"../bt1/cup": 1}, "is not a key name"),
    ("task", ("tree", "sequence", 6, "retreat", "direction"), [NAN, 0.0, 0.0], "not a finite number"),
]


def test_bt_validate_exits_2_with_each_message(tmp_path):
    """One `bt validate` over a task per case (each in its own project with its own scene)."""
    tasks, expected = [], []
    for i, (which, path, value, words) in enumerate(CLI_CASES):
        d = tmp_path / f"case{i}"
        d.mkdir()
        _scene_dir(d)
        _write(d, "scene.yaml", _set(SCENE, path, value) if which == "scene" else SCENE)
        tasks.append(str(_write(d, "task.yaml", _set(TASK, path, value) if which == "task" else TASK)))
        expected.append((f"{d / (which + '.yaml')}:", words))
    r = subprocess.run([sys.executable, "-m", "bt_manip", "validate", *tasks], capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "internal error" not in r.stderr and "Traceback" not in r.stderr and r.stdout == ""
    lines = r.stderr.splitlines()
    for where, words in expected:
        assert any(line.startswith(f"error: {where}") and words in line for line in lines), (where, words, lines)
    assert lines[-1] == f"{len(CLI_CASES)} of {len(CLI_CASES)} files are invalid"


@pytest.mark.parametrize("value", [NAN, INF, -INF])
def test_models_refuse_non_finite_numbers_from_python_too(value):
    """Built from Python data (no YAML reader in between), every model still refuses NaN and inf."""
    import pydantic

    from bt_manip.plant.human import HumanSpec
    from bt_manip.plant.scene import SceneSpec
    from bt_manip.spec.task import TaskHeader

    with pytest.raises(pydantic.ValidationError, match="finite number"):
        SceneSpec.model_validate(_set(SCENE, ("robot", "base_yaw_rad"), value))
    with pytest.raises(pydantic.ValidationError, match="finite number"):
        HumanSpec.model_validate({"name": "a", "start_m": [value, 0.0]})
    with pytest.raises(pydantic.ValidationError, match="finite number"):
        TaskHeader.model_validate({"task": "t", "tree": "success", "tick_hz": value})


def test_a_directory_given_as_scene_is_named_as_such(tmp_path):
    _scene_dir(tmp_path)
    _write(tmp_path, "scene.yaml", SCENE)
    with pytest.raises(TaskError) as ei:
        load_task(_write(tmp_path, "task.yaml", TASK), scene=tmp_path / "adir")
    assert f"--scene: {tmp_path / 'adir'} is a directory, not a scene file" in str(ei.value)
