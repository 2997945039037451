"""The pybullet world as rerun 3D entities: every body's shapes once, its link poses per tick.

Entities (all under ``world``): ``world/robot/<link>``, ``world/table/<link>``,
``world/objects/<name>/<link>``, ``world/people/<name>/<link>``, ``world/bodies/<name>/<link>``
(anything else in the world, such as a handover partner's hand or a tray). Each link entity carries
the link's world pose (a ``Transform3D`` on the ``tick``/``sim_time`` timelines, sent only when it
moved); its shapes are static children ``.../v<i>`` with the shape's offset in the link frame.

Shapes come from pybullet's own model of each body (``getVisualShapeData``, i.e. from the URDF or
the primitive a scene created): meshes as ``Asset3D`` (obj/stl/glb/gltf), boxes, cylinders, spheres
and capsules as primitives. A visual mesh larger than ``MESH_BUDGET_BYTES`` is replaced by the link's
collision mesh (for the Panda: 0.4 MB instead of 9 MB per recording) unless ``full_meshes``.

Frame conventions measured on pybullet 3.2.7: visual shape offsets are relative to the URDF link
frame, collision shape offsets relative to the link's inertial frame, and the base pose pybullet
reports is that of the base's inertial frame.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field

import pybullet as p
import rerun as rr

from .columns import ColumnBatch

GEOM_SPHERE, GEOM_BOX, GEOM_CYLINDER, GEOM_MESH, GEOM_PLANE, GEOM_CAPSULE = 2, 3, 4, 5, 6, 7
MESH_EXTS = {".obj", ".stl", ".glb", ".gltf"}
#: Visual meshes above this size (bytes) are drawn with the link's collision mesh instead.
MESH_BUDGET_BYTES = 300_000
#: A link is logged again only when it moved more than this (m, or quaternion component).
MOVE_EPS = 1e-5
ROBOT_GREY = (215, 215, 220, 255)
ROBOT_DARK = (70, 70, 75, 255)
TABLE_COLOR = (170, 130, 95, 255)
PERSON_COLOR = (235, 180, 150, 255)


@functools.lru_cache(maxsize=64)
def _file_bytes(path: str) -> bytes:
    with open(path, "rb") as f:
        return f.read()


def _rgba(c) -> tuple[int, int, int, int]:
    return tuple(int(round(255 * max(0.0, min(1.0, float(v))))) for v in c)  # type: ignore[return-value]


def safe_part(name: str) -> str:
    """An entity path part made of letters, digits and ``_`` (other characters become ``_``)."""
    out = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in name)
    return out or "_"


@dataclass
class _Link:
    entity: str
    index: int  # -1 for the base
    last: tuple | None = None


@dataclass
class _Body:
    uid: int
    name: str
    entity: str
    links: list[_Link] = field(default_factory=list)
    base_inertial_inv: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    link_indices: list[int] = field(default_factory=list)


class SceneLogger:
    """Logs the bodies of one plant; :meth:`tick` samples the poses into a :class:`ColumnBatch`."""

    def __init__(self, rec: rr.RecordingStream, plant, batch: ColumnBatch, *, full_meshes: bool = False):
        self.rec = rec
        self.plant = plant
        self.client = plant.client
        self.batch = batch
        self.full_meshes = full_meshes
        self.bodies: dict[int, _Body] = {}
        self.n_bodies_seen = 0
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.discover()

    # -- bodies ------------------------------------------------------------------------------
    def _group(self, uid: int) -> tuple[str, str, tuple | None]:
        plant = self.plant
        name = plant.body_name(uid)
        if uid == plant.robot:
            return "world/robot", "robot", None
        if uid == plant.table:
            return "world/table", "table", TABLE_COLOR
        if uid in getattr(plant, "human_body_ids", ()):
            raw = self._person_part(uid) or f"person_{uid}"
            return "world/people/" + "/".join(safe_part(x) for x in raw.split("/")), raw, PERSON_COLOR
        if name in plant.objects:
            return f"world/objects/{safe_part(name)}", name, None
        raw = p.getBodyInfo(uid, physicsClientId=self.client)[1].decode() or name
        return f"world/bodies/{safe_part(raw)}_{uid}", raw, None

    def _person_part(self, uid: int) -> str | None:
        """'<name>/<part>' for a body of a person in the scene, or 'partner' for the handover partner."""
        parts = {"torso": "torso", "upper": "upper_arm", "fore": "forearm", "hand": "hand"}
        for h in getattr(self.plant, "humans", None) or []:
            for attr, part in parts.items():
                if getattr(h, attr, None) == uid:
                    return f"{getattr(h.spec, 'name', 'person')}/{part}"
            if uid in getattr(h, "bodies", ()):
                return f"{getattr(h.spec, 'name', 'person')}/body_{uid}"
        partner = getattr(self.plant, "partner", None)
        if partner is not None and getattr(partner, "body", None) == uid:
            return "partner/hand"
        return None

    def discover(self) -> None:
        """Log the shapes of bodies not seen yet (the world may gain bodies during a run)."""
        n = p.getNumBodies(physicsClientId=self.client)
        if n == self.n_bodies_seen:
            return
        self.n_bodies_seen = n
        for i in range(n):
            uid = p.getBodyUniqueId(i, physicsClientId=self.client)
            if uid in self.bodies or uid == getattr(self.plant, "plane", None):
                continue
            self._add_body(uid)

    def _add_body(self, uid: int) -> None:
        c = self.client
        entity, name, color = self._group(uid)
        body = _Body(uid, name, entity)
        dyn = p.getDynamicsInfo(uid, -1, physicsClientId=c)
        body.base_inertial_inv = p.invertTransform(dyn[3], dyn[4])
        link_names = {-1: "base"}
        for j in range(p.getNumJoints(uid, physicsClientId=c)):
            link_names[j] = safe_part(p.getJointInfo(uid, j, physicsClientId=c)[12].decode())
        shapes: dict[int, list] = {}
        for v in p.getVisualShapeData(uid, physicsClientId=c):
            shapes.setdefault(v[1], []).append(v)
        is_robot = uid == self.plant.robot
        for index, vis in sorted(shapes.items()):
            lentity = f"{entity}/{link_names.get(index, f'link{index}')}"
            for k, v in enumerate(vis):
                rgba = color or (_rgba(v[7]) if not is_robot else
                                 (ROBOT_DARK if "finger" in lentity or "hand" in lentity else ROBOT_GREY))
                self._log_shape(f"{lentity}/v{k}", uid, index, v, rgba)
            body.links.append(_Link(lentity, index))
        body.link_indices = [lk.index for lk in body.links if lk.index >= 0]
        self.bodies[uid] = body

    def _log_shape(self, entity: str, uid: int, index: int, v, rgba) -> None:
        geom, dims, fname = v[2], v[3], v[4]
        pos, orn = v[5], v[6]
        scale = None
        if geom == GEOM_MESH:
            path = fname.decode(errors="replace") if isinstance(fname, bytes) else str(fname)
            path, pos, orn = self._mesh_choice(uid, index, path, pos, orn)
            if path is None:
                return
            scale = [float(d) for d in dims]
            archetype = rr.Asset3D(contents=_file_bytes(path), media_type=_media_type(path), albedo_factor=rgba)
        elif geom == GEOM_BOX:
            archetype = rr.Boxes3D(half_sizes=[[d / 2 for d in dims]], colors=[rgba], fill_mode="solid")
        elif geom == GEOM_CYLINDER:
            archetype = rr.Cylinders3D(lengths=[dims[0]], radii=[dims[1]], colors=[rgba], fill_mode="solid")
        elif geom == GEOM_SPHERE:
            archetype = rr.Ellipsoids3D(radii=[dims[0]], colors=[rgba], fill_mode="solid")
        elif geom == GEOM_CAPSULE:
            archetype = rr.Capsules3D(lengths=[dims[0]], radii=[dims[1]], translations=[[0, 0, -dims[0] / 2]],
                                      colors=[rgba], fill_mode="solid")
        else:  # planes and heightfields: not drawn
            return
        self.rec.log(entity, rr.Transform3D(translation=pos, quaternion=orn, scale=scale), archetype, static=True)

    def _mesh_choice(self, uid: int, index: int, path: str, pos, orn):
        """(path, offset pos, offset orn in the link frame) of the mesh to draw, or None."""
        ok = os.path.splitext(path)[1].lower() in MESH_EXTS and os.path.isfile(path)
        if ok and (self.full_meshes or os.path.getsize(path) <= MESH_BUDGET_BYTES):
            return path, pos, orn
        c = self.client
        for s in p.getCollisionShapeData(uid, index, physicsClientId=c):
            cpath = s[4].decode(errors="replace") if isinstance(s[4], bytes) else str(s[4])
            if s[2] == GEOM_MESH and os.path.splitext(cpath)[1].lower() in MESH_EXTS and os.path.isfile(cpath):
                # Collision offsets are relative to the inertial frame: move them to the link frame.
                dyn = p.getDynamicsInfo(uid, index, physicsClientId=c)
                lpos, lorn = p.multiplyTransforms(dyn[3], dyn[4], s[5], s[6])
                return cpath, lpos, lorn
        return (path, pos, orn) if ok else (None, pos, orn)

    # -- per tick ----------------------------------------------------------------------------
    def tick(self, tick: int, t: float) -> None:
        """Sample every link pose; queue the ones that moved since they were last sent."""
        self.discover()
        c = self.client
        batch = self.batch
        for body in self.bodies.values():
            states = None
            if body.link_indices:
                states = p.getLinkStates(body.uid, body.link_indices, computeForwardKinematics=1,
                                         physicsClientId=c)
            k = 0
            for link in body.links:
                if link.index < 0:
                    bpos, born = p.getBasePositionAndOrientation(body.uid, physicsClientId=c)
                    pos, orn = p.multiplyTransforms(bpos, born, *body.base_inertial_inv)
                else:
                    st = states[k]
                    k += 1
                    pos, orn = st[4], st[5]
                pose = (*pos, *orn)
                last = link.last
                if last is not None and _near(pose, last):
                    continue
                link.last = pose
                batch.transform(link.entity, tick, t, pos, orn)


def _near(a: tuple, b: tuple, eps: float = MOVE_EPS) -> bool:
    """Every component of two 7-tuples within ``eps`` (unrolled: this runs for every link every tick)."""
    return (-eps < a[0] - b[0] < eps and -eps < a[1] - b[1] < eps and -eps < a[2] - b[2] < eps
            and -eps < a[3] - b[3] < eps and -eps < a[4] - b[4] < eps and -eps < a[5] - b[5] < eps
            and -eps < a[6] - b[6] < eps)


def _media_type(path: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    return {".obj": "model/obj", ".stl": "model/stl", ".glb": "model/gltf-binary",
            ".gltf": "model/gltf+json"}[ext]
