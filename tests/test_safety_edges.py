"""Safety at the edges, on the real plant: the operator alone resets an emergency stop, the monitor
fails safe (no measurement, NaN, a person it cannot place, a sensor that stops), protection holds by
construction (commands outside the Safety layer, an e-stop that ends the tree, what the arm carries),
and the handover exception covers the partner's hand only."""

from __future__ import annotations

import ast
import textwrap

import pytest

import bt_manip
from bt_manip.runner import run_task

from .conftest import ROOT, SIM, TASKS
from .safety_helpers import PICK, StepProbe, indent

PLUGIN = ROOT / "tests" / "safety_plugin.py"


def _scene_without_operator(write_task):
    text = (SIM / "table_cup_push.yaml").read_text()
    head, _, _ = text.partition("\noperator:")
    return write_task(head + "\n", name="push_no_op.yaml")


def _recover_task(write_task, scene, timeout_s=10.0, extra_plugins=""):
    return write_task(textwrap.dedent(f"""\
        task: recover
        scene: {scene}
        safety: {{max_force_n: 40}}
        {extra_plugins}
        tree:
          selector:
            on_failure: [ESTOP]
            children:
              - sequence:
        """) + indent(PICK, 12) + textwrap.indent(textwrap.dedent(f"""\
              - reset_estop: {{timeout_s: {timeout_s}}}
        """), "      "), name="recover.yaml")


# -- the operator ------------------------------------------------------------------------------
def test_without_an_operator_the_stop_stays_latched_and_the_run_ends_with_exit_3(write_task):
    """The push scene with nobody to press reset: the person leaves (the cause is gone) but
    reset_estop cannot clear the stop; it fails on its timeout saying nobody acknowledged it, the
    tree ends at that tick, the stop is still latched, exit 3."""
    scene = _scene_without_operator(write_task)
    probe = StepProbe()
    r = run_task(bt_manip.load_task(_recover_task(write_task, scene, timeout_s=10.0)), seed=0, observers=[probe])
    assert r["exit_code"] == 3 and r["safety"]["estop"] is True
    s = r["safety"]
    assert s["estop_resets"] == 0 and not any(e["kind"] in ("reset", "reset_refused") for e in s["events"])
    f = next(f for f in r["failures"] if f["reason"] == "ESTOP_NOT_CLEARED")
    assert "no operator acknowledged it (the cause is gone)" in f["message"]
    estop = next(e for e in s["events"] if e["kind"] == "estop")
    # The person was gone for seconds before the timeout: the cause was gone, the latch stayed.
    gone = [row for row in probe.rows if row["t"] > estop["sim_time_s"] and (row["d"] is None or row["d"] > 0.5)]
    assert len(gone) > 240 and all(row["estop"] for row in gone)
    assert r["sim_time_s"] == pytest.approx(estop["sim_time_s"] + 10.0, abs=0.2)


RESETTER = '''\
"""A leaf that tries to reset the e-stop itself (what a task must not be able to do)."""
from py_trees.common import Status
from bt_manip.skills.base import Skill
from bt_manip.spec.base import NodeSpec


class SelfResetSpec(NodeSpec):
    """Call the monitor's acknowledge_estop from inside the tree."""


class SelfReset(Skill):
    """Never succeeds: the call raises."""

    def poll(self):
        self.plant.safety.acknowledge_estop("the task")
        return Status.SUCCESS


def register(registry):
    registry.register("self_reset", SelfResetSpec, SelfReset)
'''


def test_the_task_cannot_reset_its_own_stop(write_task):
    plugin = write_task(RESETTER, name="resetter.py")
    t = write_task(textwrap.dedent(f"""\
        task: cheat
        scene: {SIM}/table_cup_obstacle.yaml
        plugins: [{plugin}]
        tree:
          selector:
            on_failure: [ESTOP]
            children:
              - sequence:
        """) + indent(PICK, 12) + "      - self_reset: {}\n")
    r = run_task(bt_manip.load_task(t), seed=0)
    assert r["exit_code"] == 3 and r["safety"]["estop"] is True and r["safety"]["estop_resets"] == 0
    assert r["status"] == "ERROR"  # the call raised in the leaf
    (ev,) = [e for e in r["safety"]["events"] if e["kind"] == "reset_refused"]
    assert ev["detail"].startswith("acknowledge_estop called by the task from tree.selector.children[1].self_reset "
                                   "during a tick of the tree")
    assert "deliberate action" in ev["detail"]


