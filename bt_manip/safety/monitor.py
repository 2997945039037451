"""The safety monitor: runs at every physics step and enforces the limits around every motion.

Rules, in the order they are checked at each step (after ``stepSimulation`` and the sensors):

1. **Force.** The wrist force (median-filtered, tared, with the held object's weight removed) is the
   external force on the hand. Above ``max_force_n`` the arm's impedance law takes over and the arm
   yields along the force (and the move it was making pauses); above 1.5 x ``max_force_n`` (never
   above 150 N) a latched emergency stop. Yielding stays in force during an emergency stop. While
   an object is held the law's virtual mass is at least twice the object's (its inertia, which the
   wrist reads as force, must not drive the yield).
2. **Collision.** Contact of any robot link with anything but the grasp target and the held object,
   or of a link other than the hand and fingers with the surface either rests on: a latched
   emergency stop naming the link, the body and the force. What the arm carries counts as the
   arm: the held object touching anything but the robot, the table, the floor, a container or the
   grasp target is a collision naming the object and what it touched.
3. **Speed & separation.** ``d`` is the distance from the nearest part of any person to the nearest
   part of the robot or what it carries. The TCP speed limit is the robot's limit for d >= 2.0 m,
   min(0.25, 0.5 (d - 0.3) / 1.7) m/s from 2.0 m down to 0.3 m, and 0 (a protective stop that
   resumes by itself) below 0.3 m; below 0.1 m a latched emergency stop. The limit holds for every
   point of every link moving toward the person, not only for the TCP. Mode ``iso_ts_15066`` also
   keeps the protective separation distance S_p (see :meth:`SafetyMonitor.iso_speed_limit`).
   To keep the limit at every step and not only on average, the arm is commanded with a look-ahead:
   the limit at the distance the person could have closed to by the time the arm has slowed down
   (person at ``human_speed_mps``), and 5 % under it to absorb tracking overshoot.
4. **Handover.** From the moment ``handover_hold`` is set (the handover skill holds the arm still
   and waits for the pull) until the partner's hand is back beyond the e-stop distance after the
   release, the arm's speed cap is zero, the distance e-stop gives way to the force rules for the
   partner's hand (the scene's ``handover_partner``, or the person :meth:`set_handover_partner`
   names) and that hand may touch the robot's hand and fingers (not the arm). Everyone else, a
   bystander, keeps every rule: within the e-stop distance of the robot, a latched stop. The
   partner's hand that has just taken the object is expected at the gripper: once the hold flag
   is cleared the arm, still held, is in a protective stop for it (the back-off waits), not in a
   latched e-stop. If the arm moves anyway (TCP faster than 2 cm/s without yielding to a force),
   rule 3 applies in full.
5. **Fail safe.** What the monitor cannot measure is the worst case, never 'clear': a wrist reading
   that is not finite (raw or filtered), a wrist sensor that gives no new reading for
   SENSOR_MISSED_STEPS steps, a person at a position that is not finite, or whose distance query
   answers nothing where the bounding boxes say an answer must be, each latch an emergency stop
   (a person who cannot be placed counts as touching). The monitor measures once when it is
   attached (:meth:`prime`), so the first tick has the same data as every later one.

The command path: once the monitor is attached the arm takes motor commands (``move_to``,
``move_joints``, ``set_gripper``) only from inside a Safety decorator (:meth:`motion_scope` during a
tick; between ticks, a guarded motion's step-level reflex while its decorator is active). Any other
command is refused and latches an emergency stop (cause ``unguarded_command``) naming the node.

Violation counts (the report's ``speed_violation_steps``, ``link_speed_violation_steps``): a step
counts when the TCP, or a point of a link or of the held object moving toward a person, is faster
than the limit by more than 1 mm/s. Steps on which a person touches the robot are counted apart
(``person_contact_steps``: the motion is the person's push). Under the handover exception the arm
counts as still below 2 cm/s (rule 4's own bound), and the held object is left out: moving while the
arm is still, it is the person's pull sliding it out of the fingers, not the robot's motion.

The monitor acts within the step in which a filtered signal crosses its limit: an emergency stop
halts the arm before the next control step (stop category 2: the arm holds position, and still
yields to a push). Events carry their cause, the measured value, the limit, the sim time and the
motion node that was active.

Time in protective stops (the arm held for a person, or yielding to a push) accumulates in
:attr:`SafetyMonitor.protective_stop_time_s`; the tree's ``SimClock.active_now()`` subtracts it, so
waiting for a person does not use up timeouts. A stop that lasts longer than
``human_patience_s`` makes the Safety decorator fail the running motion with ``HUMAN_BLOCKING``
(a person too close) or ``BLOCKED`` (the arm yielding to a force all that time).

Measured on the plant (``bench/bench_safety.py`` prints them again): reaction time T_r, from a cap
change at one step to the TCP speed falling below 95 % of its value, 2 physics steps (8.3 ms at
240 Hz); stopping at the 2.0 m/s^2 stop deceleration, from 0.25 m/s in 0.12 s over 14 mm, from
0.5 m/s in 0.25 s over 60 mm, i.e. T_s(v) = v / 2.0 m/s^2 and S_s(v) = v^2 / (2 x 2.0 m/s^2).

Resetting: only the operator resets a latched stop (:meth:`acknowledge_estop`, called by the
scene's scripted operator or ``run.acknowledge_estop()`` between ticks; refused inside a tick), and
only once its cause is gone. A run whose stop was reset and whose tree then succeeds ends with exit
code 0: no stop is latched at the end. The report's ``safety`` block still lists the stop, the
refused presses and the reset among the events, and counts ``estop_resets``.
"""

from __future__ import annotations

import inspect
import math
import statistics
from collections import deque
from collections.abc import Iterable
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np
import pybullet as p

from ..plant.panda import (
    FINGER_JOINTS,
    HAND_LINK,
    IMPEDANCE_PRESETS,
    STANDSTILL_MPS,
    STOP_DECEL_MPS2,
    TCP_LINK,
    YIELD_SPEED_LIMIT_MPS,
    ImpedanceParams,
)
from .limits import SafetySpec

if TYPE_CHECKING:  # pragma: no cover
    from ..plant.plant import Plant

