"""Force-closure quality of a two-finger grasp, from friction cones.

Three measures, all for soft-finger contacts (Coulomb friction ``mu`` and torsional friction about
the contact normal, ``mu * patch/4`` per unit normal force for a line contact of length ``patch``):

* **antipodal margin** (rad): ``atan(mu)`` minus the largest angle between a contact normal and the
  line joining the contacts, after tilting the normals by the perception uncertainty. Positive:
  squeezing alone keeps both contacts inside their friction cones.
* **epsilon** (Ferrari-Canny, L1): the radius of the largest origin-centred ball in the grasp
  wrench space, the convex hull of both contacts' wrenches with the normal forces summing to one
  (torques about the object's centre divided by its size). Zero when the grasp is not force closure.
* **grip needed** (N): the normal force per finger at which the wrench space contains the wrench
  that carries the object's weight (times a factor for accelerations). A grasp far from the centre
  of mass needs a large grip to stop the object turning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..plant.geometry import cross3

CONE_EDGES = 8


@dataclass
class Quality:
    antipodal_margin_rad: float
    epsilon: float
    grip_needed_n: float
    force_closure: bool

    def as_dict(self) -> dict:
        return {"antipodal_margin_rad": round(self.antipodal_margin_rad, 4), "epsilon": round(self.epsilon, 5),
                "grip_needed_n": round(self.grip_needed_n, 2) if math.isfinite(self.grip_needed_n) else None,
                "force_closure": self.force_closure}


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.acos(max(-1.0, min(1.0, c)))


def antipodal_margin(contacts, mu: float, normal_uncertainty_rad: float = 0.0) -> float:
    (p1, n1), (p2, n2) = contacts
    line = p2 - p1
    if np.linalg.norm(line) < 1e-9:
        return -math.pi
    th1 = _angle(n1, line)  # n1 points into the object, towards p2
    th2 = _angle(n2, -line)
    return math.atan(mu) - max(th1, th2) - normal_uncertainty_rad


#: Unit directions of the friction cone's edges in the tangent plane (cos, sin of 2 pi k / CONE_EDGES).
_EDGE_COS = np.array([math.cos(2 * math.pi * k / CONE_EDGES) for k in range(CONE_EDGES)])[:, None]
_EDGE_SIN = np.array([math.sin(2 * math.pi * k / CONE_EDGES) for k in range(CONE_EDGES)])[:, None]


def contact_wrenches(p: np.ndarray, n: np.ndarray, mu: float, torsion: float, ref: np.ndarray, rho: float) -> np.ndarray:
    """Wrenches (k, 6) spanning one soft contact's set at unit normal force."""
    n = n / np.linalg.norm(n)
    t1 = cross3(n, (0.0, 0.0, 1.0))
    if np.linalg.norm(t1) < 1e-6:
        t1 = cross3(n, (1.0, 0.0, 0.0))
    t1 /= np.linalg.norm(t1)
    t2 = cross3(n, t1)
    r = p - ref
    out = np.empty((CONE_EDGES + 2, 6))
    # All cone edges at once (the same operations, in the same order, as edge by edge).
    f = n + mu * (_EDGE_COS * t1 + _EDGE_SIN * t2)
    out[:CONE_EDGES, :3] = f
    out[:CONE_EDGES, 3:] = np.cross(r, f) / rho
    rn = cross3(r, n)
    for i, s in enumerate((1.0, -1.0)):  # torsional friction about the normal
        out[CONE_EDGES + i, :3] = n
        out[CONE_EDGES + i, 3:] = (rn + s * torsion * n) / rho
    return out


def grasp_quality(contacts, mu: float, com: np.ndarray, rho: float, weight_n: float,
                  normal_uncertainty_rad: float = 0.0, patch_m: float = 0.02, load_factor: float = 1.5) -> Quality:
    """Measures of one grasp; ``weight_n`` is the object's estimated weight (N)."""
    margin = antipodal_margin(contacts, mu, normal_uncertainty_rad)
    torsion = mu * patch_m / 4
    w1 = contact_wrenches(contacts[0][0], contacts[0][1], mu, torsion, com, rho)
    w2 = contact_wrenches(contacts[1][0], contacts[1][1], mu, torsion, com, rho)
    gws = np.vstack([w1, w2])
    try:
        hull = ConvexHull(gws)
    except (QhullError, ValueError):
        return Quality(margin, 0.0, math.inf, False)
    a, b = hull.equations[:, :6], hull.equations[:, 6]  # a.x + b <= 0 inside, |a| = 1
    eps = float(np.min(-b))
    fc = eps > 1e-9
    if not fc:
        return Quality(margin, 0.0, math.inf, False)
    # Largest t with t * d inside, d the unit wrench that holds the weight up (no torque about com).
    d = np.array([0, 0, 1.0, 0, 0, 0])
    ad = a @ d
    pos = ad > 1e-12
    t_max = float(np.min(-b[pos] / ad[pos])) if pos.any() else math.inf
    grip = load_factor * weight_n / (2 * t_max) if t_max > 0 else math.inf  # two fingers share the sum
    return Quality(margin, eps, grip, True)