class _Operator:
    """An observer that presses reset through the Python API at given sim times."""

    def __init__(self, at_s):
        self.at = list(at_s)
        self.results = []

    def on_start(self, run):
        pass

    def on_tick(self, run):
        if self.at and run.sim_time >= self.at[0]:
            self.at.pop(0)
            self.results.append((run.sim_time, run.acknowledge_estop("test operator")))

    def on_end(self, run, report):
        pass


def test_run_acknowledge_estop_between_ticks_resets_once_the_cause_is_gone(write_task):
    """pick_cup_recover's tree in the push scene without a scripted operator; the operator presses
    reset through run.acknowledge_estop() at 5 s (the person still pushing: refused) and at 12 s
    (gone: accepted). The tree then lifts the cup: exit 0."""
    scene = _scene_without_operator(write_task)
    op = _Operator([5.0, 12.0])
    r = run_task(bt_manip.load_task(TASKS / "pick_cup_recover.yaml"), seed=0, scene=scene, observers=[op])
    assert [ok for _, ok in op.results] == [False, True]
    assert r["exit_code"] == 0 and r["success"], r["failure"]
    s = r["safety"]
    refused = [e for e in s["events"] if e["kind"] == "reset_refused"]
    reset = [e for e in s["events"] if e["kind"] == "reset"]
    assert len(refused) == 1 and "test operator pressed reset, cause still present: person at" in refused[0]["detail"]
    assert len(reset) == 1 and reset[0]["detail"].startswith("acknowledged by test operator")
    assert reset[0]["sim_time_s"] == pytest.approx(12.0, abs=0.05)


def test_scripted_operator_at_fixed_times(write_task):
    """``operator: {acknowledge_estop_at_s: [...]}``: a press at 4 s (refused, the person pushes)
    and one at 14 s (accepted)."""
    text = (SIM / "table_cup_push.yaml").read_text().partition("\noperator:")[0]
    scene = write_task(text + "\noperator:\n  acknowledge_estop_at_s: [14.0, 4.0]\n", name="push_at.yaml")
    r = run_task(bt_manip.load_task(TASKS / "pick_cup_recover.yaml"), seed=0, scene=scene)
    assert r["exit_code"] == 0, r["failure"]
    ev = [(e["kind"], round(e["sim_time_s"], 2)) for e in r["safety"]["events"] if e["kind"].startswith("reset")]
    assert ev == [("reset_refused", 4.0), ("reset", 14.0)]


# -- fail safe ---------------------------------------------------------------------------------
FIRST_TICK = '''\
"""Records what the monitor says at the leaf's first tick."""
from py_trees.common import Status
from bt_manip.skills.base import Skill
from bt_manip.spec.base import NodeSpec

class PeekSpec(NodeSpec):
    """Look at the monitor once."""


class Peek(Skill):
    """FAILURE at once, with what it saw as the message (reason SEEN)."""

    def poll(self):
        m = self.plant.safety
        return self.fail("SEEN", repr((self.plant.steps, m.human_distance_m, m.speed_limit_mps, m.protective_stop)))


def register(registry):
    registry.register("peek", PeekSpec, Peek)
'''

NEAR_SCENE = """\
scene: near
humans:
  - name: visitor
    start_m: [{x}, {y}]
"""


@pytest.mark.parametrize("x, y, stopped", [(0.5, -1.0, False), (0.35, -0.45, True)])
def test_the_first_tick_has_a_distance(write_task, x, y, stopped):
    """Before any physics step the monitor has measured: the first tick sees the person's distance,
    the law's speed limit for it, and a protective stop when they stand within 0.3 m."""
    plugin = write_task(FIRST_TICK, name=f"peek_{stopped}.py")
    scene = write_task(NEAR_SCENE.format(x=x, y=y), name=f"near_{stopped}.yaml")
    t = write_task(f"task: peek\nscene: {scene}\nplugins: [{plugin}]\ntree:\n  peek: {{}}\n", name=f"peek_{stopped}.yaml")
    r = run_task(bt_manip.load_task(t), seed=0)
    assert r["ticks"] == 1 and r["failure"]["reason"] == "SEEN"
    steps, d, limit, prot = ast.literal_eval(r["failure"]["message"])
    assert steps == 0 and d is not None and 0.05 < d < 1.0, (steps, d)
    assert prot is stopped, d
    assert limit == pytest.approx(0.0 if stopped else min(0.25, 0.5 * (d - 0.3) / 1.7), abs=1e-9)


