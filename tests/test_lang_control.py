"""Control flow tick by tick, with scripted leaves (py_trees ``tests/test_decorators.py`` style).

A scripted leaf returns the statuses it is given, one per tick, and counts its ticks and its
terminations; the trees are written as YAML and loaded like any task. No plant: these are pure
tree semantics.
"""

from __future__ import annotations

import textwrap

import py_trees
import pytest
from py_trees.common import Status
from pydantic import Field

import bt_manip
from bt_manip.builder import build_tree, setup_tree
from bt_manip.context import SimClock, reason_of
from bt_manip.errors import TaskError
from bt_manip.plugins import base_registry
from bt_manip.skills.base import Skill
from bt_manip.spec.base import NodeSpec

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING
_CODES = {"S": S, "F": F, "R": R}


class ScriptSpec(NodeSpec):
    """Return the scripted statuses (S, F, R), one per tick; the last one repeats."""

    script: str = Field(..., pattern=r"^[SFR]+$")
    reason: str = "SCRIPTED"


class Script(Skill):
    """SUCCESS, FAILURE (with ``SCRIPTED`` or the spec's reason) or RUNNING as scripted."""

    needs_plant = False

    def __init__(self, spec, ctx):
        super().__init__(spec, ctx)
        self.ticks = 0
        self.halts = 0

    def poll(self) -> Status:
        code = self.spec.script[min(self.ticks, len(self.spec.script) - 1)]
        self.ticks += 1
        if _CODES[code] == F:
            return self.fail(self.spec.reason, f"scripted failure at tick {self.ticks}")
        return _CODES[code]

    def cancel(self) -> None:
        self.halts += 1


def registry():
    reg = base_registry()
    reg.register("script", ScriptSpec, Script)
    return reg


class Tree:
    """A loaded tree, ticked by hand; nodes found by name."""

    def __init__(self, tmp_path, tree: str, blackboard: str = "{}"):
        p = tmp_path / "t.yaml"
        p.write_text(f"task: t\nblackboard: {blackboard}\ntree:\n" + textwrap.indent(textwrap.dedent(tree), "  "))
        self.spec = bt_manip.load_task(p, registry())
        self.tree = build_tree(self.spec)
        setup_tree(self.tree, None)
        self.clock: SimClock = self.tree.bt_run.clock

    def tick(self, n: int = 1) -> Status:
        for _ in range(n):
            self.tree.tick()
            self.clock.advance(0.1)
        return self.tree.root.status

    def node(self, name: str):
        for n in self.tree.root.iterate():
            if n.name == name:
                return n
        raise KeyError(name)

    def bb(self, key: str):
        return py_trees.blackboard.Blackboard.get(f"{self.tree.bt_run.namespace}/{key}")

    def set_bb(self, key: str, value) -> None:
        py_trees.blackboard.Blackboard.set(f"{self.tree.bt_run.namespace}/{key}", value)


# -- sequence / selector memory -----------------------------------------------------------------
def test_sequence_with_memory_resumes_at_the_running_child(tmp_path):
    t = Tree(tmp_path, """\
        sequence:
          - script: {name: a, script: S}
          - script: {name: b, script: RRS}
        """)
    assert [t.tick() for _ in range(3)] == [R, R, S]
    assert t.node("a").ticks == 1 and t.node("b").ticks == 3


def test_reactive_sequence_rechecks_and_halts(tmp_path):
    t = Tree(tmp_path, """\
        sequence:
          memory: false
          children:
            - script: {name: a, script: SSF}
            - script: {name: b, script: R}
        """)
    assert t.tick() == R and t.tick() == R
    assert t.tick() == F  # a fails on its third tick: b, running, is halted
    assert t.node("a").ticks == 3 and t.node("b").ticks == 2
    assert t.node("b").halts == 1 and t.node("b").status == Status.INVALID


def test_reactive_selector_returns_to_higher_priority(tmp_path):
    t = Tree(tmp_path, """\
        selector:
          memory: false
          children:
            - script: {name: a, script: FFS}
            - script: {name: b, script: R}
        """)
    assert [t.tick(), t.tick()] == [R, R]
    assert t.tick() == S
    assert t.node("b").halts == 1 and t.node("b").ticks == 2


