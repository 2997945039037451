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

#: Contact stiffness (N/m) of the fingers on an object in this plant. Measured: closed fingers
#: driven straight down onto the rim of ``sim/table_cup.yaml``'s cup (seed 0, m_R 7.23 kg along -z,
#: monitor attached with max_force_n 50, cup a grasp target), peak filtered / raw wrist force:
#:
#:   contact speed (m/s)  0.012  0.024  0.058  0.110  0.161  0.261
#:   filtered peak (N)     82.2   81.7  103.3  157.2  148.9  319.5
#:   raw peak (N)          97.2  108.5  156.4  190.3  270.8  338.7
#:
#: The peak is F0 + v sqrt(k m_R) with F0 ~ 80 N (the 50 N compliance threshold plus the force
#: that builds up during the median filter's and the servo's delay) and a slope of ~950 N per m/s,
#: so k = 950^2 / 7.23 ~ 1.2e5 N/m. F0 is above the 75 N e-stop level already at 12 mm/s: on this
#: plant a speed cap alone cannot keep a stiff contact within 1.5 x max_force_n; the reaction
#: (the filter's delay) must shrink too.
OBJECT_STIFFNESS_NPM = 1.2e5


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