SABOTEUR = '''\
"""A leaf that breaks the world at ``at_s``: moves a person to NaN or inf, hides a person, stops the
wrist sensor, or feeds it NaN (a broken plugin, or a broken sensor)."""
import math

import pybullet as p
from py_trees.common import Status
from pydantic import Field
from bt_manip.skills.base import Skill
from bt_manip.spec.base import NodeSpec


class SabotageSpec(NodeSpec):
    """What to break, and when."""

    what: str = Field("nan_person")
    at_s: float = Field(1.0)


class Sabotage(Skill):
    """RUNNING forever (the e-stop ends the run)."""

    def start(self):
        self.done = False
        self.plant.step_hooks.append(self._hook)

    def _hook(self, plant):
        if self.done or plant.sim_time < self.spec.at_s:
            return
        self.done = True
        c = plant.client
        what = self.spec.what
        if what in ("nan_person", "inf_person"):
            h = plant.humans[0]
            v = math.nan if what == "nan_person" else math.inf
            h.pos = [v, 0.0]  # the person's runtime poses the body there from now on
            p.resetBasePositionAndOrientation(h.torso, [v, 0.0, 1.0], [0, 0, 0, 1], physicsClientId=c)
        elif what == "ghost":
            vis = p.createVisualShape(p.GEOM_SPHERE, radius=0.1, physicsClientId=c)
            ghost = p.createMultiBody(0, -1, vis, [0.6, -0.3, 0.9], physicsClientId=c)
            plant.human_body_ids.append(ghost)
        elif what == "stale_wrist":
            plant.wrist.update = lambda: None
        elif what == "nan_wrist":
            plant.arm.wrench_raw = lambda: [math.nan] * 6

    def poll(self):
        return Status.RUNNING


def register(registry):
    registry.register("sabotage", SabotageSpec, Sabotage)
'''

FAR_SCENE = """\
scene: far
humans:
  - name: walker
    start_m: [2.5, -2.0]
    path:
      - {wait_s: 30.0}
"""


@pytest.mark.parametrize("what, cause, text", [
    ("nan_person", "person_unplaceable", "cannot place walker's torso: its position is (nan"),
    ("inf_person", "person_unplaceable", "cannot place walker's torso: its position is (inf"),
    ("ghost", "person_unplaceable", "the distance query returned nothing"),
    ("stale_wrist", "sensor", "gave no new reading for 2 physics steps"),
    ("nan_wrist", "sensor", "wrist force reading is not finite"),
])
def test_what_the_monitor_cannot_measure_is_an_estop(write_task, what, cause, text):
    """A person moved to NaN or inf, a person whose distance query answers nothing, a wrist sensor
    that stops updating or reads NaN: each latches an emergency stop within two physics steps,
    with the cause named; the tree (a leaf that runs forever) ends at the next tick; exit 3."""
    plugin = write_task(SABOTEUR, name=f"sabotage_{what}.py")
    scene = write_task(FAR_SCENE, name=f"far_{what}.yaml")
    t = write_task(textwrap.dedent(f"""\
        task: sabotage
        scene: {scene}
        plugins: [{plugin}]
        tree:
          sabotage: {{what: {what}, at_s: 1.0}}
        """), name=f"sabotage_{what}.yaml")
    r = run_task(bt_manip.load_task(t), seed=0)
    assert r["exit_code"] == 3, r["failure"]
    ev = next(e for e in r["safety"]["events"] if e["kind"] == "estop")
    assert ev["cause"] == cause and text in ev["detail"], ev
    assert 1.0 <= ev["sim_time_s"] <= 1.0 + 3 / 240 + 1e-9
    assert r["failure"]["reason"] == "ESTOP"
    assert r["sim_time_s"] <= ev["sim_time_s"] + 1 / 30 + 1e-9  # ended at the next tick
    if cause == "person_unplaceable":
        assert r["safety"]["min_human_distance_m"] == 0.0  # the worst case, not 'nobody'