def test_selector_with_memory_does_not_recheck(tmp_path):
    t = Tree(tmp_path, """\
        selector:
          - script: {name: a, script: FS}
          - script: {name: b, script: RRS}
        """)
    assert [t.tick() for _ in range(3)] == [R, R, S]
    assert t.node("a").ticks == 1


# -- fallback on failure reasons ------------------------------------------------------------------
def test_on_failure_falls_back_on_listed_reason(tmp_path):
    t = Tree(tmp_path, """\
        selector:
          on_failure: [NO_CONTACT, SLIPPED]
          children:
            - script: {name: a, script: F, reason: SLIPPED}
            - script: {name: b, script: S}
        """)
    assert t.tick() == S
    assert t.node("b").ticks == 1


def test_on_failure_stops_on_other_reasons(tmp_path):
    t = Tree(tmp_path, """\
        selector:
          on_failure: [NO_CONTACT]
          children:
            - script: {name: a, script: F, reason: IK_UNREACHABLE}
            - script: {name: b, script: S}
        """)
    assert t.tick() == F
    assert t.node("b").ticks == 0
    assert reason_of(t.tree.root) == "IK_UNREACHABLE"


def test_on_failure_all_children_fail_with_last_reason(tmp_path):
    t = Tree(tmp_path, """\
        selector:
          on_failure: [NO_CONTACT]
          children:
            - script: {name: a, script: F, reason: NO_CONTACT}
            - script: {name: b, script: RF, reason: NO_CONTACT}
        """)
    assert t.tick() == R
    assert t.tick() == F
    assert reason_of(t.tree.root) == "NO_CONTACT"


def test_on_failure_reason_reaches_through_decorators(tmp_path):
    t = Tree(tmp_path, """\
        selector:
          on_failure: [SLIPPED]
          children:
            - retry: {attempts: 2, child: {script: {name: a, script: F, reason: SLIPPED}}}
            - script: {name: b, script: S}
        """)
    assert t.tick() == R  # retry: first failure -> RUNNING
    assert t.tick() == S
    assert t.node("a").ticks == 2 and t.node("b").ticks == 1


