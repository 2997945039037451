"""The rerun recording of a run, read back with rerun's own reader: tree statuses tick by tick, forces,
the 3D scene, failures, e-stops and exceptions, and the keep policy used by evaluations."""

from __future__ import annotations

import numpy as np
import pytest

import bt_manip
from bt_manip.log.recorder import RerunRecorder
from bt_manip.log.rrd import read_recording
from bt_manip.log.tree_log import walk
from bt_manip.runner import run_task

from .conftest import TASKS

ESTOP_TASK = """\
    task: pick_estop
    scene: {SIM}/table_cup.yaml
    safety: {max_force_n: 1.0}
    tree:
      sequence:
        - detect_object: {target: cup, output: "{cup}"}
        - plan_grasp:    {object: "{cup}", output: "{grasps}"}
        - approach:      {grasp: "{grasps}", standoff_m: 0.10}
        - close_gripper: {max_force_n: 20}
        - lift:          {height_m: 0.15}
    """


class Truth:
    """Observer recording, per tick, what the run really was: statuses, wrist force, hand position."""

    def on_start(self, run):
        self.status: dict[int, dict[str, str]] = {}
        self.force: dict[int, float] = {}
        self.tcp: dict[int, np.ndarray] = {}

    def on_tick(self, run):
        self.status[run.tick] = {nid: n.status.name for nid, n, _, _ in walk(run.tree.root)}
        self.force[run.tick] = run.plant.safety.force_n
        self.tcp[run.tick] = run.plant.arm.tcp_pose()[0]

    def on_end(self, run, report):
        self.final = {nid: n.status.name for nid, n, _, _ in walk(run.tree.root)}


@pytest.fixture(scope="module")
def pick_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "pick.rrd"
    truth = Truth()
    rec = RerunRecorder(path)
    report = run_task(bt_manip.load_task(TASKS / "pick_cup.yaml"), seed=1, observers=[truth, rec])
    return report, truth, read_recording(path), path