# -- protection by construction ----------------------------------------------------------------
UNWRAPPED = '''\
"""Motion skills registered as not motions (a broken plugin)."""
import numpy as np
from py_trees.common import Status
from pydantic import Field
from bt_manip.skills.base import Skill
from bt_manip.skills.motion import MotionSkill
from bt_manip.spec.base import NodeSpec


class NudgeSpec(NodeSpec):
    """Move the TCP up by ``dz_m``."""

    dz_m: float = Field(0.05)


class Nudge(Skill):
    """A Skill that moves the arm itself. SUCCESS when the move ends."""

    def start(self):
        arm = self.plant.arm
        self.m = arm.move_to(arm.cmd_pos + np.array([0, 0, self.spec.dz_m]), arm.cmd_orn, 0.1)

    def poll(self):
        return Status.RUNNING if self.m.state == "running" else Status.SUCCESS


class Rise(MotionSkill):
    """A MotionSkill (one phase, up by ``dz_m``)."""

    def plan(self):
        arm = self.plant.arm
        self.phases = [("rise", arm.cmd_pos + np.array([0, 0, self.spec.dz_m]), arm.cmd_orn, 0.1)]


def register(registry):
    registry.register("nudge", NudgeSpec, Nudge, motion=False)
    registry.register("rise", NudgeSpec, Rise, motion=False)
'''


def _unwrapped_task(write_task, leaf):
    plugin = write_task(UNWRAPPED, name="unwrapped.py")
    return write_task(textwrap.dedent(f"""\
        task: unwrapped
        scene: {SIM}/table_cup.yaml
        plugins: [{plugin}]
        tree:
          {leaf}: {{dz_m: 0.05}}
        """), name=f"{leaf}.yaml")


def test_a_motion_command_from_outside_the_safety_layer_ends_the_run(write_task):
    """A Skill registered as not a motion commands the arm: the arm refuses the command, an e-stop
    latches naming the node and the command, the run ends in that first tick with exit 3, and the
    arm has not moved."""
    probe = StepProbe()
    r = run_task(bt_manip.load_task(_unwrapped_task(write_task, "nudge")), seed=0, observers=[probe])
    assert r["exit_code"] == 3 and r["ticks"] == 0 and r["ended_in_tick"] == 1
    ev = next(e for e in r["safety"]["events"] if e["kind"] == "estop")
    assert ev["cause"] == "unguarded_command"
    assert ev["detail"].startswith("tree.nudge: move_to refused: a motor command outside the safety layer")
    assert r["failure"]["reason"] == "ESTOP" and "unguarded command" in r["failure"]["message"]
    assert probe.rows == []  # not one physics step ran


def test_a_motion_skill_registered_as_not_a_motion_is_wrapped_anyway(write_task):
    from bt_manip.builder import build_tree
    from bt_manip.safety.decorator import Safety

    spec = bt_manip.load_task(_unwrapped_task(write_task, "rise"))
    tree = build_tree(spec)
    assert isinstance(tree.root, Safety) and tree.root.decorated.bt_motion
    probe = StepProbe()
    r = run_task(spec, seed=0, observers=[probe])
    assert r["exit_code"] == 0, r["failure"]
    z = probe.series("tcp")[:, 2]
    assert z[-1] - z[0] == pytest.approx(0.05, abs=0.003)


def test_a_patched_builder_that_drops_the_wrapper_fails_at_the_first_command(monkeypatch):
    """The builder patched to wrap nothing: pick_cup on the obstacle scene fails at approach's
    first command with an e-stop naming approach, not after the 120 s limit."""
    import bt_manip.builder as builder

    monkeypatch.setattr(builder, "Safety", lambda node, ctx: node)
    monkeypatch.setattr(builder, "_is_motion_class", lambda b: False)
    r = run_task(bt_manip.load_task(TASKS / "pick_cup.yaml"), seed=0, scene=SIM / "table_cup_obstacle.yaml")
    assert r["exit_code"] == 3
    ev = next(e for e in r["safety"]["events"] if e["kind"] == "estop")
    assert ev["cause"] == "unguarded_command" and ".approach" in ev["detail"] and " refused: " in ev["detail"]
    assert r["sim_time_s"] < 5.0 and r["ticks"] < 150


