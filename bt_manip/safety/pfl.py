"""Power and force limiting (PFL) by speed: the contact speed at which a transient contact stays
within a force limit, from the effective mass of the arm and its load and the stiffness touched.

ISO/TS 15066:2016, Annex A.3 (eq. A.6 with the energy transfer E = F^2 / (2k) = m v^2 / 2):

    v_rel,max = F_max / sqrt(k * m_eff),   m_eff = (1/m_R + 1/m_H)^-1

with m_R the robot's effective mass along the motion and m_H the touched body's (infinite for a
fixed surface such as the table, so m_eff = m_R; an object on the table counts as fixed: it is
pressed against the table). m_R follows from the arm's joint-space mass matrix M(q) and the TCP's
translational Jacobian J (m = 1 / (u^T J M^-1 J^T u) along the unit direction u, Khatib's
operational-space inertia) plus the load's mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p


@dataclass(frozen=True)
class BodyRegion:
    stiffness_npm: float  # k (N/m)
    mass_kg: float  # m_H, the region's effective mass
    transient_force_n: float  # F_max for transient contact


#: ISO/TS 15066:2016 Table A.2 (permissible transient force = 2 x quasi-static) and Table A.3
#: (effective masses, spring constants). Hands and fingers: k 75 N/mm, m_H 0.6 kg, 2 x 140 N;
#: we take the quasi-static 140 N as the transient bound, under this project's 150 N ceiling.
BODY_REGIONS: dict[str, BodyRegion] = {
    "hand": BodyRegion(75_000.0, 0.6, 140.0),
    "forearm": BodyRegion(40_000.0, 2.0, 150.0),  # Table A.3 lower arm 40 N/mm, 2 kg; 2 x 160 N capped
    "upper_arm": BodyRegion(30_000.0, 3.0, 150.0),  # upper arm 30 N/mm, 3 kg; 2 x 150 N capped
    "chest": BodyRegion(25_000.0, 40.0, 140.0),  # chest 25 N/mm, 40 kg; 2 x 140 N capped
}

#: Contact stiffness (N/m) of the fingers on an object in this plant. Measured with
#: ``bench/bench_contact_stiffness.py --trace 0.01 0.03 0.05 0.15``: closed fingers driven straight
#: down onto the rim of ``sim/table_cup.yaml``'s cup (seed 0; m_R 7.23 kg along -z; the monitor
#: attached, the cup a grasp target). The first raw wrist reading of the contact, and its ratio
#: to the contact speed (= sqrt(k m_R) for a spring of stiffness k hit at speed v):
#:
#:   contact speed (m/s)      0.010  0.030  0.050  0.150
#:   first raw reading (N)       16     49     72    149
#:   F / v (N s/m)             1600   1630   1440    993
#:
#: so k = 1630^2 / 7.23 = 3.7e5 N/m. The table top (``--onto table``, 12 cm in front of the cup;
#: m_R 10.0 kg): 17 N at 0.010, 46 N at 0.020, 120 N at 0.050 m/s, F / v up to 2400, k = 5.8e5 N/m.
#: The larger peaks seen on the rim (62-87 N filtered at 0.01-0.03 m/s) came later, from the arm
#: coming back after its yield faster than the contact speed, which the monitor's hold after a
#: contact and the arm's return cap (the move's speed and the offset's return together within the
#: cap) prevent.
OBJECT_STIFFNESS_NPM = 3.7e5
TABLE_STIFFNESS_NPM = 5.8e5
#: What the fingers may touch near the end of a contact phase: an object pressed on the table, or
#: the table itself. The stiffer of the two sets the cap.
CONTACT_STIFFNESS_NPM = max(OBJECT_STIFFNESS_NPM, TABLE_STIFFNESS_NPM)


def effective_mass_kg(body: int, link: int, q_all: list[float], u: np.ndarray, client: int,
                      load_kg: float = 0.0) -> float:
    """The arm's effective mass (kg) at ``link``'s origin along the unit direction ``u``, plus the
    load: 1 / (u^T J M^-1 J^T u) + load_kg. ``q_all``: positions of every movable joint."""
    n = len(q_all)
    zero = [0.0] * n
    M = np.array(p.calculateMassMatrix(body, list(q_all), physicsClientId=client))
    jt, _ = p.calculateJacobian(body, link, [0.0, 0.0, 0.0], list(q_all), zero, zero, physicsClientId=client)
    J = np.array(jt)
    nu = float(np.linalg.norm(u))
    if nu < 1e-9:
        u = np.array([0.0, 0.0, -1.0])
    else:
        u = np.asarray(u, dtype=float) / nu
    ju = J.T @ u  # (n,)
    lam = float(ju @ np.linalg.solve(M, ju))
    return (1.0 / lam if lam > 1e-12 else math.inf) + load_kg


def pfl_speed_mps(force_n: float, stiffness_npm: float, robot_mass_kg: float,
                  body_mass_kg: float = math.inf) -> float:
    """ISO/TS 15066 A.6: the largest relative speed (m/s) whose transient contact force with a
    spring of ``stiffness_npm`` stays within ``force_n``, with the two-body reduced mass."""
    inv = 1.0 / robot_mass_kg + (0.0 if math.isinf(body_mass_kg) else 1.0 / body_mass_kg)
    m_eff = 1.0 / inv
    return force_n / math.sqrt(stiffness_npm * m_eff)
