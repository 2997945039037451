"""Power and force limiting: the arm's effective mass from the mass matrix, checked against the
plant's own dynamics, and the ISO/TS 15066 speed relation."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from bt_manip.plant.panda import TCP_LINK
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.safety.pfl import BODY_REGIONS, effective_mass_kg, pfl_speed_mps

from .conftest import SIM


def _movable(body, c):
    return [j for j in range(p.getNumJoints(body, physicsClientId=c))
            if p.getJointInfo(body, j, physicsClientId=c)[2] != p.JOINT_FIXED]


def test_effective_mass_matches_the_response_to_a_force_at_the_tcp():
    with Plant(load_scene(SIM / "table_cup.yaml"), seed=0) as plant:
        c, body = plant.client, plant.arm.body
        joints = _movable(body, c)
        q = [p.getJointState(body, j, physicsClientId=c)[0] for j in joints]
        u = np.array([0.0, 0.0, -1.0])
        m = effective_mass_kg(body, TCP_LINK, q, u, c)
        assert 0.5 < m < 50.0
        # Free the joints (no motors, no gravity) and push the TCP with 10 N along u for one step:
        # the TCP's acceleration along u is F / m.
        p.setGravity(0, 0, 0, physicsClientId=c)
        for j in joints:
            p.resetJointState(body, j, p.getJointState(body, j, physicsClientId=c)[0], 0.0, physicsClientId=c)
            p.setJointMotorControl2(body, j, p.VELOCITY_CONTROL, force=0.0, physicsClientId=c)
        for cid in range(p.getNumConstraints(physicsClientId=c)):
            p.removeConstraint(p.getConstraintUniqueId(cid, physicsClientId=c), physicsClientId=c)
        pos = p.getLinkState(body, TCP_LINK, computeForwardKinematics=1, physicsClientId=c)[4]
        p.applyExternalForce(body, TCP_LINK, (10.0 * u).tolist(), pos, p.WORLD_FRAME, physicsClientId=c)
        p.stepSimulation(physicsClientId=c)
        v = np.array(p.getLinkState(body, TCP_LINK, computeLinkVelocity=1, physicsClientId=c)[6])
        a = float(v @ u) / plant.dt
        assert math.isclose(10.0 / a, m, rel_tol=0.15), (10.0 / a, m)


def test_pfl_speed_relation_for_the_hand_region():
    hand = BODY_REGIONS["hand"]
    v = pfl_speed_mps(hand.transient_force_n, hand.stiffness_npm, 5.0, hand.mass_kg)
    m_eff = 1.0 / (1.0 / 5.0 + 1.0 / 0.6)
    assert math.isclose(v, 140.0 / math.sqrt(75_000.0 * m_eff))
    assert 0.6 < v < 0.8  # ISO/TS 15066 A.3's order for a 5 kg robot on the hand: ~0.7 m/s
    # A fixed surface (infinite mass) allows less than a body that gives way.
    assert pfl_speed_mps(140.0, 75_000.0, 5.0) < v