def test_an_estop_ends_the_tree_at_the_next_tick(write_task):
    """pick_cup into the obstacle with a fallback that would run forever (a `running` leaf, which
    moves nothing): the collision e-stop ends the tree at the next tick, exit 3."""
    t = write_task(textwrap.dedent(f"""\
        task: endless
        scene: {SIM}/table_cup_obstacle.yaml
        tree:
          selector:
            on_failure: [ESTOP]
            children:
              - sequence:
        """) + indent(PICK, 12) + "      - running: {}\n")
    r = run_task(bt_manip.load_task(t), seed=0)
    assert r["exit_code"] == 3 and r["status"] == "FAILURE"
    ev = next(e for e in r["safety"]["events"] if e["kind"] == "estop")
    assert ev["cause"] == "collision"
    assert r["sim_time_s"] - ev["sim_time_s"] <= 1 / 30 + 1e-9  # one tick (30 Hz) after the latch
    assert any(f["kind"] == "estop" and f["message"].startswith("the tree ended: estop: collision")
               for f in r["failures"])


CARRY_SCENE = """\
scene: carry_into_brick
objects:
  - {name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.10, mass_kg: 0.2,
     position_m: [0.5, 0.0]}
  - {name: brick, category: box, shape: box, size_m: [0.06, 0.06, 0.06], mass_kg: 3.0,
     position_m: [0.5, -0.16]}
"""

SHIFT = '''\
"""A sideways move of the TCP (a motion)."""
import numpy as np
from pydantic import Field
from bt_manip.skills.motion import MotionSkill
from bt_manip.spec.base import NodeSpec


class ShiftSpec(NodeSpec):
    """Move the TCP by ``dy_m`` along y at 5 cm/s."""

    dy_m: float = Field(-0.25)


class Shift(MotionSkill):
    """One phase; SUCCESS at its end."""

    def plan(self):
        arm = self.plant.arm
        self.phases = [("shift", arm.cmd_pos + np.array([0, self.spec.dy_m, 0]), arm.cmd_orn, 0.05)]


def register(registry):
    registry.register("shift", ShiftSpec, Shift, motion=True)
'''


def test_a_held_object_that_hits_something_is_a_collision_naming_the_pair(write_task):
    """The cup lifted 3 cm and carried sideways into a 6 cm brick, whose top is below the fingers:
    the cup, not a robot link, touches it; an e-stop names the pair; exit 3."""
    scene = write_task(CARRY_SCENE, name="carry_scene.yaml")
    plugin = write_task(SHIFT, name="shift_plugin.py")
    t = write_task(textwrap.dedent(f"""\
        task: carry
        scene: {scene}
        plugins: [{plugin}]
        tree:
          sequence:
        """) + PICK.replace("height_m: 0.15", "height_m: 0.03") + "    - shift: {dy_m: -0.25}\n", name="carry.yaml")
    r = run_task(bt_manip.load_task(t), seed=0)
    assert r["exit_code"] == 3, r["failure"]
    ev = next(e for e in r["safety"]["events"] if e["kind"] == "estop")
    assert ev["cause"] == "collision" and ev["detail"].startswith("cup (held) touched brick, normal force "), ev
    assert ev["node"] == "tree.sequence[5].shift"


# -- the handover exception is for the partner only ----------------------------------------------
def test_a_bystander_during_the_handover_hold_keeps_every_rule():
    """handover_cup with a bystander who walks up during the hold and reaches for the robot's hand
    (sim/table_cup_handover_bystander.yaml): an e-stop on distance naming the bystander latches
    once they are within 0.1 m, while the hold is on (the partner's hand is exempt, not they); the run
    ends at the next tick, exit 3. (With the exception covering everyone the bystander reached
    0.0 m of the hand and the run exited 0.)"""
    for seed in (0, 1):
        probe = StepProbe()
        r = run_task(bt_manip.load_task(TASKS / "handover_cup.yaml"), seed=seed,
                     scene=SIM / "table_cup_handover_bystander.yaml", observers=[probe])
        assert r["exit_code"] == 3, r["failure"]
        ev = next(e for e in r["safety"]["events"] if e["kind"] == "estop")
        assert ev["cause"] == "human_distance" and ev["detail"].startswith("bystander's ")
        assert 0.09 < ev["value"] < 0.1 and ev["node"] == "tree.sequence[5].handover"
        # The partner's hand was not the one near: the hold was on, the exception in force.
        at = next(row for row in probe.rows if row["t"] >= ev["sim_time_s"] - 1e-9)
        assert at["hold"]
        after = [row["bystander_d"] for row in probe.rows if row["t"] >= ev["sim_time_s"] - 1e-9]
        assert min(after) > 0.08  # held still from the latch on; the bystander never reached it
        assert r["sim_time_s"] - ev["sim_time_s"] <= 1 / 30 + 1e-9