def test_on_failure_unknown_reason_is_a_load_error(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text("task: t\ntree:\n  selector:\n    on_failure: [NO_CONTCT]\n    children: [success]\n")
    with pytest.raises(TaskError) as ei:
        bt_manip.load_task(p)
    (msg,) = [str(d) for d in ei.value.diagnostics]
    assert msg.startswith(f"{p}:4:18: tree.selector.on_failure[0]: no node kind produces the failure reason "
                          "'NO_CONTCT' (did you mean 'NO_CONTACT'?)")


# -- parallel -----------------------------------------------------------------------------------
def test_parallel_success_on_all_and_on_one(tmp_path):
    t = Tree(tmp_path, """\
        parallel:
          policy: success_on_all
          children:
            - script: {name: a, script: S}
            - script: {name: b, script: RRS}
        """)
    assert [t.tick() for _ in range(3)] == [R, R, S]
    assert t.node("a").ticks == 1  # synchronise: a succeeded and is not ticked again
    t = Tree(tmp_path, """\
        parallel:
          policy: success_on_one
          children:
            - script: {name: a, script: RS}
            - script: {name: b, script: R}
        """)
    assert [t.tick(), t.tick()] == [R, S]
    assert t.node("b").halts == 1


def test_parallel_fails_when_a_child_fails(tmp_path):
    t = Tree(tmp_path, """\
        parallel:
          children:
            - script: {name: a, script: RF}
            - script: {name: b, script: R}
        """)
    assert [t.tick(), t.tick()] == [R, F]
    assert t.node("b").halts == 1


# -- decorators ---------------------------------------------------------------------------------
def test_retry_attempts(tmp_path):
    t = Tree(tmp_path, "retry: {attempts: 3, child: {script: {name: a, script: FFS}}}\n")
    assert [t.tick() for _ in range(3)] == [R, R, S]
    t = Tree(tmp_path, "retry: {attempts: 2, child: {script: {name: a, script: FFS}}}\n")
    assert [t.tick(), t.tick()] == [R, F]
    assert t.node("a").ticks == 2


def test_repeat_count(tmp_path):
    t = Tree(tmp_path, "repeat: {count: 3, child: {script: {name: a, script: S}}}\n")
    assert [t.tick() for _ in range(3)] == [R, R, S]
    assert t.node("a").ticks == 3
    t = Tree(tmp_path, "repeat: {count: 3, child: {script: {name: a, script: SF}}}\n")
    assert [t.tick(), t.tick()] == [R, F]


def test_inverter_and_forced_results(tmp_path):
    t = Tree(tmp_path, "inverter: {child: {script: {name: a, script: RS}}}\n")
    assert [t.tick(), t.tick()] == [R, F]
    assert reason_of(t.tree.root) == "INVERTED"
    assert Tree(tmp_path, "inverter: {child: {script: {script: F}}}\n").tick() == S
    t = Tree(tmp_path, "force_success: {child: {script: {script: RF}}}\n")
    assert [t.tick(), t.tick()] == [R, S]
    t = Tree(tmp_path, "force_failure: {reason: NOT_WANTED, child: {script: {script: RS}}}\n")
    assert [t.tick(), t.tick()] == [R, F]
    assert reason_of(t.tree.root) == "NOT_WANTED"
    assert t.tree.bt_run.failures[-1].reason == "NOT_WANTED"
    t = Tree(tmp_path, "force_failure: {child: {script: {script: F, reason: OWN}}}\n")
    assert t.tick() == F and reason_of(t.tree.root) == "OWN"


class _Monitor:
    protective_stop_time_s = 0.0


class _Plant:
    """Just a sim clock and a monitor: enough for the timeout decorator's active time."""

    def __init__(self):
        self.sim_time = 0.0
        self.safety = _Monitor()


def test_timeout_counts_active_time_only(tmp_path):
    t = Tree(tmp_path, "timeout: {duration_s: 1.0, child: {script: {name: a, script: R}}}\n")
    plant = _Plant()
    t.tree.bt_run.clock.plant = plant  # the tree's clock now reads this plant

    def step(dt, stopped=False):
        plant.sim_time += dt
        if stopped:
            plant.safety.protective_stop_time_s += dt
        t.tree.tick()
        return t.tree.root.status

    assert step(0.0) == R
    assert step(0.5) == R
    assert step(2.0, stopped=True) == R  # 2 s in a protective stop do not count
    assert step(0.4) == R  # 0.9 s active
    assert step(0.2) == F  # 1.1 s active
    assert reason_of(t.tree.root) == "TIMEOUT"
    assert t.node("a").halts == 1


def test_timeout_passes_child_result(tmp_path):
    t = Tree(tmp_path, "timeout: {duration_s: 1.0, child: {script: {script: RRS}}}\n")
    assert [t.tick() for _ in range(3)] == [R, R, S]


# -- guard ----------------------------------------------------------------------------------------
def test_guard_rechecks_every_tick_and_halts_child(tmp_path):
    t = Tree(tmp_path, """\
        guard:
          condition: {script: {name: c, script: SSF, reason: HUMAN_NEAR}}
          child: {script: {name: a, script: R}}
        """)
    assert [t.tick(), t.tick()] == [R, R]
    assert t.tick() == F
    assert t.node("c").ticks == 3 and t.node("a").ticks == 2
    assert t.node("a").halts == 1 and t.node("a").status == Status.INVALID
    assert reason_of(t.tree.root) == "HUMAN_NEAR"


def test_guard_with_check_on_the_blackboard(tmp_path):
    t = Tree(tmp_path, """\
        guard:
          condition: {check: {key: "{go}", op: eq, value: true, reason: STOPPED}}
          child: {script: {name: a, script: RRRRS}}
        """, blackboard="{go: true}")
    assert [t.tick(), t.tick()] == [R, R]
    t.set_bb("go", False)
    assert t.tick() == F
    assert reason_of(t.tree.root) == "STOPPED" and t.node("a").halts == 1
    t.set_bb("go", True)  # a new activation starts the child again (its script goes on: R, R, S)
    assert [t.tick() for _ in range(3)] == [R, R, S]
    assert t.node("a").ticks == 5


def test_guard_success_when_child_succeeds(tmp_path):
    t = Tree(tmp_path, "guard: {condition: success, child: {script: {script: RS}}}\n")
    assert [t.tick(), t.tick()] == [R, S]


def test_guard_condition_must_not_move(tmp_path, write_task):
    p = write_task("""\
        task: t
        scene: {SIM}/table_cup.yaml
        tree:
          guard: {condition: {lift: {}}, child: success}
        """)
    with pytest.raises(TaskError) as ei:
        bt_manip.load_task(p)
    assert "the condition of a guard must not move the robot ('lift'" in str(ei.value)


# -- for_each ----------------------------------------------------------------------------------------
def test_for_each_runs_child_per_item(tmp_path):
    t = Tree(tmp_path, """\
        for_each:
          items: "{xs}"
          item: "{x}"
          child: {check: {key: "{x}", op: lt, value: 3}}
        """, blackboard="{xs: [0, 1, 2]}")
    assert [t.tick() for _ in range(3)] == [R, R, S]
    assert t.bb("x") == 2


def test_for_each_stops_at_first_failure(tmp_path):
    t = Tree(tmp_path, """\
        for_each:
          items: "{xs}"
          item: "{x}"
          child: {check: {key: "{x}", op: lt, value: 3, reason: TOO_BIG}}
        """, blackboard="{xs: [1, 5, 2]}")
    assert [t.tick(), t.tick()] == [R, F]
    assert reason_of(t.tree.root) == "TOO_BIG" and t.bb("x") == 5


def test_for_each_empty_list_does_not_tick_child(tmp_path):
    t = Tree(tmp_path, """\
        for_each: {items: "{xs}", item: "{x}", child: {script: {name: a, script: S}}}
        """, blackboard="{xs: []}")
    assert t.tick() == S
    assert t.node("a").ticks == 0


def test_for_each_not_a_list(tmp_path):
    t = Tree(tmp_path, """\
        sequence:
          - set_value: {key: "{xs}", value: 7}
          - for_each: {items: "{xs}", item: "{x}", child: success}
        """)
    assert t.tick() == F
    assert reason_of(t.tree.root) == "NOT_A_LIST"


def test_for_each_not_a_list_at_load(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text('task: t\nblackboard: {xs: 3}\ntree:\n  for_each: {items: "{xs}", item: "{x}", child: success}\n')
    with pytest.raises(TaskError) as ei:
        bt_manip.load_task(p)
    assert f"{p}:4:21: tree.for_each.items: the task's blackboard sets '{{xs}}' to 3, not a list" == str(ei.value)


def test_retry_says_which_attempt_and_why(write_task):
    """The retry's message counts attempts and names the last failure's reason."""
    from bt_manip.runner import run_task

    class Final:
        def on_start(self, run):
            self.root = run.tree.root

        def on_tick(self, run):
            pass

        def on_end(self, run, report):
            self.message = self.root.feedback_message

    ok = write_task("""\
        task: t
        blackboard: {n: 0}
        tree:
          retry:
            attempts: 3
            child:
              selector:
                - check: {key: "{n}", op: ge, value: 1}
                - sequence: [{set_value: {key: "{n}", value: 1}}, {failure: {reason: NOT_YET}}]
        """)
    f = Final()
    assert run_task(bt_manip.load_task(ok), observers=[f])["exit_code"] == 0
    assert f.message == "succeeded on attempt 2 of 3"
    bad = write_task("task: t\ntree:\n  retry: {attempts: 2, child: {failure: {reason: NOT_YET}}}\n", "bad.yaml")
    r = run_task(bt_manip.load_task(bad), observers=[f])
    assert r["exit_code"] == 1 and f.message == "failed all 2 attempts (last: NOT_YET)"