#: Measured reaction time of the plant: a new speed cap shows in the TCP speed 2 steps later.
REACTION_TIME_S = 2.0 / 240.0
#: After a stop is commanded the servo needs about this long (s) to come from a few mm/s to rest;
#: the look-ahead counts it, so that the arm is at rest when a person reaches the stop distance.
SETTLE_TIME_S = 0.03
#: The arm is commanded this fraction of the speed limit (tracking overshoot measured <= 1 %).
TRACKING_MARGIN = 0.95
#: During a handover hold the arm counts as still below this TCP speed (m/s).
HOLD_STILL_MPS = 0.02
#: Compliance ends once the external force has stayed below this (N, or a quarter of max_force_n
#: if that is lower) for MIN_RELEASE_S: the push is over, not just weaker. Ending it any earlier
#: makes the arm stiff again against a hand that still pushes, and the force jumps.
RELEASE_FORCE_N = 5.0
MIN_RELEASE_S = 0.2
#: A speed above the limit by more than this (m/s) counts as a violation in the statistics.
VIOLATION_TOL_MPS = 1e-3
#: Bound on the speed of any point of the robot or what it carries (TCP capped at 1.0 m/s).
ROBOT_POINT_SPEED_BOUND_MPS = 1.5
#: Distance queries reach this far beyond the nearest distance of the step before (m); robot
#: links within it of the nearest distance are held to the speed limit when moving toward a person.
NEAR_BAND_M = 0.5
#: Every person-robot pair is measured at least this often, even when it cannot be the nearest.
REFRESH_S = 0.1
#: Links below the wrist's force sensor: the hand, the fingers and the TCP frame. During a handover
#: a person may touch these (the force rules govern); anywhere else a touch is a collision, since
#: the wrist sensor would not feel it.
SENSED_LINKS = frozenset({HAND_LINK, FINGER_JOINTS[0], FINGER_JOINTS[1], TCP_LINK})
#: The impedance law's virtual mass is at least this multiple of the held object's mass.
LOAD_MASS_FACTOR = 2.0
#: A wrist sensor that gives no new reading at this many physics steps in a row has stopped.
SENSOR_MISSED_STEPS = 2
#: A contact on the held object whose normal (from the other body) points up more than this
#: (z component) is a support from below, where the object is set down.
SUPPORT_NORMAL_Z = 0.7
#: Contact deeper than this (m), or with a normal force, is touching.
TOUCH_DISTANCE_M = 0.0005


def _issuing_node() -> str:
    """The tree path of the behaviour whose code is running (for a refused command's message)."""
    frame = inspect.currentframe()
    while frame is not None:
        me = frame.f_locals.get("self")
        path = getattr(me, "bt_path", None)
        if isinstance(path, str):
            return path
        frame = frame.f_back
    return "code outside the tree"


class EstopResetRefused(RuntimeError):
    """The task (code running inside a tick of the tree) tried to reset an emergency stop."""


