"""Reachability of a TCP pose: IK on the arm's kinematic copy, and the arm clear of the table.

IK alone is not enough near the edge of the workspace: a stretched arm can reach a low pose with
its elbow through the table (measured: a side grasp at (0.78, 0.30) solved with the forearm
229 N into the table). The solution's links (all but the hand and fingers, which the grasp's own
table check covers) must stay above the support surface.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

#: Links of the arm checked against the table: the upper arm to the wrist flange (not the hand).
ARM_LINKS = (2, 3, 4, 5, 6, 7)


def lowest_arm_z(kin, q) -> float:
    kin.set_q(q)
    return float(min(p.getAABB(kin.body, link, physicsClientId=kin.client)[0][2] for link in ARM_LINKS))


def make_reach(arm, support_z: float, margin_m: float = 0.02, tol_m: float = 0.002, tol_rad: float = 0.02):
    """A ``reach(pos, orn) -> (ok, error_m)`` for planners, seeded at the arm's current angles; the
    tolerances are those a move settles to (as :meth:`Panda.reachable`)."""

    def reach(pos, orn):
        q, perr, oerr = arm.kin.solve(np.asarray(pos, dtype=float), np.asarray(orn, dtype=float), arm.q())
        if perr > tol_m or oerr > tol_rad:
            reach.why = f"IK error {perr * 1000:.0f} mm"
            return False, perr
        low = lowest_arm_z(arm.kin, q)
        if low < support_z + margin_m:
            reach.why = f"arm {(support_z - low) * 1000:+.0f} mm into the table"
            return False, perr
        reach.why = "ok"
        return True, perr

    reach.why = ""
    return reach
