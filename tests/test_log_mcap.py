"""``--mcap``: the arm's ROS 2 topics at the control rate, read back with the mcap ROS 2 decoder."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import bt_manip
from bt_manip.log.ros2 import TOPICS, McapRecorder
from bt_manip.runner import run_task

from .conftest import SIM, run_cli

ESTOP_TASK = """\
    task: press_estop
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


class FinalState:
    def on_start(self, run):
        pass

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        self.steps = run.plant.steps
        self.dt = run.plant.dt
        self.tcp = run.plant.arm.tcp_pose()


@pytest.fixture(scope="module")
def estop_mcap(tmp_path_factory):
    d = tmp_path_factory.mktemp("mcap")
    task = d / "t.yaml"
    task.write_text(textwrap.dedent(ESTOP_TASK).replace("{SIM}", str(SIM)))
    final = FinalState()
    report = run_task(bt_manip.load_task(task), seed=0, observers=[McapRecorder(d / "t.mcap"), final])
    msgs: dict[str, list] = {t: [] for t in TOPICS}
    with open(d / "t.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        for _schema, channel, message, ros in reader.iter_decoded_messages():
            msgs[channel.topic].append((message.log_time, ros))
    return report, final, header, summary, msgs


def test_topics_types_and_schemas(estop_mcap):
    report, final, header, summary, msgs = estop_mcap
    assert header.profile == "ros2"
    chans = {c.topic: c for c in summary.channels.values()}
    assert set(chans) == set(TOPICS)
    for topic, ctype in TOPICS.items():
        ch = chans[topic]
        schema = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "cdr" and schema.encoding == "ros2msg" and schema.name == ctype
    pose_def = summary.schemas[chans["/arm/current_pose"].schema_id].data.decode()
    for dep in ("MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: geometry_msgs/Pose",
                "MSG: geometry_msgs/Point", "MSG: geometry_msgs/Quaternion"):
        assert dep in pose_def
    wrench_def = summary.schemas[chans["/arm/force_torque"].schema_id].data.decode()
    assert "MSG: geometry_msgs/Vector3" in wrench_def and "Vector3 torque" in wrench_def


def test_every_control_step_is_published_with_sim_time_stamps(estop_mcap):
    report, final, header, summary, msgs = estop_mcap
    for topic in TOPICS:
        assert len(msgs[topic]) == final.steps + 1  # the start state, then every physics step
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in msgs["/arm/current_pose"]])
    assert np.allclose(np.diff(stamps), final.dt, atol=1e-6)
    assert stamps[-1] == pytest.approx(report["sim_time_s"], abs=1e-3)
    logs = [t for t, _ in msgs["/arm/current_pose"]]
    assert logs == sorted(logs) and logs[-1] == pytest.approx(stamps[-1] * 1e9, abs=2)
    last = msgs["/arm/current_pose"][-1][1]
    assert last.header.frame_id == "world"
    p = last.pose.position
    assert np.allclose([p.x, p.y, p.z], final.tcp[0], atol=1e-9)


def test_estop_and_force_around_it(estop_mcap):
    report, final, header, summary, msgs = estop_mcap
    ev = report["safety"]["events"][0]
    estop = [(t, m.data) for t, m in msgs["/emergency_stop"]]
    first = next(t for t, v in estop if v)
    assert not any(v for t, v in estop if t < first) and all(v for t, v in estop if t >= first)
    assert first == pytest.approx(ev["sim_time_s"] * 1e9, abs=1e6)
    forces = {t: np.linalg.norm([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z])
              for t, m in msgs["/arm/force_torque"]}
    assert forces[first] == pytest.approx(ev["value"], abs=1e-3)  # the event keeps 4 decimals
    assert max(v for t, v in forces.items() if t < first) < ev["limit"]
    # Target and command: the move's goal stays fixed while the command moves towards it.
    tz = {round(m.pose.position.z, 6) for _, m in msgs["/arm/target_pose"][:100]}
    cz = {round(m.pose.position.z, 6) for _, m in msgs["/arm/command_pose"][:100]}
    assert len(tz) <= 2 < len(cz)


def test_cli_mcap_flag(tmp_path):
    out = tmp_path / "arm.mcap"
    r = run_cli("run", "tasks/pick_cup.yaml", "--no-log", "--mcap", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"ROS 2 topics: {out}" in r.stdout
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    counts = summary.statistics.channel_message_counts
    assert len(counts) == 5 and len(set(counts.values())) == 1 and min(counts.values()) > 1000