@dataclass
class SafetyEvent:
    kind: str  # 'estop', 'protective_stop', 'resume', 'compliance', 'compliance_end', 'reset', 'reset_refused'
    cause: str  # 'force', 'human_distance', 'collision', ...
    value: float
    limit: float
    sim_time_s: float
    node: str | None
    detail: str = ""

    def to_dict(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        node = f" in {self.node}" if self.node else ""
        extra = f" ({self.detail})" if self.detail else ""
        if self.cause in ("collision", "unguarded_command", "sensor", "person_unplaceable"):
            # no limit to compare with: any such contact or fault stops the arm
            return f"{self.kind}: {self.cause.replace('_', ' ')} at t={self.sim_time_s:.3f} s{node}{extra}"
        rel = "under" if self.cause == "human_distance" else "over"
        return (f"{self.kind}: {self.cause} {self.value:.3g} {rel} limit {self.limit:.3g} at "
                f"t={self.sim_time_s:.3f} s{node}{extra}")


class SafetyMonitor:
    """Per-step limit enforcement for one plant. Install with :meth:`attach`."""

    def __init__(self, limits: SafetySpec):
        self.limits = limits
        self.estop: SafetyEvent | None = None
        self.events: list[SafetyEvent] = []
        self.max_tcp_speed_mps = 0.0
        self.peak_force_n = 0.0
        self.min_human_distance_m: float | None = None
        #: Current distance (m) from the nearest person to the robot; None when nobody is within
        #: the sensing range (:attr:`query_distance_m`) or there are no people.
        self.human_distance_m: float | None = None
        #: True once the separation has been measured (at :meth:`attach`, then every step), so that
        #: a None distance means "nobody within the sensing range", never "not measured yet".
        self.separation_measured = False
        #: True while the handover skill holds the arm still and waits for the person's pull.
        self.handover_hold = False
        #: Sim seconds spent in protective stops so far (excluded from skill timeouts).
        self.protective_stop_time_s = 0.0
        #: Length (s) of the protective stop going on now (0 when the arm is not held for a person).
        self.stop_run_s = 0.0
        #: Name of the motion node whose Safety wrapper is active, for events.
        self.active_node: str | None = None
        self.plant: "Plant | None" = None
        # Current values, for traces and logs.
        self.tcp_speed_mps = 0.0
        self.force_n = 0.0
        self.external_force = np.zeros(3)
        self.speed_limit_mps = limits.max_tcp_speed_mps
        self.commanded_cap_mps = limits.max_tcp_speed_mps
        self.link_toward_speed_mps = 0.0
        self.protective_stop = False
        self.compliant = False
        self.held_body: int | None = None
        #: Bodies a motion may touch: the grasp targets declared by the motion leaves.
        self.grasp_targets: set[int] = set()
        # Statistics.
        self.speed_violation_steps = 0
        self.person_contact_steps = 0
        self.touching_person = False
        self.link_speed_violation_steps = 0
        #: Fastest speed (m/s) of a robot link (the held object left out) toward a person, this step.
        self.arm_toward_speed_mps = 0.0
        self.steps = 0
        self.estop_resets = 0
        #: True while the tree is being ticked (the builder's pre- and post-tick handlers set it):
        #: no emergency stop can be reset then.
        self.tick_in_progress = False
        self._scopes: list[str] = []
        self._guarded: set[int] = set()
        self.operator = None
        self._pairs: dict[tuple[int, int], tuple[float, float, list]] = {}
        self._ratio = 1.0
        self._handover_latch = False
        self._comp_since = 0.0
        self._calm_since: float | None = None
        self._stop_cause = "human_distance"
        self._estop_body: int | None = None
        self._nearest = ""
        self._nearest_other = ""
        self._wrist_seen = -1
        self._wrist_missed = 0
        self._last_other: float | None = None
        self._last_partner: float | None = None
        #: Distance (m) from the nearest person other than the handover partner's hand; None
        #: when nobody else is in range.
        self.bystander_distance_m: float | None = None
        self._weights: deque[float] = deque(maxlen=5)
        self._robot_pts: tuple = ()  # the robot's contact points of the current step

    # -- installation ------------------------------------------------------------------------
    def attach(self, plant: "Plant") -> "SafetyMonitor":
        self.plant = plant
        self._weights = deque(maxlen=plant.wrist.buf.maxlen)
        self._skin: deque[list[float]] = deque(maxlen=plant.wrist.buf.maxlen)
        plant.step_hooks.insert(0, self)
        plant.safety = self
        arm = plant.arm
        arm.speed_cap_mps = min(arm.speed_cap_mps, self.limits.max_tcp_speed_mps)
        arm.cap_grip_force(self.limits.max_grip_force_n)
        preset = IMPEDANCE_PRESETS[self.limits.impedance]
        if self.limits.impedance_stiffness_npm is not None:
            preset = ImpedanceParams(preset.mass_kg, self.limits.impedance_stiffness_npm, preset.damping_ratio)
        arm.impedance.set_params(preset)
        self._impedance_preset = preset
        self._load_mass_kg = 0.0
        self.link_names = arm.link_names()
        # Objects the robot may hold: the scene's objects that perception can see.
        self._object_bodies = {o.body for o in plant.objects.values() if getattr(o.spec, "perceived", True)}
        from ..plant.scene import CATEGORY_MODELS

        self._containers = {o.body for o in plant.objects.values() if CATEGORY_MODELS.get(o.category) == "container"}
        humans = getattr(plant, "humans", []) or []
        self.human_max_speed_mps = max([self.limits.human_speed_mps] + [h.max_speed_mps for h in humans])
        #: Sensing range (m): at least the largest distance the law uses, plus the look-ahead.
        self.query_distance_m = self.limits.full_speed_distance_m + 1.0
        self.set_handover_partner(None)
        arm.command_gate = self._command_gate
        op = getattr(plant.spec, "operator", None)
        self.operator = None
        if op is not None:
            from .operator import ScriptedOperator

            self.operator = ScriptedOperator(op)
            plant.step_hooks.append(self.operator)
        # Measured once now (distance, force, the rules), so that the first tick, before the first
        # physics step, sees what every later one does.
        self.prime()
        self.separation_measured = True
        return self

    def set_handover_partner(self, name: str | None) -> None:
        """Who the handover exception is for: the hand and forearm of the person named (a ``humans:``
        entry; the forearm follows the hand to the gripper), or with None the scene's
        ``handover_partner``'s hand. Everyone else, and the rest of the partner's body, keeps every rule."""
        plant = self.plant
        if name is None:
            partner = getattr(plant, "partner", None)
            self.partner_bodies = frozenset({partner.body}) if partner is not None else frozenset()
            return
        for h in getattr(plant, "humans", None) or []:
            if h.spec.name == name:
                self.partner_bodies = frozenset({h.hand, h.fore})
                return
        raise KeyError(f"no person named '{name}' in the scene")

    # -- the command path ------------------------------------------------------------------------
    @contextmanager
    def motion_scope(self, node: str):
        """The Safety decorator's scope: motor commands issued inside it reach the arm (while no
        emergency stop is latched); outside every scope the arm refuses them. Scripts that drive
        the arm outside a tree (a test's set-up in an observer's ``on_start``) use it too."""
        self._scopes.append(node)
        try:
            yield
        finally:
            self._scopes.pop()

    def guard_active(self, guard: object, active: bool) -> None:
        """A Safety decorator starts (True) or stops (False) guarding a running motion."""
        if active:
            self._guarded.add(id(guard))
        else:
            self._guarded.discard(id(guard))

    def _command_gate(self, what: str) -> str | None:
        """The arm's gate (:attr:`Panda.command_gate`): None lets the command through.

        A command passes inside a :meth:`motion_scope` (a Safety decorator's, during a tick; or a
        script's set-up before the run, which the monitor supervises at every step all the same)
        while no emergency stop is latched. Between ticks (a guarded motion's reflex in a step hook,
        such as the handover's release on the pull or the place's back-off on contact) it passes
        while a Safety decorator guards a running motion. Anything else runs unwrapped: the command is
        refused and an emergency stop latched, so the run ends at once with the node named."""
        if self._scopes:
            if self.estop is None:
                return None
            return f"{_issuing_node()}: {what} refused: an emergency stop is latched ({self.estop})"
        if not self.tick_in_progress and self._guarded:
            return None
        why = (f"{_issuing_node()}: {what} refused: a motor command outside the safety layer (the node runs "
               "without a Safety wrapper; a motion's kind must be registered with motion=True)")
        self.latch("unguarded_command", 0.0, 0.0, why)
        return why

    @property
    def estopped(self) -> bool:
        return self.estop is not None

    def _event(self, kind: str, cause: str, value: float, limit: float, detail: str = "") -> SafetyEvent:
        ev = SafetyEvent(kind, cause, float(value), float(limit), self.plant.sim_time, self.active_node, detail)
        self.events.append(ev)
        return ev

    def latch(self, cause: str, value: float, limit: float, detail: str = "") -> None:
        """Latch an emergency stop: the arm holds position from the next control step on."""
        if self.estop is not None:
            return
        self.estop = self._event("estop", cause, value, limit, detail)
        self.plant.arm.halt()

    # -- the law -----------------------------------------------------------------------------
    def linear_speed_limit(self, d: float | None) -> float:
        """The default law: TCP speed limit (m/s) at distance ``d`` (None: nobody in range)."""
        lim = self.limits
        if d is None or d >= lim.full_speed_distance_m:
            return lim.max_tcp_speed_mps
        stop = lim.protective_stop_distance_m
        if d < stop:
            return 0.0
        v = 0.5 * (d - stop) / (lim.full_speed_distance_m - stop)
        return min(lim.collaborative_speed_mps, lim.max_tcp_speed_mps, v)

    def iso_separation_m(self, v_r: float) -> float:
        """ISO/TS 15066 protective separation distance S_p (m) for a robot speed ``v_r`` (m/s).

        S_p = S_h + S_r + S_s + C + Z_d + Z_r with S_h = v_h (T_r + T_s), S_r = v_r T_r,
        S_s = v_r^2 / (2 a), T_s = v_r / a; T_r and a as measured on the plant.
        """
        lim = self.limits
        a = STOP_DECEL_MPS2
        t_s = v_r / a
        s_h = lim.human_speed_mps * (REACTION_TIME_S + t_s)
        s_r = v_r * REACTION_TIME_S
        s_s = v_r * v_r / (2 * a)
        return s_h + s_r + s_s + lim.intrusion_distance_m + lim.human_uncertainty_m + lim.robot_uncertainty_m

    def iso_speed_limit(self, d: float) -> float:
        """Largest robot speed (m/s) whose S_p fits in the distance ``d``; 0 when even S_p(0) does not."""
        lim = self.limits
        a = STOP_DECEL_MPS2
        qa = 1.0 / (2 * a)
        qb = lim.human_speed_mps / a + REACTION_TIME_S
        qc = self.iso_separation_m(0.0) - d
        if qc >= 0:
            return 0.0
        return (-qb + math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)

    def speed_limit(self, d: float | None) -> float:
        """TCP speed limit (m/s) at distance ``d`` in the task's separation mode."""
        v = self.linear_speed_limit(d)
        if self.limits.separation == "iso_ts_15066" and d is not None:
            v = min(v, self.iso_speed_limit(d))
        return v

    # -- per step ------------------------------------------------------------------------------
    def __call__(self, plant: "Plant") -> None:
        self._update(plant, plant.dt)
        self.steps += 1

    def prime(self) -> None:
        """Measure the present state without a physics step (at attach): the first tick sees the
        same data as every later one (a distance, a force), not 'nothing measured yet'."""
        self._update(self.plant, 0.0)

    def _update(self, plant: "Plant", dt: float) -> None:
        arm = plant.arm
        v = arm.tcp_velocity()
        speed = math.sqrt(v.dot(v))  # np.linalg.norm(v) bit for bit (sqrt of the dot), at a fifth of its cost
        self.tcp_speed_mps = speed
        self.max_tcp_speed_mps = max(self.max_tcp_speed_mps, speed)
        # Every contact of the robot at this step, queried once and shared by the rules below.
        robot_pts = p.getContactPoints(bodyA=plant.robot, physicsClientId=plant.client)
        self._robot_pts = robot_pts
        held = plant.grasped_body(robot_pts)
        if held is not None and held not in self._object_bodies:
            held = None  # only a scene object can be held: a bar between both fingertips is a collision
        self.held_body = held
        load_kg = self._payload_kg(plant, held) if held is not None else 0.0
        self._fit_impedance(plant, load_kg)
        self._sensor_rules(plant, dt)
        force = self._external_force(plant, held, load_kg)
        fn = math.sqrt(force.dot(force))  # np.linalg.norm(force), bit for bit
        if not math.isfinite(fn):  # a broken reading is the worst case: stop, and yield to nothing
            self.latch("sensor", 0.0, 0.0, f"wrist force reading is not finite ({fn})")
            force = np.zeros(3)
            fn = math.inf
        self.external_force = force
        self.force_n = fn
        self.peak_force_n = max(self.peak_force_n, fn)
        arm.external_force = force
        d, link_pts = self._separation(plant, held)
        self.human_distance_m = d
        if d is not None:
            self.min_human_distance_m = d if self.min_human_distance_m is None else min(self.min_human_distance_m, d)
        u_max = self._toward_speed(plant, link_pts, held)
        self.link_toward_speed_mps = u_max

        self._force_rules(fn)
        exempt = self._handover_state(d, speed)
        self._collision_rules(plant, held, exempt, robot_pts)
        limit = self.speed_limit(d)
        # The distance e-stop: under the handover exception it gives way for the partner's hand
        # only; everyone else (a bystander) keeps it.
        d_rule, who = (self.bystander_distance_m, self._nearest_other) if exempt else (d, self._nearest)
        if d_rule is not None and d_rule < self.limits.estop_distance_m:
            self.latch("human_distance", d_rule, self.limits.estop_distance_m, who)

        # The cap the arm is commanded with: the limit ahead, under the tracking margin, shared
        # out so that no link moves toward the person faster than the TCP limit.
        cap = self.limits.max_tcp_speed_mps
        if d is not None:
            v_now = max(speed, u_max)
            t_stop = REACTION_TIME_S + v_now / STOP_DECEL_MPS2 + SETTLE_TIME_S
            closing = (self.limits.human_speed_mps * t_stop + v_now * REACTION_TIME_S
                       + v_now * v_now / (2 * STOP_DECEL_MPS2))
            cap = self.speed_limit(d - closing)
            v_path = arm.path_speed_mps
            if v_path > 0.01:  # how fast a point moves toward the person per m/s of commanded speed
                self._ratio = u_max / v_path
            cap = cap / max(1.0, self._ratio)
        cap *= TRACKING_MARGIN
        if self.handover_hold or self._handover_latch or arm.impedance.active:
            cap = 0.0  # held still for the handover; or yielding to a push instead of pressing on
        arm.speed_cap_mps = cap
        self.commanded_cap_mps = cap
        self.speed_limit_mps = max(limit, YIELD_SPEED_LIMIT_MPS) if arm.impedance.active else limit
        self.compliant = arm.impedance.active
        # Motion while a person touches the robot is the person's doing (a push and its rebound):
        # counted apart, not as violations of the separation law.
        self.touching_person = d is not None and d <= TOUCH_DISTANCE_M
        if self.touching_person:
            self.person_contact_steps += 1
        else:
            tcp_limit, link_limit, toward = self.speed_limit_mps, limit, u_max
            if exempt and not arm.impedance.active:
                # The handover exception (rule 4): the arm counts as held still below HOLD_STILL_MPS,
                # and the held object moving toward the person is the person's pull sliding it out of
                # the fingers (measured 0.19-0.76 m/s in handover_cup with the TCP at 0.4 mm/s), not
                # the robot's motion. Faster than that the exception lapses and the law counts in full.
                tcp_limit, link_limit = max(tcp_limit, HOLD_STILL_MPS), max(limit, HOLD_STILL_MPS)
                toward = self.arm_toward_speed_mps
            if speed > tcp_limit + VIOLATION_TOL_MPS:
                self.speed_violation_steps += 1
            if toward > link_limit + VIOLATION_TOL_MPS and not arm.impedance.active:
                self.link_speed_violation_steps += 1
        self._protective_accounting(d, limit, cap, dt)

    def _sensor_rules(self, plant: "Plant", dt: float) -> None:
        """The wrist sensor must give a new, finite reading at every physics step: one that misses
        SENSOR_MISSED_STEPS steps in a row has stopped, and the monitor would be blind to force; a
        raw reading that is not finite is a broken sensor (an emergency stop at that step)."""
        raw = plant.wrist.raw
        if not (math.isfinite(raw[0]) and math.isfinite(raw[1]) and math.isfinite(raw[2])):
            # The running median would hide a few broken readings: the raw one is checked itself.
            self.latch("sensor", 0.0, 0.0, f"wrist force reading is not finite (raw {list(map(float, raw[:3]))})")
        if dt <= 0.0:
            self._wrist_seen = plant.wrist.readings
            return
        n = plant.wrist.readings
        self._wrist_missed = self._wrist_missed + 1 if n == self._wrist_seen else 0
        self._wrist_seen = n
        if self._wrist_missed >= SENSOR_MISSED_STEPS:
            self.latch("sensor", self._wrist_missed, SENSOR_MISSED_STEPS,
                       f"the wrist force/torque sensor gave no new reading for {self._wrist_missed} physics steps "
                       f"({self._wrist_missed * dt * 1000:.1f} ms)")

    # -- measurements --------------------------------------------------------------------------
    def _payload_kg(self, plant: "Plant", body: int) -> float:
        """The held object's mass as the object model gives it (the scene's nominal value)."""
        for o in plant.objects.values():
            if o.body == body:
                m = getattr(o.spec, "mass_kg", None)
                if isinstance(m, tuple):
                    return 0.5 * (m[0] + m[1])
                return float(m) if m is not None else float(o.mass_kg)
        return 0.0

    def _fit_impedance(self, plant: "Plant", m: float) -> None:
        """Keep the impedance law's virtual mass at least LOAD_MASS_FACTOR x the held object's.

        The wrist reads a held object's inertia as force, and the yield it drives moves the object:
        a loop whose gain is the load's mass over the law's, closed a few steps late (the median
        filter, the servo). Above 1 it feeds on itself: a 2.75 kg box held by the compliant preset's
        2 kg law shook along the fingers' pads at a growing amplitude (a period of 4 physics steps)
        until the e-stop latched at 79.5 N in lift; a 3 kg box pushed by a person at 40 N/s went from
        the 40 N limit to an e-stop at 60.7 N in 30 ms. With the law at twice the load's mass both
        die out (peak 40.1 N in that push, the arm yielding 19 cm along it). A cup or a mug (up to
        1 kg) leaves the preset's 2 kg as it is; the stiffness, and so the yield per newton, stays."""
        if m == self._load_mass_kg:
            return
        self._load_mass_kg = m
        base = self._impedance_preset
        mass = max(base.mass_kg, LOAD_MASS_FACTOR * m)
        imp = plant.arm.impedance
        if mass != imp.m:
            imp.set_params(ImpedanceParams(mass, base.stiffness_npm, base.damping_ratio))

    def _external_force(self, plant: "Plant", held: int | None, load_kg: float) -> np.ndarray:
        """External force on the hand (N, world frame, as a force on the robot): the wrist reading,
        tared, minus the part of the held object's weight that the hand carries.

        The weight comes from the object model; the part the hand carries is the weight less what a
        support (the table, a tray) still bears, so that lift-off and set-down do not look like a
        push. The compensation goes through the same running median as the wrist signal."""
        carried = 0.0
        if held is not None:
            weight = load_kg * plant.spec.physics.gravity_mps2
            carried = max(0.0, weight - self._support_force(plant, held))
        self._weights.append(carried)
        plant.wrist.payload_n = statistics.median(self._weights)  # np.median's value, 20x cheaper on 5 floats
        return -plant.wrist.force + self._skin_force(plant)

    def _skin_force(self, plant: "Plant") -> np.ndarray:
        """Force (N, world) of people pressing on the arm above the wrist sensor, as a pressure-
        sensitive cover on those links (as on collaborative arms) would measure it: the contact
        forces with people's bodies, through the same running median as the wrist signal.

        The wrist sensor feels only the hand: a push on the forearm or the flange would otherwise
        meet a stiff, unyielding arm (measured: 40-60 N on panda_link7 while the wrist read < 6 N).
        """
        total = [0.0, 0.0, 0.0]
        if plant.human_body_ids:
            humans = plant.human_body_ids
            for pt in self._robot_pts:
                if pt[2] in humans and pt[3] not in SENSED_LINKS and pt[9] > 0.0:
                    n = pt[7]  # normal on B (the person) pointing toward A (the robot)
                    total[0] += pt[9] * n[0]
                    total[1] += pt[9] * n[1]
                    total[2] += pt[9] * n[2]
        self._skin.append(total)
        if not any(any(v) for v in self._skin):
            return np.zeros(3)
        return np.array([statistics.median(v[i] for v in self._skin) for i in range(3)])

    def _support_force(self, plant: "Plant", body: int) -> float:
        """Vertical force (N) that bodies other than the robot and people exert on ``body``."""
        up = 0.0
        for pt in p.getContactPoints(bodyA=body, physicsClientId=plant.client):
            if pt[2] != plant.robot and pt[2] not in plant.human_body_ids:
                up += pt[9] * pt[7][2]  # the normal on B (the support) points toward A (the object)
        return max(0.0, up)

    def _separation(self, plant: "Plant", held: int | None) -> tuple[float | None, list]:
        """Nearest person-robot distance, exact, with few and short queries.

        Each (person part, robot or held object) pair keeps its last measured distance; its lower
        bound shrinks at the fastest speed people and robot can close. A pair is measured again
        when its bound could make it the nearest of its group, or every REFRESH_S; pairs known to
        be beyond the sensing range are not measured at all. Queries reach NEAR_BAND_M beyond the
        group's last nearest distance (a pair farther than that cannot be the nearest within one
        step), which keeps them short (pybullet's cost grows with the link pairs in range). The
        groups: the handover partner's hand, and everyone else (:attr:`bystander_distance_m`;
        the handover exception is for the partner only).

        Fail safe: a query that returns nothing is checked against the bodies' bounding boxes
        (:meth:`_confirm_far`); a person it cannot place (a position or distance that is not
        finite, or no answer where one must be) latches an emergency stop and counts as touching.
        Returns the distance (None when nobody is within the sensing range) and the closest
        points of each measured pair.
        """
        humans = plant.human_body_ids
        self.bystander_distance_m = None
        if not humans:
            return None, []
        t = plant.sim_time
        c = plant.client
        for hb in humans:
            try:
                pos = p.getBasePositionAndOrientation(hb, physicsClientId=c)[0]
            except p.error:
                return self._unplaceable(f"cannot place {self.body_label(hb)}: its body is gone from the simulation")
            if not (math.isfinite(pos[0]) and math.isfinite(pos[1]) and math.isfinite(pos[2])):
                return self._unplaceable(f"cannot place {self.body_label(hb)}: its position is "
                                         f"({pos[0]:.3g}, {pos[1]:.3g}, {pos[2]:.3g})")
        q_max = self.query_distance_m
        partner = self.partner_bodies
        last = {0: self._last_other, 1: self._last_partner}
        q_of = {g: q_max if v is None else min(q_max, v + NEAR_BAND_M) for g, v in last.items()}
        vb = self.human_max_speed_mps + ROBOT_POINT_SPEED_BOUND_MPS
        robot_side = [plant.robot] + ([held] if held is not None else [])
        cands = []
        for hb in humans:
            for rb in robot_side:
                rec = self._pairs.get((hb, rb))
                lb = -math.inf if rec is None else rec[0] - vb * (t - rec[1])
                cands.append((lb, hb, rb, rec))
        cands.sort(key=lambda c: c[0])
        best = {0: math.inf, 1: math.inf}
        near = {0: None, 1: None}
        pts_all: list = []
        for lb, hb, rb, rec in cands:
            g = 1 if hb in partner else 0
            q = q_of[g]
            stale = rec is None or t - rec[1] >= REFRESH_S
            if not stale and (lb >= q or lb > best[g]):
                if rec[2] and lb <= min(best.values()) + NEAR_BAND_M:
                    pts_all.append((rb, rec[2]))
                continue
            pts = p.getClosestPoints(hb, rb, q, physicsClientId=c)
            if not pts:
                why = self._confirm_far(plant, hb, rb, q)
                if why is not None:
                    return self._unplaceable(why)
            dist = min((pt[8] for pt in pts), default=q)  # nothing in range: at least q away
            if not math.isfinite(dist):
                return self._unplaceable(f"the distance from {self.body_label(hb)} to the robot is {dist}")
            self._pairs[(hb, rb)] = (dist, t, pts)
            if pts:
                pts_all.append((rb, pts))
                if dist < best[g]:
                    best[g] = dist
                    near[g] = min(pts, key=lambda pt: pt[8])
        self._last_other = None if best[0] >= q_max else max(0.0, float(best[0]))
        self._last_partner = None if best[1] >= q_max else max(0.0, float(best[1]))
        self.bystander_distance_m = self._last_other
        if near[0] is not None:
            self._nearest_other = self._pair_label(plant, near[0])
        g = 0 if best[0] <= best[1] else 1
        if best[g] >= q_max:
            return None, []
        if near[g] is not None:
            self._nearest = self._pair_label(plant, near[g])
        return max(0.0, float(best[g])), pts_all

    def _pair_label(self, plant: "Plant", pt) -> str:
        link = self.link_names.get(pt[4], str(pt[4])) if pt[2] == plant.robot else self.body_label(pt[2])
        return f"{self.body_label(pt[1], pt[3])} to {link}"

    def _aabb(self, plant: "Plant", body: int) -> tuple[np.ndarray, np.ndarray]:
        c = plant.client
        boxes = [p.getAABB(body, j, physicsClientId=c) for j in range(-1, p.getNumJoints(body, physicsClientId=c))]
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        return lo, hi

    def _confirm_far(self, plant: "Plant", hb: int, rb: int, q: float) -> str | None:
        """A distance query that returned nothing says 'beyond q'. Believe it only when the two
        bodies' bounding boxes agree: their gap is at least q, or a query out to the farthest the
        two boxes' points can be from each other finds the pair beyond q. None when confirmed,
        else why the person cannot be placed."""
        (lo1, hi1), (lo2, hi2) = self._aabb(plant, hb), self._aabb(plant, rb)
        if not (np.isfinite(lo1).all() and np.isfinite(hi1).all()):
            return f"cannot place {self.body_label(hb)}: its bounding box is not finite"
        gap = np.maximum(0.0, np.maximum(lo1 - hi2, lo2 - hi1))
        if float(np.linalg.norm(gap)) >= q:
            return None
        span = np.maximum(hi1, hi2) - np.minimum(lo1, lo2)
        reach = float(np.linalg.norm(span)) + 0.05  # no two points of the boxes are farther apart
        pts = p.getClosestPoints(hb, rb, reach, physicsClientId=plant.client)
        dist = min((pt[8] for pt in pts), default=math.nan)
        if math.isfinite(dist) and dist >= q - 1e-6:
            return None
        return (f"cannot place {self.body_label(hb)}: the distance query returned nothing within {q:.2f} m "
                f"while its bounding box is {float(np.linalg.norm(gap)):.2f} m from {self.body_label(rb) if rb != plant.robot else 'the robot'}'s")

    def _unplaceable(self, why: str) -> tuple[float, list]:
        """A person the monitor cannot place is treated as touching the robot: an emergency stop."""
        self.latch("person_unplaceable", 0.0, 0.0, why)
        self._nearest = why
        self._last_other = 0.0
        self.bystander_distance_m = 0.0
        return 0.0, []

    def _toward_speed(self, plant: "Plant", link_pts: list, held: int | None) -> float:
        """Fastest speed (m/s) at which a robot point moves toward the nearest part of a person.

        Every robot link (and the held object) within NEAR_BAND_M of the nearest distance counts,
        at its point nearest a person. The fingers count as carried by the hand: their own stroke
        (at most 0.1 m/s, under the grip force limit) is the gripper's business, not the arm's.
        """
        self.arm_toward_speed_mps = 0.0
        if not link_pts:
            return 0.0
        nearest: dict[tuple[int, int], tuple] = {}
        for rb, pts in link_pts:
            for pt in pts:
                key = (rb, pt[4])
                old = nearest.get(key)
                if old is None or pt[8] < old[8]:
                    nearest[key] = pt
        c = plant.client
        rigid = {FINGER_JOINTS[0]: HAND_LINK, FINGER_JOINTS[1]: HAND_LINK}
        links = sorted({rigid.get(k[1], k[1]) for k in nearest if k[0] == plant.robot and k[1] >= 0})
        states = dict(zip(links, p.getLinkStates(plant.robot, links, computeLinkVelocity=1, physicsClientId=c))) if links else {}
        u_max = 0.0
        for (rb, link), pt in nearest.items():  # plain floats: a few dozen points, every step
            if rb == plant.robot:
                if link < 0:
                    continue
                st = states[rigid.get(link, link)]
                com, v, w = st[0], st[6], st[7]
            else:
                com = p.getBasePositionAndOrientation(rb, physicsClientId=c)[0]
                v, w = p.getBaseVelocity(rb, physicsClientId=c)
            (rx, ry, rz), (hx, hy, hz) = pt[6], pt[5]
            nx, ny, nz = hx - rx, hy - ry, hz - rz
            nn = math.sqrt(nx * nx + ny * ny + nz * nz)
            if nn > 1e-6:
                nx, ny, nz = nx / nn, ny / nn, nz / nn
            else:
                nx, ny, nz = pt[7]
            ax, ay, az = rx - com[0], ry - com[1], rz - com[2]
            vx = v[0] + w[1] * az - w[2] * ay
            vy = v[1] + w[2] * ax - w[0] * az
            vz = v[2] + w[0] * ay - w[1] * ax
            u = vx * nx + vy * ny + vz * nz
            if u > u_max:
                u_max = u
            if rb == plant.robot and u > self.arm_toward_speed_mps:
                self.arm_toward_speed_mps = u
        return u_max

    # -- rules -----------------------------------------------------------------------------------
    def _force_rules(self, fn: float) -> None:
        lim = self.limits
        imp = self.plant.arm.impedance
        t = self.plant.sim_time
        if fn > lim.estop_force_n:
            self.latch("force", fn, lim.estop_force_n, "filtered wrist force, held object's weight removed")
        release = min(RELEASE_FORCE_N, 0.25 * lim.compliance_force_n)
        if fn > lim.compliance_force_n:
            if not imp.active:
                imp.active = True
                self._comp_since = t
                self._event("compliance", "force", fn, lim.compliance_force_n,
                            f"yielding along the push ({lim.impedance}, "
                            f"K {imp.k.min():.0f}..{imp.k.max():.0f} N/m)")
        if not imp.active:
            return
        if fn >= release:
            self._calm_since = None
        elif self._calm_since is None:
            self._calm_since = t
        elif t - self._calm_since >= MIN_RELEASE_S:
            imp.active = False
            self.plant.arm.settle_offset()
            self._calm_since = None
            self._event("compliance_end", "force", fn, release,
                        f"yielded {np.linalg.norm(imp.x) * 1000:.0f} mm over {t - self._comp_since:.2f} s")

    def _handover_state(self, d: float | None, speed: float) -> bool:
        """Is the distance e-stop suspended by the handover exception at this step?"""
        if self.handover_hold:
            self._handover_latch = True
        elif self._handover_latch and (self._last_partner is None or self._last_partner >= self.limits.estop_distance_m):
            self._handover_latch = False
        if not (self.handover_hold or self._handover_latch):
            return False
        return speed < HOLD_STILL_MPS or self.plant.arm.impedance.active

    def _allowed_contacts(self, plant: "Plant", held: int | None) -> tuple[set[int], set[int]]:
        """(objects any link may touch: the grasp targets and the held object; surfaces they rest
        on, which only the hand and fingers may touch: a forearm on the table is a collision,
        though the wrist sensor feels nothing of it)."""
        objs = set(self.grasp_targets)
        if held is not None:
            objs.add(held)
        surfaces = set()
        humans = set(plant.human_body_ids)
        for b in objs:
            for pt in p.getContactPoints(bodyA=b, physicsClientId=plant.client):
                if pt[2] != plant.robot and pt[2] not in humans and pt[2] not in objs:
                    surfaces.add(pt[2])  # the surface it rests on
        return objs, surfaces

    def _collision_rules(self, plant: "Plant", held: int | None, exempt: bool, pts=None) -> None:
        if pts is None:
            pts = p.getContactPoints(bodyA=plant.robot, physicsClientId=plant.client)
        if not pts or self.estop is not None:
            return
        allowed = None
        hits: dict[tuple[int, int], float] = {}
        for pt in pts:
            body = pt[2]
            if body == plant.robot or (pt[8] > TOUCH_DISTANCE_M and pt[9] <= 0.0):
                continue
            if allowed is None:
                allowed, surfaces = self._allowed_contacts(plant, held)
                humans = set(plant.human_body_ids)
            if body in allowed or (body in surfaces and pt[3] in SENSED_LINKS):
                continue
            if exempt and body in self.partner_bodies and pt[3] in SENSED_LINKS:
                continue  # a handover: the partner's hand on the hand, where the wrist senses force
            hits[(pt[3], body)] = hits.get((pt[3], body), 0.0) + float(pt[9])
        if hits:
            (link, body), force = max(hits.items(), key=lambda kv: kv[1])
            name = self.link_names.get(link, str(link))
            self._estop_body = body
            self._estop_toucher = plant.robot
            self.latch("collision", force, 0.0, f"{name} touched {self.body_label(body)}, normal force {force:.1f} N")
            return
        if held is not None:
            self._held_collision_rules(plant, held, exempt)

    def _held_collision_rules(self, plant: "Plant", held: int, exempt: bool) -> None:
        """What the arm carries counts as the arm: the held object may touch the robot, the table
        and the floor, containers (place targets), the active motion's grasp targets, and anything
        it is set down on (a contact from below: setting down is a contact motion, and the force
        rules govern it); anything else (another object or an obstacle from the side, a person but
        the handover partner's hand during the exchange) is a collision naming the pair."""
        c = plant.client
        fixtures = {plant.table, plant.plane, plant.robot}
        humans = set(plant.human_body_ids)
        hits: dict[int, float] = {}
        for pt in p.getContactPoints(bodyA=held, physicsClientId=c):
            body = pt[2]
            if body in fixtures or body in self.grasp_targets or (pt[8] > TOUCH_DISTANCE_M and pt[9] <= 0.0):
                continue
            if body in self._containers or (pt[7][2] > SUPPORT_NORMAL_Z and body not in humans):
                continue  # a place target, or a support from below (a place's contact: force rules govern)
            if exempt and body in self.partner_bodies:
                continue
            hits[body] = hits.get(body, 0.0) + float(pt[9])
        if hits:
            body, force = max(hits.items(), key=lambda kv: kv[1])
            self._estop_body = body
            self._estop_toucher = held
            self.latch("collision", force, 0.0, f"{self.body_label(held)} (held) touched {self.body_label(body)}, "
                       f"normal force {force:.1f} N")

    def _protective_accounting(self, d: float | None, limit: float, cap: float, dt: float) -> None:
        arm = self.plant.arm
        holding = self.handover_hold
        for_person = d is not None and (limit <= 0.0 or cap < STANDSTILL_MPS)
        stopped = self.estop is None and not holding and (for_person or arm.impedance.active)
        if stopped:
            if not self.protective_stop:
                cause = "force" if arm.impedance.active and not for_person else "human_distance"
                value = self.force_n if cause == "force" else (d if d is not None else 0.0)
                lim = self.limits.compliance_force_n if cause == "force" else self.limits.protective_stop_distance_m
                self._event("protective_stop", cause, value, lim, self._nearest if cause == "human_distance" else "")
                self._stop_cause = cause
            self.protective_stop_time_s += dt
            self.stop_run_s += dt
        elif self.protective_stop:
            if self.estop is None:  # (an emergency stop that takes over is its own event)
                self._event("resume", self._stop_cause, d if d is not None else self.query_distance_m,
                            self.limits.protective_stop_distance_m, f"stopped {self.stop_run_s:.2f} s")
            self.stop_run_s = 0.0
        self.protective_stop = stopped

    def body_label(self, body: int, link: int = -1) -> str:
        """A body's name for events: a scene object, obstacle or fixture by its scene name; a part
        of a person as ``<name>'s <part>`` (the handover partner's hand as ``handover partner's hand``)."""
        plant = self.plant
        for h in getattr(plant, "humans", None) or []:
            if body in h.bodies:
                parts = {h.torso: "head" if link >= 0 else "torso", h.upper: "upper arm", h.fore: "forearm",
                         h.hand: "hand"}
                return f"{h.spec.name}'s {parts.get(body, 'body')}"
        partner = getattr(plant, "partner", None)
        if partner is not None and body == partner.body:
            return "handover partner's hand"
        return plant.body_name(body)

    # -- grasp targets and reset -----------------------------------------------------------------
    def set_grasp_targets(self, names: Iterable[str]) -> None:
        """The objects the active motion intends to touch (by scene name)."""
        bodies = {self.plant.objects[n].body for n in names if n in self.plant.objects}
        if bodies:
            self.grasp_targets = bodies

    def cause_present(self) -> str | None:
        """Why the latched stop cannot be reset yet, or None when its cause is gone."""
        ev = self.estop
        if ev is None:
            return None
        lim = self.limits
        if ev.cause == "force":
            if self.force_n >= lim.compliance_force_n or self.plant.arm.impedance.active:
                return f"wrist force {self.force_n:.1f} N (must fall below {lim.compliance_force_n:.0f} N)"
        elif ev.cause == "human_distance":
            d = self.human_distance_m
            if d is not None and d < lim.protective_stop_distance_m:
                return f"person at {d:.3f} m (must be beyond {lim.protective_stop_distance_m:.2f} m)"
        elif ev.cause == "collision":
            b = self._estop_body
            a = getattr(self, "_estop_toucher", self.plant.robot)
            if b is not None and p.getContactPoints(bodyA=a, bodyB=b, physicsClientId=self.plant.client):
                return f"still touching {self.body_label(b)}"
        return None

    def acknowledge_estop(self, by: str = "operator") -> bool:
        """The operator's reset of a latched emergency stop (see :mod:`bt_manip.safety.operator`).

        True when no stop is latched afterwards. It takes effect only once the stop's cause is gone;
        while it is there the press is refused (a ``reset_refused`` event with the reason). Raises
        :class:`EstopResetRefused` (after a ``reset_refused`` event naming the node) when called while
        the tree is being ticked: the program that was stopped cannot reset its own stop, only a
        person can, between ticks."""
        if self.tick_in_progress:
            why = (f"acknowledge_estop called by {by} from {_issuing_node()} during a tick of the tree: an "
                   "emergency stop is reset by a person's deliberate action (the scene's operator, or "
                   "run.acknowledge_estop() between ticks), never by the task that was stopped")
            if self.estop is not None:
                self._event("reset_refused", self.estop.cause, self.estop.value, self.estop.limit, why)
            raise EstopResetRefused(why)
        if self.estop is None:
            return True
        ev = self.estop
        why = self.cause_present()
        if why is not None:
            self._event("reset_refused", ev.cause, ev.value, ev.limit,
                        f"{by} pressed reset, cause still present: {why}")
            return False
        self.estop = None
        self._estop_body = None
        self.estop_resets += 1
        self._event("reset", ev.cause, ev.value, ev.limit,
                    f"acknowledged by {by}; cleared the stop of t={ev.sim_time_s:.3f} s")
        self.plant.arm.release_halt()
        return True

    def report(self) -> dict:
        return {
            "estop": self.estop is not None,
            "events": [e.to_dict() for e in self.events],
            "max_tcp_speed_mps": round(self.max_tcp_speed_mps, 4),
            "peak_force_n": round(self.peak_force_n, 3),
            "min_human_distance_m": None if self.min_human_distance_m is None else round(self.min_human_distance_m, 4),
            "separation": self.limits.separation,
            "protective_stop_time_s": round(self.protective_stop_time_s, 4),
            "speed_violation_steps": self.speed_violation_steps,
            "link_speed_violation_steps": self.link_speed_violation_steps,
            "person_contact_steps": self.person_contact_steps,
            "estop_resets": self.estop_resets,
        }
