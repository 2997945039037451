"""The arm's topics as a ROS 2 recording (MCAP, CDR, ROS 2 message schemas), without ROS.

``McapRecorder(path)`` is a runner observer; it installs a plant step hook that writes, at the
control rate (every physics step by default, the rate at which the arm controller runs; every
``period_steps`` steps otherwise), the topics a ROS 2 manipulation node would publish:

=========================  ===============================  ============================================
topic                      type                             content
=========================  ===============================  ============================================
``/arm/current_pose``      ``geometry_msgs/msg/PoseStamped``  measured TCP pose
``/arm/target_pose``       ``geometry_msgs/msg/PoseStamped``  goal of the current move (else the command)
``/arm/command_pose``      ``geometry_msgs/msg/PoseStamped``  pose commanded this control step
``/arm/force_torque``      ``geometry_msgs/msg/WrenchStamped``  filtered, tared wrist force/torque
``/emergency_stop``        ``std_msgs/msg/Bool``              the safety monitor's latched e-stop
=========================  ===============================  ============================================

Poses and wrenches are in the ``world`` frame (``header.frame_id``); stamps, log and publish times
are sim time (nanoseconds from the start of the episode). The schemas are the ROS 2 (Humble and
later) message definitions with their dependent types (``std_msgs/Header``,
``builtin_interfaces/Time``, ...) appended the way ``ros2 bag`` stores them, so ``ros2 bag info``,
``ros2 bag play`` and Foxglove read the file. Messages are written through ``mcap-ros2-support``.
When the file cannot be written (a full disk) the bag stops there, the run goes on,
the partial record at the end is cut off (:func:`truncate_mcap`) and the report's
``observer_errors`` says so (exit 4): with no summary, a reader streams it up to its last complete
chunk (``NonSeekingReader(f).iter_messages(log_time_order=False)``).
"""

from __future__ import annotations

from pathlib import Path

from mcap_ros2.writer import Writer

from .signals import deferred_signals

_SEP = "=" * 80 + "\n"


def _msgdef(main: str, *deps: tuple[str, str]) -> str:
    return main + "".join(f"{_SEP}MSG: {name}\n{text}" for name, text in deps)


TIME = "int32 sec\nuint32 nanosec\n"
HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
POINT = "float64 x\nfloat64 y\nfloat64 z\n"
QUATERNION = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
POSE = "Point position\nQuaternion orientation\n"
VECTOR3 = "float64 x\nfloat64 y\nfloat64 z\n"
WRENCH = "Vector3 force\nVector3 torque\n"

POSE_STAMPED_DEF = _msgdef(
    "std_msgs/Header header\nPose pose\n",
    ("std_msgs/Header", HEADER),
    ("builtin_interfaces/Time", TIME),
    ("geometry_msgs/Pose", POSE),
    ("geometry_msgs/Point", POINT),
    ("geometry_msgs/Quaternion", QUATERNION),
)
WRENCH_STAMPED_DEF = _msgdef(
    "std_msgs/Header header\nWrench wrench\n",
    ("std_msgs/Header", HEADER),
    ("builtin_interfaces/Time", TIME),
    ("geometry_msgs/Wrench", WRENCH),
    ("geometry_msgs/Vector3", VECTOR3),
)
BOOL_DEF = "bool data\n"

TOPICS = {
    "/arm/current_pose": "geometry_msgs/msg/PoseStamped",
    "/arm/target_pose": "geometry_msgs/msg/PoseStamped",
    "/arm/command_pose": "geometry_msgs/msg/PoseStamped",
    "/arm/force_torque": "geometry_msgs/msg/WrenchStamped",
    "/emergency_stop": "std_msgs/msg/Bool",
}
FRAME = "world"