def test_statuses_at_every_tick_match_the_run(pick_run):
    report, truth, rrd, path = pick_run
    assert report["exit_code"] == 0 and report["log"] == str(path)
    n = report["ticks"]
    assert n > 100 and sorted(truth.status) == list(range(1, n + 1))
    changes = [t for t in range(2, n + 1) if truth.status[t] != truth.status[t - 1]]
    assert len(changes) >= 3  # approach, close and lift finish at later ticks than detect and plan
    for tick in sorted({1, n // 3, n // 2, n, *changes, *[t - 1 for t in changes]}):
        assert rrd.node_statuses(tick) == truth.status[tick], tick
    # The graph carries the same statuses as labels and colours, for every node.
    nodes = rrd.latest("tree", "GraphNodes:node_ids", n)
    labels = rrd.latest("tree", "GraphNodes:labels", n)
    assert nodes == list(truth.final) and all(lb.endswith("SUCCESS") for lb in labels)
    assert rrd.static("tree", "GraphEdges:edges") is not None


def test_forces_and_speeds_are_recorded_per_tick(pick_run):
    report, truth, rrd, _ = pick_run
    wrist = dict(rrd.series("signals/force/wrist_n"))
    assert sorted(wrist) == sorted(truth.force)
    # The recorded value is the peak over the tick's physics steps: never below the tick's reading.
    assert all(wrist[t] >= truth.force[t] - 1e-9 for t in truth.force)
    assert max(wrist.values()) == pytest.approx(report["safety"]["peak_force_n"], rel=0.05, abs=0.05)
    grip = [v for _, v in rrd.series("signals/force/grip_n")]
    assert max(grip) > 15.0  # the cup is held at the 20 N closing force
    speed = [v for _, v in rrd.series("signals/speed/tcp_mps")]
    assert 0.05 < max(speed) <= report["safety"]["max_tcp_speed_mps"] + 1e-6
    assert {v for _, v in rrd.series("signals/force/limit_n")} == {40.0}  # the task's max_force_n
    sim_ns = [t for t, _ in rrd.series("signals/force/wrist_n", timeline="sim_time")]
    assert sim_ns[-1] == pytest.approx(report["sim_time_s"] * 1e9, abs=1e6)
    assert np.allclose(np.diff(sim_ns), 1e9 / 30, atol=1e6)  # one row per tick at 30 Hz


def test_scene_moves_with_the_robot(pick_run):
    report, truth, rrd, _ = pick_run
    ents = rrd.entities()
    assert "world/robot/panda_hand/v0" in ents and "world/table/base/v0" in ents
    assert rrd.static("world/robot/panda_hand/v0", "Asset3D:blob") is not None
    assert rrd.static("world/objects/cup/base/v0", "Cylinders3D:radii") == pytest.approx([0.035])
    hand = rrd.rows("world/robot/panda_hand", "Transform3D:translation")
    assert len(hand) > 50
    z = [v[0][2] for _, v in hand]
    assert max(z) - min(z) > 0.1  # the hand went down to the cup and lifted it
    cup = rrd.rows("world/objects/cup/base", "Transform3D:translation")
    rise = cup[-1][1][0][2] - cup[0][1][0][2]
    assert rise == pytest.approx(report["objects"]["cup"]["position_m"][2]
                                 - report["objects"]["cup"]["initial_position_m"][2], abs=0.005)
    # The TCP path: one segment per tick after the first, ending where the TCP ended.
    path = rrd.rows("world/tcp/path", "LineStrips3D:strips")
    assert len(path) == report["ticks"] - 1
    assert np.allclose(path[-1][1][0][1], truth.tcp[report["ticks"]], atol=1e-5)
    chosen = rrd.latest("world/grasps/chosen", "Transform3D:translation", report["ticks"])
    grasps = rrd.latest("world/grasps/grasps", "Points3D:positions", report["ticks"])
    assert chosen is not None and np.allclose(chosen[0], grasps[0], atol=1e-6)


def test_camera_frame_of_detect_object(pick_run):
    report, truth, rrd, _ = pick_run
    (tick, blob), = rrd.rows("world/camera/rgb", "EncodedImage:blob")  # detect_object rendered once, on tick 1
    import io

    from PIL import Image

    img = Image.open(io.BytesIO(bytes(blob[0])))
    assert tick == 1 and img.format == "JPEG" and img.size == (320, 240)
    (_, buf), = rrd.rows("world/camera/segmentation", "SegmentationImage:buffer")
    seg = np.frombuffer(bytes(buf[0]), dtype=np.uint16)
    ctx = rrd.static("world/camera/segmentation", "AnnotationContext:context")
    names = {c["class_id"]: c["class_description"]["info"]["label"] for c in ctx[0]}
    cup = next(k for k, v in names.items() if v.startswith("cup"))
    assert 100 < np.count_nonzero(seg == cup) < seg.size // 4  # the cup is in view, and small
    (t, depth), = rrd.rows("world/camera/depth", "DepthImage:buffer")
    depth_m = np.frombuffer(bytes(depth[0]), dtype=np.uint16) / 1000.0
    assert t == 1 and 0.3 < np.median(depth_m[depth_m > 0]) < 3.0  # metres to the table and objects
    assert rrd.latest("world/camera", "Pinhole:resolution", 1) == [[320.0, 240.0]]


def test_default_blueprint_lays_out_tree_scene_plots_and_log(pick_run):
    views = pick_run[2].blueprint_views
    assert views["tree"] == "Graph" and views["scene"] == "3D" and views["events"] == "TextLog"
    assert views["node status and safety mode"] == "StateTimeline"
    assert views["forces (N)"] == views["distance to person (m)"] == "TimeSeries"
    assert views["camera rgb"] == "2D"


def test_success_summary_is_the_last_event(pick_run):
    report, _, rrd, _ = pick_run
    texts = rrd.texts("log/events")
    assert texts[-1][0] == report["ticks"] and texts[-1][2].startswith("SUCCESS: tree SUCCESS, exit 0")
    transitions = [t for _, _, t in rrd.texts("log/tree")]
    assert any("tree.sequence[4].lift: RUNNING -> SUCCESS" in t for t in transitions)


@pytest.fixture(scope="module")
def estop_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("estop")
    task = d / "estop.yaml"
    import textwrap

    from .conftest import SIM

    task.write_text(textwrap.dedent(ESTOP_TASK).replace("{SIM}", str(SIM)))
    from bt_manip.log.ros2 import McapRecorder

    truth = Truth()
    report = run_task(bt_manip.load_task(task), seed=0,
                      observers=[truth, RerunRecorder(d / "e.rrd"), McapRecorder(d / "e.mcap")])
    return report, truth, d


def test_estop_run_carries_its_event_and_the_forces_around_it(estop_run):
    report, truth, d = estop_run
    assert report["exit_code"] == 3 and report["failure"]["reason"] == "ESTOP"
    rrd = read_recording(d / "e.rrd")
    events = rrd.texts("log/events")
    safety = [e for e in events if e[2].startswith("SAFETY estop: force")]
    assert len(safety) == 1 and safety[0][1] == "ERROR"
    node = report["failure"]["node"]
    assert any(e[2].startswith(f"FAILURE {node}.safety") and "ESTOP" in e[2] for e in events) or \
        any(e[2].startswith(f"FAILURE {node}") and "ESTOP" in e[2] for e in events)
    n = report["ticks"]
    # The failing node, red, with its reason in the graph label.
    nodes = rrd.latest("tree", "GraphNodes:node_ids", n)
    labels = dict(zip(nodes, rrd.latest("tree", "GraphNodes:labels", n)))
    assert labels[f"{node}.safety"].endswith("FAILURE: ESTOP")
    assert rrd.node_statuses(n)[f"{node}.safety"] == "FAILURE"
    # The force that tripped it, and the limit, just before the end.
    ev = report["safety"]["events"][0]
    wrist = dict(rrd.series("signals/force/wrist_n"))
    assert wrist[n] >= ev["value"] - 1e-3 > ev["limit"]
    assert dict(rrd.series("signals/force/estop_n"))[n] == pytest.approx(ev["limit"])
    assert all(wrist[t] < ev["limit"] for t in range(1, n - 5))


def test_exception_in_a_skill_is_recorded_with_its_node(tmp_path, monkeypatch):
    from bt_manip.skills import lift

    def broken_plan(self):
        raise RuntimeError("lift plan exploded")

    monkeypatch.setattr(lift.Lift, "plan", broken_plan)
    path = tmp_path / "x.rrd"
    report = run_task(bt_manip.load_task(TASKS / "pick_cup.yaml"), seed=0, observers=[RerunRecorder(path)])
    assert report["status"] == "ERROR" and report["log"] == str(path)
    rrd = read_recording(path)
    last = rrd.texts("log/events")[-1][2]
    assert "EXCEPTION" in last and "lift plan exploded" in last
    tick = report["ticks"] + 1  # it raised during this tick
    assert rrd.node_statuses(tick)["tree.sequence[4].lift"] == "EXCEPTION"
    (t, doc), = rrd.rows("log/traceback", "TextDocument:text")
    assert t == tick and "RuntimeError: lift plan exploded" in doc[0] and "broken_plan" in doc[0]


def test_keep_failures_discards_the_file_of_a_successful_run(tmp_path, write_task):
    ok = tmp_path / "ok.rrd"
    rec = RerunRecorder.for_mode("failures", ok)
    report = run_task(bt_manip.load_task(TASKS / "pick_cup.yaml"), seed=0, observers=[rec])
    assert report["success"] and rec.kept is False and report["log"] is None and not ok.exists()

    bad = tmp_path / "bad.rrd"
    task = write_task("""\
        task: grab_air
        scene: {SIM}/table_cup.yaml
        tree:
          close_gripper: {max_force_n: 10}
        """)
    rec = RerunRecorder.for_mode("failures", bad)
    report = run_task(bt_manip.load_task(task), observers=[rec])
    assert not report["success"] and rec.kept is True and report["log"] == str(bad)
    assert "NO_CONTACT" in read_recording(bad).texts("log/events")[-1][2]

    assert RerunRecorder.for_mode("none", tmp_path / "n.rrd") is None
    assert RerunRecorder.for_mode("all", tmp_path / "a.rrd").keep == "all"
    with pytest.raises(ValueError, match="failures, all, none"):
        RerunRecorder.for_mode("some", tmp_path / "s.rrd")


def test_person_distance_and_protective_stop(tmp_path):
    from .conftest import SIM

    path = tmp_path / "h.rrd"
    report = run_task(bt_manip.load_task(TASKS / "pick_cup.yaml"), seed=0,
                      scene=SIM / "table_cup_human_approach.yaml", observers=[RerunRecorder(path)])
    rrd = read_recording(path)
    ents = rrd.entities()
    assert {"world/people/visitor/torso/base", "world/people/visitor/hand/base"} <= set(ents)
    hand = rrd.rows("world/people/visitor/hand/base", "Transform3D:translation")
    assert len(hand) > 20  # the person moves
    dist = rrd.series("signals/human/distance_m")
    assert min(v for _, v in dist) == pytest.approx(report["safety"]["min_human_distance_m"], abs=1e-3)
    stops = [e for e in report["safety"]["events"] if e["kind"] == "protective_stop"]
    assert stops, report["safety"]["events"]
    texts = [t for _, _, t in rrd.texts("log/events")]
    assert any(t.startswith("SAFETY protective_stop: human_distance") for t in texts)
    modes = [v[0] for _, v in rrd.rows("safety/mode", "StateChange:state")]
    assert modes[0] == "normal" and "protective_stop" in modes
    # When the stop began, the person was at the stop distance and the arm was held (cap ~ 0).
    t_stop = next(t for t, v in rrd.rows("safety/mode", "StateChange:state") if v == ["protective_stop"])
    assert dict(rrd.series("signals/speed/cap_mps"))[t_stop] < 0.01
    # (The monitor holds the arm a little before the 0.3 m stop distance: its look-ahead covers the
    # ~6 cm a person at 1.6 m/s closes while the arm comes to rest.)
    assert dict(rrd.series("signals/speed/limit_mps"))[t_stop] < 0.05
    assert dict(dist)[t_stop] < 0.3 + 0.1


def _obj_vertices(blob) -> np.ndarray:
    text = bytes(blob[0]).decode(errors="replace")
    return np.array([[float(x) for x in ln.split()[1:4]] for ln in text.splitlines() if ln.startswith("v ")])


def _quat_matrix(q) -> np.ndarray:
    from bt_manip.plant.geometry import quat_to_matrix

    return quat_to_matrix(q)


def _logged_points(rrd, link: str, tick: int) -> np.ndarray:
    """World positions of the vertices of every mesh logged under ``link``, at ``tick``."""
    pos = np.array(rrd.latest(link, "Transform3D:translation", tick)[0])
    rot = _quat_matrix(rrd.latest(link, "Transform3D:quaternion", tick)[0])
    pts = []
    k = 0
    while f"{link}/v{k}" in rrd.entities():
        shape = f"{link}/v{k}"
        v = _obj_vertices(rrd.static(shape, "Asset3D:blob")) * np.array(rrd.static(shape, "Transform3D:scale")[0])
        v = v @ _quat_matrix(rrd.static(shape, "Transform3D:quaternion")[0]).T
        pts.append((v + np.array(rrd.static(shape, "Transform3D:translation")[0])) @ rot.T + pos)
        k += 1
    return np.vstack(pts)


def test_logged_meshes_sit_where_pybullet_has_the_bodies(tmp_path):
    """Each logged mesh, placed by its logged link pose and shape offset, lies where pybullet has it."""
    import pybullet as p

    links = {"world/robot/base": -1, "world/robot/panda_link4": 3, "world/robot/panda_hand": 8}

    class Truth3D:
        def on_start(self, run):
            pass

        def on_tick(self, run):
            pl, c = run.plant, run.plant.client
            self.tick = run.tick
            self.points = {}
            for ent, li in links.items():  # pybullet's collision frame: the inertial frame x local frame
                if li < 0:
                    com = p.getBasePositionAndOrientation(pl.robot, physicsClientId=c)
                else:
                    com = p.getLinkState(pl.robot, li, computeForwardKinematics=1, physicsClientId=c)[:2]
                cs = p.getCollisionShapeData(pl.robot, li, physicsClientId=c)[0]
                wpos, worn = p.multiplyTransforms(com[0], com[1], cs[5], cs[6])
                with open(cs[4].decode(), "rb") as f:
                    v = _obj_vertices([f.read()])
                self.points[ent] = v @ _quat_matrix(worn).T + np.array(wpos)
            self.table = p.getAABB(pl.table, -1, physicsClientId=c)

        def on_end(self, run, report):
            pass

    truth = Truth3D()
    path = tmp_path / "m.rrd"
    run_task(bt_manip.load_task(TASKS / "pick_cup.yaml"), seed=0, observers=[RerunRecorder(path), truth])
    rrd = read_recording(path)
    for link, expected in truth.points.items():
        got = _logged_points(rrd, link, truth.tick)
        assert got.shape == expected.shape and np.max(np.linalg.norm(got - expected, axis=1)) < 1e-3, link
    lo, hi = truth.table  # the collision box is the table top; the drawn legs reach the floor
    table = _logged_points(rrd, "world/table/base", truth.tick)
    assert np.allclose(table.min(axis=0)[:2], lo[:2], atol=0.01) and np.allclose(table.max(axis=0), hi, atol=0.01)
    assert table.min(axis=0)[2] == pytest.approx(0.0, abs=0.01)


def test_markers_for_grasps_and_place_targets(tmp_path):
    """Grasp lists and place targets on the blackboard, the chosen grasp and spec targets of nodes."""
    import py_trees
    import rerun as rr

    from bt_manip.log.markers import MarkerLogger
    from bt_manip.types import Grasp, PlaceTarget

    class Node(py_trees.behaviour.Behaviour):
        def __init__(self, name, **attrs):
            super().__init__(name=name)
            self.__dict__.update(attrs)

        def update(self):
            return py_trees.common.Status.RUNNING

    class Spec:
        position_m = (0.52, -0.2)

    g1 = Grasp((0.5, 0.0, 0.7), (1.0, 0.0, 0.0, 0.0), 0.07, (0.0, 0.0, -1.0), 0.8, "top", "cup")
    g2 = Grasp((0.5, 0.01, 0.7), (1.0, 0.0, 0.0, 0.0), 0.06, (0.0, 0.0, -1.0), 0.4, "top", "cup")
    approach = Node("approach")
    transport = Node("transport", spec=Spec(), bt_kind="transport")
    path = tmp_path / "m.rrd"
    rec = rr.RecordingStream("test", recording_id="markers")
    rec.save(path)
    storage = py_trees.blackboard.Blackboard.storage
    storage["/bt_markers/grasps"] = [g1, g2]
    markers = MarkerLogger(rec, "/bt_markers", [approach, transport], table_z=0.625)
    try:
        rec.set_time("tick", sequence=1)
        markers.tick()
        rec.set_time("tick", sequence=2)
        approach.chosen = g2
        storage["/bt_markers/spot"] = PlaceTarget((0.53, -0.33, 0.628), container="tray")
        markers.tick()
        rec.set_time("tick", sequence=3)
        markers.tick()  # nothing changed: nothing logged again
    finally:
        for k in ("/bt_markers/grasps", "/bt_markers/spot"):
            storage.pop(k, None)
        rec.flush()
        rec.disconnect()
    rrd = read_recording(path)
    (t, pts), = rrd.rows("world/grasps/grasps", "Points3D:positions")
    assert t == 1 and np.allclose(pts, [g1.position_m, g2.position_m])
    assert rrd.rows("world/grasps/grasps", "Points3D:labels")[0][1] == ["q=0.80 top", "q=0.40 top"]
    (t, chosen), = rrd.rows("world/grasps/chosen", "Transform3D:translation")
    assert t == 2 and np.allclose(chosen, [g2.position_m])
    (t, spot), = rrd.rows("world/place_target/spot", "Points3D:positions")
    assert t == 2 and np.allclose(spot, [(0.53, -0.33, 0.628)])
    assert rrd.rows("world/place_target/spot", "Points3D:labels")[0][1] == ["place target in tray"]
    assert np.allclose(rrd.static("world/targets/01_transport", "Points3D:positions"), [(0.52, -0.2, 0.625)])
