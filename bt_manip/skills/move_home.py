"""``move_home``: back to the ready pose (gripper down, in front of the base), out of the camera's way."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from py_trees.common import Status
from pydantic import Field

from ..plant.panda import MAX_JOINT_SPEED_RADPS, Q_HOME
from ..spec.base import NodeSpec
from .motion import MotionSkill, ik_miss

#: How far (m) the TCP may dip below the safe height during the joint move home.
DIP_M = 0.02
#: Steps (m) in which move_home rises higher when the joint move from lower would dip.
RISE_STEP_M = 0.025
#: The rise is a via point on the way home: it needs clearance, not millimetres. Its position
#: tolerance (m); near a wrist limit the arm may get no closer than 2-5 mm to a pose straight up.
RISE_TOL_M = 0.01
#: Its orientation tolerance (rad).
RISE_TOL_RAD = 0.05


class MoveHomeSpec(NodeSpec):
    """Go home: straight up to a safe height, then a joint move to the home angles."""

    speed_mps: float = Field(0.25, gt=0, le=1.0, description="TCP speed bound (m/s).")
    safe_height_m: float = Field(0.30, ge=0.0, le=0.6, description="TCP height above the table to rise to "
                                 "before the joint move, and to stay above during it (m).")
    timeout_s: float = Field(20.0, gt=0, le=60.0, description="Time allowed for the joint move (s, excluding "
                             "protective stops).")


class MoveHome(MotionSkill):
    """Rise straight up (if lower than the safe height), then move the joints to the home angles.

    The joint move keeps the TCP above the safe height (within 2 cm): when the path home from
    there would swing lower (an elbow that drifted during earlier moves can make it), the arm
    first rises higher, in 2.5 cm steps up to 25 cm, until the predicted path clears.

    The joint move is timed so that the TCP stays under ``speed_mps`` (its path is computed on the
    kinematic copy of the arm beforehand); a joint move has no IK to drift into
    odd configurations, which a straight TCP line home can when the wrist is near its limits.
    SUCCESS when the arm is at the home angles (within 0.01 rad); FAILURE with ``IK_UNREACHABLE``
    when the rise is out of reach, ``TRACKING`` when the arm cannot follow, ``TIMEOUT`` when the
    joint move does not finish in ``timeout_s``; RUNNING while moving.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("IK_UNREACHABLE", "TRACKING", "TIMEOUT")

    phase_tol_m = {"rising": RISE_TOL_M}

    def plan(self) -> None:
        arm = self.plant.arm
        pos, orn = arm.cmd_pos.copy(), arm.cmd_orn.copy()
        self.joint = None
        q = arm.q()
        if float(np.max(np.abs(q - np.array(Q_HOME)))) <= 0.01:
            return
        z_safe = self.plant.table_top_z + self.spec.safe_height_m
        h = self.clear_height(pos, orn, q, z_safe)
        if h is not None and h > pos[2] + 1e-3:
            self.phases = [("rising", np.array([pos[0], pos[1], h]), orn, self.spec.speed_mps)]

    def clear_height(self, pos: np.ndarray, orn: np.ndarray, q: np.ndarray, z_safe: float) -> float | None:
        """Height (m) to rise to: the lowest of max(current, safe height) + 0, 2.5, ... 25 cm from
        which the joint move home keeps the TCP above the safe height (less ``DIP_M``), predicted
        on the arm's kinematic copy. A joint move from an arm whose elbow has drifted can swing the
        TCP well below its start (measured 11 cm from over the tray in clear_table, into a bottle
        standing in it). When no height clears, the one whose path stays highest.

        The rise is followed up on the kinematic copy in 2.5 cm steps, each IK solve seeded with
        the last, as the arm's tracker follows a line (a single solve from the start can miss a
        rise the arm makes easily: measured 5 mm short over clear_table's tray). None, after
        refusing with ``IK_UNREACHABLE``, when even the safe height is out of reach."""
        kin = self.plant.arm.kin
        z0 = max(float(pos[2]), z_safe)
        best_low, best_h = -np.inf, z0
        qh, z = q, float(pos[2])
        for k in range(11):
            h = z0 + RISE_STEP_M * k
            while z < h - 1e-3:
                z = min(h, z + RISE_STEP_M)
                qh, perr, oerr = kin.solve(np.array([pos[0], pos[1], z]), orn, qh)
                if perr > RISE_TOL_M or oerr > RISE_TOL_RAD:
                    if k == 0:
                        self.refuse("IK_UNREACHABLE", f"safe height pose {np.round([pos[0], pos[1], z], 3).tolist()} "
                                    f"is out of reach ({ik_miss(perr, oerr, RISE_TOL_M, RISE_TOL_RAD)})")
                        return None
                    return best_h  # higher is out of reach
            low = self.lowest_tcp_z(qh)
            if low >= z_safe - DIP_M:
                return h
            if low > best_low:
                best_low, best_h = low, h
        return best_h

    def lowest_tcp_z(self, q0: np.ndarray, samples: int = 24) -> float:
        """Lowest TCP height (m) on the smoothstep joint move q0 -> home, on the kinematic copy."""
        kin, q1 = self.plant.arm.kin, np.array(Q_HOME)
        us = np.linspace(0.0, 1.0, samples + 1)
        return min(float(kin.fk(q0 + (u * u * (3 - 2 * u)) * (q1 - q0))[0][2]) for u in us)

    def duration_for_speed(self, q0: np.ndarray, q1: np.ndarray, samples: int = 24) -> float:
        """Shortest duration of the smoothstep joint move q0 -> q1 whose TCP speed stays under
        ``speed_mps``, from the TCP path on the kinematic copy of the arm."""
        kin = self.plant.arm.kin
        us = np.linspace(0.0, 1.0, samples + 1)
        pts = np.array([kin.fk(q0 + (u * u * (3 - 2 * u)) * (q1 - q0))[0] for u in us])
        # At duration T the time between samples is T / samples: speed = step length * samples / T.
        peak_step = float(np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        return 1.1 * peak_step * samples / self.spec.speed_mps

    def on_finished(self) -> Status:
        arm = self.plant.arm
        if self.joint is None:
            q = arm.q()
            dq = np.abs(np.array(Q_HOME) - q)
            if float(np.max(dq)) < 0.01:
                self.feedback_message = "home [joint error < 0.01 rad]"
                return Status.SUCCESS
            t_needed = max(0.5, self.duration_for_speed(q, np.array(Q_HOME)))
            frac = float(np.max(dq / np.array(MAX_JOINT_SPEED_RADPS))) / t_needed
            self.joint = arm.move_joints(Q_HOME, speed_frac=min(1.0, max(1e-3, frac)))
            self.t_joint = self.active_now()
        jm = self.joint
        if jm["state"] == "done":
            self.feedback_message = "home [joint error < 0.01 rad]"
            return Status.SUCCESS
        if jm["state"] == "failed":
            return self.fail("TRACKING", "the arm did not settle at the home joint angles")
        if self.active_now() - self.t_joint > self.spec.timeout_s:
            arm.cancel()
            return self.fail("TIMEOUT", f"home joint move not done after {self.spec.timeout_s:.1f} s")
        err = float(np.max(np.abs(arm.q() - np.array(Q_HOME))))
        self.feedback_message = f"to the home angles [max error {err:.3f} rad]"
        return Status.RUNNING