def _pose(stamp: dict, pos, orn) -> dict:
    return {"header": {"stamp": stamp, "frame_id": FRAME},
            "pose": {"position": {"x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2])},
                     "orientation": {"x": float(orn[0]), "y": float(orn[1]), "z": float(orn[2]),
                                     "w": float(orn[3])}}}


_MCAP_MAGIC = b"\x89MCAP0\r\n"


def truncate_mcap(path: str | Path) -> int:
    """Cut a partial record (and anything after it) off the end of an MCAP file, so that a reader
    scanning it reads every complete record (chunk) before; return the bytes kept."""
    import os
    import struct

    size = os.path.getsize(path)
    with open(path, "rb") as f:
        if f.read(len(_MCAP_MAGIC)) != _MCAP_MAGIC:
            good = 0
        else:
            good = off = len(_MCAP_MAGIC)
            while off + 9 <= size:
                f.seek(off)
                opcode, n = struct.unpack("<BQ", f.read(9))
                if opcode == 0 or off + 9 + n > size:  # opcode 0 is not a record: zeros of a failed write
                    break
                off += 9 + n
                good = off
    if good < size:
        os.truncate(path, good)
    return good


class McapRecorder:
    """Runner observer writing the arm's ROS 2 topics to ``path`` at the control rate."""

    def __init__(self, path: str | Path, *, period_steps: int = 1):
        self.path = Path(path)
        self.period_steps = max(1, int(period_steps))
        self.writer: Writer | None = None
        self.samples = 0
        self._target_cache: tuple[int, tuple] | None = None
        #: Why the bag could not be written (then it is incomplete), or None.
        self.error: str | None = None

    # -- observer protocol -------------------------------------------------------------------
    def on_start(self, run) -> None:
        with deferred_signals():
            self._start(run)

    def _start(self, run) -> None:
        self.plant = run.plant
        if self.plant is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        # Small chunks: what was written survives a hard kill up to the last ~64 kB.
        self.writer = w = Writer(self._file, chunk_size=64 * 1024)
        pose = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED_DEF)
        wrench = w.register_msgdef("geometry_msgs/msg/WrenchStamped", WRENCH_STAMPED_DEF)
        boolean = w.register_msgdef("std_msgs/msg/Bool", BOOL_DEF)
        self.schemas = {"pose": pose, "wrench": wrench, "bool": boolean}
        w.add_metadata("bt_manip", {"task": run.task.task, "seed": str(run.seed),
                                    "control_period_s": repr(self.plant.dt * self.period_steps)})
        self._steps = 0
        self.write(self.plant)  # the state at the start
        self.plant.step_hooks.append(self._hook)

    def on_tick(self, run) -> None:
        pass

    def on_end(self, run, report: dict) -> None:
        with deferred_signals():
            self._end(run, report)

    def _end(self, run, report: dict) -> None:
        if self.writer is None:
            return
        try:
            if self._hook in self.plant.step_hooks:
                self.plant.step_hooks.remove(self._hook)
        finally:
            try:
                if self.error is None:
                    self.writer.finish()
                self._file.close()
            except OSError as exc:
                self.error = self.error or (exc.strerror or str(exc))
            self.writer = None
            report["mcap"] = str(self.path)
            if self.error is not None:
                try:
                    kept = f"{truncate_mcap(self.path)} bytes of complete records kept"
                except OSError:
                    kept = "unreadable"
                report.setdefault("observer_errors", []).append(
                    f"MCAP {self.path}: incomplete ({self.error}) after {self.samples} control steps; "
                    f"{kept}, no summary (a reader must scan it)")

    # -- per control step ----------------------------------------------------------------------
    def _hook(self, plant) -> None:
        self._steps += 1
        if self._steps % self.period_steps == 0 and self.error is None:
            with deferred_signals():  # never half a record
                try:
                    self.write(plant)
                except OSError as exc:  # a full disk: the bag stops here, the run goes on
                    self.error = exc.strerror or str(exc)

    def _target(self, arm):
        m = arm.motion
        if m is not None:
            return m.goal_pos, m.goal_orn
        jm = arm.joint_motion
        if jm is not None:
            key = id(jm)
            if self._target_cache is None or self._target_cache[0] != key:
                self._target_cache = (key, arm.kin.fk(jm["q1"]))
            return self._target_cache[1]
        return arm.cmd_pos, arm.cmd_orn

    def write(self, plant) -> None:
        w, s = self.writer, self.schemas
        t_ns = int(round(plant.sim_time * 1e9))
        stamp = {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}
        arm = plant.arm
        pos, orn = arm.tcp_pose()
        tpos, torn = self._target(arm)
        f = plant.wrist.filtered - plant.wrist.tare
        mon = plant.safety
        seq = self.samples
        w.write_message("/arm/current_pose", s["pose"], _pose(stamp, pos, orn), log_time=t_ns,
                        publish_time=t_ns, sequence=seq)
        w.write_message("/arm/target_pose", s["pose"], _pose(stamp, tpos, torn), log_time=t_ns,
                        publish_time=t_ns, sequence=seq)
        w.write_message("/arm/command_pose", s["pose"], _pose(stamp, arm.cmd_pos, arm.cmd_orn), log_time=t_ns,
                        publish_time=t_ns, sequence=seq)
        w.write_message("/arm/force_torque", s["wrench"], {
            "header": {"stamp": stamp, "frame_id": FRAME},
            "wrench": {"force": {"x": float(f[0]), "y": float(f[1]), "z": float(f[2])},
                       "torque": {"x": float(f[3]), "y": float(f[4]), "z": float(f[5])}}},
            log_time=t_ns, publish_time=t_ns, sequence=seq)
        w.write_message("/emergency_stop", s["bool"], {"data": bool(mon is not None and mon.estopped)},
                        log_time=t_ns, publish_time=t_ns, sequence=seq)
        self.samples += 1
