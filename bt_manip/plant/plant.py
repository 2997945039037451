"""The plant: a pybullet world built from a scene file, stepped on sim time.

``Plant.step()`` runs, at every physics step: the arm controller, ``stepSimulation``, the sensors,
then every registered step hook (the safety monitor first). Skills act only through the plant's
arm and gripper commands and sense through its sensors: the wrist force/torque (:attr:`Plant.wrist`),
the finger contacts, and the RGB-D camera (:meth:`Plant.capture`, rendered only when a skill asks).
Ground-truth object poses (:meth:`Plant.true_pose`) exist for success criteria and logs, not for skills.

Randomness: object placement, sensor noise, the camera's noise and the handover partner each draw
from their own generator seeded by the episode seed, so adding noise does not move the objects.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pybullet as p
import pybullet_data

from ..errors import TaskError
from .camera import Camera, Frame
from .geometry import quat_from_yaw, quat_to_matrix
from .panda import FINGER_JOINTS, HAND_LINK, Panda
from .scene import BoxObject, CylinderObject, LoadedScene, MeshObject, SphereObject, UrdfObject

#: Gap (m) up to which a fresh closest-point query counts a finger as touching a body.
CONTACT_MARGIN_M = 0.001


def _normals_along(points, axis: np.ndarray, robot: int) -> dict[int, float]:
    """Per touched body, the contact normal (on the body, towards the finger) most along ``axis``."""
    best: dict[int, float] = {}
    for pt in points:
        if pt[2] == robot:
            continue
        n = pt[7]
        along = n[0] * axis[0] + n[1] * axis[1] + n[2] * axis[2]
        if abs(along) > abs(best.get(pt[2], 0.0)):
            best[pt[2]] = float(along)
    return best


def _squeezed(sides: list[dict[int, float]]) -> int | None:
    """The body both fingers press from opposite sides along the closing axis, if any."""
    both = sorted(b for b in set(sides[0]) & set(sides[1])
                  if abs(sides[0][b]) > 0.5 and abs(sides[1][b]) > 0.5 and sides[0][b] * sides[1][b] < 0)
    return both[0] if both else None


@dataclass
class PlantObject:
    name: str
    body: int
    spec: object
    mass_kg: float
    friction: float
    initial_pos: np.ndarray
    initial_orn: np.ndarray
    category: str = "object"


def median_rows(rows) -> np.ndarray:
    """Column-wise median of a few rows: the values of ``np.median(rows, axis=0)`` at a tenth of
    its cost (it runs at every physics step)."""
    s = np.sort(np.array(rows), axis=0)
    h = len(s) // 2
    return s[h] if len(s) % 2 else (s[h - 1] + s[h]) / 2


class WristSensor:
    """Filtered, tared wrist force/torque in the world frame.

    pybullet's joint reaction forces spike for single steps at contact; a running median over
    ``window`` steps removes those spikes before any limit is checked.
    """

    def __init__(self, arm: Panda, window: int = 5, noise_n: float = 0.0, rng: np.random.Generator | None = None):
        self.arm = arm
        self.buf: deque[np.ndarray] = deque(maxlen=window)
        # The same readings as ``buf``, one column each, for the per-step median once it is full
        # (the median does not depend on the order of the readings).
        self._ring = np.zeros((6, window))
        self._count = 0
        self.tare = np.zeros(6)
        self.raw = np.zeros(6)
        self.filtered = np.zeros(6)
        #: White noise (N per force axis; a tenth of it in N m on torques), as a real sensor has.
        self.noise_n = float(noise_n)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        #: Weight (N) of a held object that :attr:`force` leaves out; the safety monitor sets it
        #: from the object model while the object hangs in the fingers.
        self.payload_n = 0.0
        #: Readings taken so far: the safety monitor checks that it grows at every physics step
        #: (a sensor that stops updating is a fault, not a quiet wrist).
        self.readings = 0

    def update(self) -> None:
        self.readings += 1
        self.raw = self.arm.wrench_raw()
        if self.noise_n > 0:
            n = self.rng.normal(0.0, 1.0, 6) * self.noise_n
            n[3:] *= 0.1
            self.raw = self.raw + n
        self.buf.append(self.raw)
        w = self.buf.maxlen
        self._ring[:, self._count % w] = self.raw
        self._count += 1
        if self._count >= w:  # median_rows(self.buf)'s values, from the ring (a fifth of the cost)
            s = np.sort(self._ring, axis=1)
            h = w // 2
            self.filtered = s[:, h] if w % 2 else (s[:, h - 1] + s[:, h]) / 2
        else:
            self.filtered = median_rows(self.buf)

    def set_tare(self) -> None:
        """Take the current filtered reading as zero (hand weight, and a held object's weight)."""
        self.tare = self.filtered.copy()

    @property
    def force(self) -> np.ndarray:
        """External force on the hand (N, world frame), tare and held object's weight removed.

        (The sensor's sign: the reaction of the hand on the arm; a push down on the hand reads +z.)
        """
        f = self.filtered[:3] - self.tare[:3]
        f[2] -= self.payload_n
        return f

    @property
    def external(self) -> np.ndarray:
        """External force on the hand (N, world frame) as measured, tare removed, nothing else:
        a held 0.2 kg cup gives (0, 0, -1.96), a push up on the hand +z, a person pulling the held
        object towards them the pull's direction. Skills use this one (it needs no object model)."""
        return -(self.filtered[:3] - self.tare[:3])

    @property
    def force_n(self) -> float:
        return float(np.linalg.norm(self.force))


#: Worlds of closed plants kept for the next plant of the same static scene (``Plant.reuse_worlds``):
#: key -> (client, plane, table, arm, saved state id).
_WORLDS: dict[tuple, tuple] = {}


class Plant:
    """A pybullet world for one episode. Deterministic for a given scene and seed."""

    #: Keep the world of a closed plant (the physics client with the floor, the table and the arm,
    #: and the arm's kinematic copy) for the next plant of a scene with the same floor, table, arm
    #: and physics in this process, instead of loading them again (~0.1 s of CPU an episode).
    #: ``close()`` then removes every other body, in the reverse order of their creation, and
    #: restores the state saved when the world was built; the next plant resets the arm as a new one
    #: starts. Only scenes without people or a handover partner (their constraints and collision
    #: filters) are reused. Evaluation workers set this; ``tests/test_plant_reuse.py`` checks that a
    #: reused world gives every episode's report, field for field, as a new one does.
    reuse_worlds = False

    def __init__(self, scene: LoadedScene, seed: int = 0, gui: bool = False):
        self.scene = scene
        self.spec = scene.spec
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)  # scene randomisation
        streams = np.random.SeedSequence(self.seed).spawn(3)
        sensor_rng, camera_rng, partner_rng = (np.random.default_rng(s) for s in streams)
        self.gui = gui
        ph = self.spec.physics
        self.dt = ph.time_step_s
        t = self.spec.table
        r = self.spec.robot
        self.table_top_z = t.top_height_m
        self._world_key = self._reuse_key() if self.reuse_worlds and not gui else None
        world = _WORLDS.pop(self._world_key, None) if self._world_key is not None else None
        if world is not None and p.isConnected(world[0]):
            self.client, self.plane, self.table, self.arm, self._world_state = world
            self.arm.reset()
        else:
            self.client = p.connect(p.GUI if gui else p.DIRECT)
            c = self.client
            p.resetSimulation(physicsClientId=c)
            p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
            p.setGravity(0, 0, -ph.gravity_mps2, physicsClientId=c)
            p.setTimeStep(self.dt, physicsClientId=c)
            p.setPhysicsEngineParameter(
                numSolverIterations=ph.solver_iterations, deterministicOverlappingPairs=1, physicsClientId=c
            )
            self.plane = p.loadURDF("plane.urdf", physicsClientId=c)
            self.table = p.loadURDF(scene.resolve(t.urdf), t.position_m, useFixedBase=True, physicsClientId=c)
            self._check_table()
            self.arm = Panda(c, r.base_position_m, tuple(quat_from_yaw(r.base_yaw_rad)), r.finger_friction)
            self._world_state = p.saveState(physicsClientId=c) if self._world_key is not None else None
        c = self.client
        self.robot = self.arm.body
        self.objects: dict[str, PlantObject] = {}
        self._place_objects()
        self.sim_time = 0.0
        self.steps = 0
        self.wrist = WristSensor(self.arm, noise_n=r.wrist_force_noise_n, rng=sensor_rng)
        #: Called after every physics step with the plant; the safety monitor is the first.
        self.step_hooks: list[Callable[["Plant"], None]] = []
        #: The safety monitor, once one is attached (see bt_manip.safety.monitor).
        self.safety = None
        #: Bodies that belong to people (hands, arms, torsos). Speed & separation monitoring
        #: measures the distance from these to the robot and what it carries.
        self.human_body_ids: list[int] = []
        from .human import add_humans

        #: People moving in the scene (their bodies are in human_body_ids).
        self.humans = add_humans(self)
        from .obstacles import add_obstacles

        #: Unmodelled obstacles, body id -> name (no object, no camera label).
        self.obstacles = add_obstacles(self)
        labels = {o.body: (o.name, o.category) for o in self.objects.values() if o.spec.perceived}
        labels[self.table] = ("table", "table")
        labels[self.robot] = ("robot", "robot")
        for h in self.humans:
            labels.update({b: (h.spec.name, "person") for b in h.bodies})
        self.partner = None
        if self.spec.handover_partner is not None:
            from .handover_partner import HandoverPartner

            self.partner = HandoverPartner(self, self.spec.handover_partner, partner_rng)
            self.human_body_ids.append(self.partner.body)
            labels[self.partner.body] = ("hand", "person")
            self.step_hooks.append(self.partner)
        self.camera = Camera(c, self.spec.camera, camera_rng, labels)
        #: The latest camera frame (RGB, depth, segmentation), or None before the first capture.
        self.last_frame: Frame | None = None
        #: Called with every new frame (for recordings).
        self.frame_hooks: list[Callable[[Frame], None]] = []
        #: How the objects came to rest before the first frame (see :meth:`settle_until_still`).
        self.settle_report = self.settle_until_still()
        self.wrist.set_tare()
        for o in self.objects.values():
            pos, orn = self.true_pose(o.name)
            o.initial_pos, o.initial_orn = pos, orn

    # -- building --------------------------------------------------------------------------
    def _check_table(self) -> None:
        """The scene's table top (height, extent) must be the URDF's: objects are placed and
        perceived against the declared top, so a table URDF of another size would drop them to the
        floor or bury them in it. A TaskError (exit 2) at ``table.top_height_m`` or ``table.size_m``
        otherwise."""
        c, t = self.client, self.spec.table
        links = range(-1, p.getNumJoints(self.table, physicsClientId=c))
        boxes = [p.getAABB(self.table, j, physicsClientId=c) for j in links]
        margin = 0.001  # pybullet pads each AABB by its collision margin
        top = max(b[1][2] for b in boxes) - margin
        x0, y0 = (min(b[0][k] for b in boxes) + margin for k in (0, 1))
        x1, y1 = (max(b[1][k] for b in boxes) - margin for k in (0, 1))
        hx, hy = t.size_m[0] / 2, t.size_m[1] / 2
        cx, cy = t.position_m[0], t.position_m[1]
        wrong, field = [], None
        if abs(top - t.top_height_m) > 0.005:
            wrong.append(f"its top is at z {top:.3f} m, the scene's top_height_m is {t.top_height_m}")
            field = "top_height_m"
        if x0 > cx - hx + 0.01 or x1 < cx + hx - 0.01 or y0 > cy - hy + 0.01 or y1 < cy + hy - 0.01:
            wrong.append(f"its top spans x [{x0:.3f}, {x1:.3f}], y [{y0:.3f}, {y1:.3f}] m, smaller than the scene's "
                         f"size_m {list(t.size_m)} around position_m ({cx}, {cy})")
            field = field or "size_m"
        if wrong:
            p.disconnect(c)  # before the arm exists: close() would need it
            raise TaskError.at(self.scene.doc.pos(("table", field)), f"table.{field}",
                               f"the table URDF {t.urdf} does not match the table block: {'; '.join(wrong)}; set "
                               f"top_height_m and size_m to the URDF's")

    def _sample(self, v) -> float:
        if isinstance(v, tuple):
            return float(self.rng.uniform(v[0], v[1]))
        return float(v)

    #: Whole layouts drawn before a scene is declared too crowded for a seed: an object with no room
    #: left (200 draws of its region) starts the layout again, from the first object, with the same
    #: generator (so a seed whose first layout fits is laid out as it always was).
    LAYOUT_ATTEMPTS = 20

    def _place_objects(self) -> None:
        for _layout in range(self.LAYOUT_ATTEMPTS):
            stuck = self._place_once()
            if stuck is None:
                return
            for obj in self.objects.values():
                p.removeBody(obj.body, physicsClientId=self.client)
            self.objects.clear()
        i, o, rad = stuck
        self.close()
        sep = self.spec.min_separation_m
        others = ", ".join(f"'{q.name}'" for q in self.spec.objects if q is not o)
        raise TaskError.at(
            self.scene.doc.pos(("objects", i, "region")), f"objects[{i}].region",
            f"seed {self.seed}: no place for object '{o.name}' (footprint radius {rad:.3f} m) in its region, "
            f"{sep} m clear of the others ({others}), in {self.LAYOUT_ATTEMPTS} layouts of the scene; make the "
            f"region larger or min_separation_m smaller")

    def _place_once(self):
        """One layout of the objects; None, or (index, object, footprint radius) of the first one
        that found no room (the bodies created so far are left for the caller to remove)."""
        placed: list[tuple[float, float, float]] = []
        sep = self.spec.min_separation_m
        c = self.client
        # Objects at a fixed position are kept clear by every sampled one, also by those listed
        # before them (the scene check makes sure the fixed ones do not overlap each other).
        fixed = [(i, o.position_m[0], o.position_m[1], o.footprint_radius_m())
                 for i, o in enumerate(self.spec.objects) if o.position_m is not None]
        for i, o in enumerate(self.spec.objects):
            rad = o.footprint_radius_m()
            urdf, scale = self._choose_urdf(o) if isinstance(o, UrdfObject) else (None, None)
            path = self._choose_mesh(o) if isinstance(o, MeshObject) else None
            later_fixed = [(fx, fy, fr) for j, fx, fy, fr in fixed if j > i]
            for _attempt in range(200):
                if o.position_m is not None:
                    x, y = o.position_m
                    break
                x = float(self.rng.uniform(*o.region.x_m))
                y = float(self.rng.uniform(*o.region.y_m))
                if all(math.hypot(x - px, y - py) >= rad + pr + sep for px, py, pr in placed + later_fixed):
                    break
            else:
                return i, o, rad
            placed.append((x, y, rad))
            yaw = self._sample(o.yaw_rad)
            friction = self._sample(o.friction)
            orn = quat_from_yaw(yaw)
            z0 = self.table_top_z
            if isinstance(o, CylinderObject):
                mass = self._sample(o.mass_kg)
                col = p.createCollisionShape(p.GEOM_CYLINDER, radius=o.radius_m, height=o.height_m, physicsClientId=c)
                vis = p.createVisualShape(p.GEOM_CYLINDER, radius=o.radius_m, length=o.height_m,
                                          rgbaColor=o.color_rgba, physicsClientId=c)
                if o.orientation == "lying":  # the axis (local z) turned onto the yaw direction
                    orn = np.array(p.getQuaternionFromEuler([0.0, math.pi / 2, yaw]))
                    zc = z0 + o.radius_m
                else:
                    zc = z0 + o.height_m / 2
                body = p.createMultiBody(mass, col, vis, [x, y, zc], orn, physicsClientId=c)
                if o.orientation == "lying":  # as a ball's: without it, it rolls off the table on its own
                    p.changeDynamics(body, -1, rollingFriction=0.001, physicsClientId=c)
            elif isinstance(o, BoxObject):
                mass = self._sample(o.mass_kg)
                half = [s / 2 for s in o.size_m]
                col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
                vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=o.color_rgba, physicsClientId=c)
                body = p.createMultiBody(mass, col, vis, [x, y, z0 + half[2]], orn, physicsClientId=c)
            elif isinstance(o, SphereObject):
                mass = self._sample(o.mass_kg)
                col = p.createCollisionShape(p.GEOM_SPHERE, radius=o.radius_m, physicsClientId=c)
                vis = p.createVisualShape(p.GEOM_SPHERE, radius=o.radius_m, rgbaColor=o.color_rgba, physicsClientId=c)
                body = p.createMultiBody(mass, col, vis, [x, y, z0 + o.radius_m], orn, physicsClientId=c)
                p.changeDynamics(body, -1, rollingFriction=o.rolling_friction, spinningFriction=o.rolling_friction,
                                 physicsClientId=c)
            elif isinstance(o, MeshObject):
                mass = self._sample(o.mass_kg)
                scale = list(o.scale) if isinstance(o.scale, tuple) else [o.scale] * 3
                orn = self._rpy(o, yaw)
                body = self._mesh_body(path, scale, mass, o.color_rgba, [x, y, z0 + 0.5], [0, 0, 0, 1])
                if o.fit_width_m is not None:  # measured unturned: a turned hull's AABB is loose
                    lo, hi = p.getAABB(body, -1, physicsClientId=c)
                    w = min(hi[0] - lo[0], hi[1] - lo[1]) - 0.002
                    if w > o.fit_width_m:
                        p.removeBody(body, physicsClientId=c)
                        scale = [s * o.fit_width_m / w for s in scale]
                        body = self._mesh_body(path, scale, mass, o.color_rgba, [x, y, z0 + 0.5], [0, 0, 0, 1])
                p.resetBasePositionAndOrientation(body, [x, y, z0 + 0.5], orn, physicsClientId=c)
                self._rest_on_table(body, always=True)
            elif isinstance(o, UrdfObject):
                orn = self._rpy(o, yaw)
                body = p.loadURDF(urdf, [x, y, z0 + o.z_offset_m], orn,
                                  useFixedBase=o.fixed, globalScaling=scale, physicsClientId=c)
                if not o.fixed:
                    self._rest_on_table(body, always=False)
                if o.mass_kg is not None:
                    p.changeDynamics(body, -1, mass=self._sample(o.mass_kg), physicsClientId=c)
                mass = p.getDynamicsInfo(body, -1, physicsClientId=c)[0]
            else:  # pragma: no cover - the scene model admits no other shape
                raise TypeError(type(o))
            p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=c)
            self.objects[o.name] = PlantObject(o.name, body, o, mass, friction, np.zeros(3), np.zeros(4), o.kind)
        return None

    def _choose_urdf(self, o: UrdfObject) -> tuple[str, float]:
        """(file, scale) of a URDF object: a glob draws one file with the episode's generator;
        ``fit_width_m`` scales it so the narrower side of its footprint's box (as loaded) is at most
        that."""
        from .scene import is_glob

        if is_glob(o.urdf):
            files = self.scene.resolve_glob(o.urdf)
            path = files[int(self.rng.integers(len(files)))]
        else:
            path = self.scene.resolve(o.urdf)
        scale = o.scale
        if o.fit_width_m is not None:
            c = self.client
            probe = p.loadURDF(path, [0, 0, -5.0], globalScaling=scale, physicsClientId=c)
            boxes = [p.getAABB(probe, j, physicsClientId=c) for j in range(-1, p.getNumJoints(probe, physicsClientId=c))]
            p.removeBody(probe, physicsClientId=c)
            w = min(max(b[1][k] for b in boxes) - min(b[0][k] for b in boxes) for k in (0, 1)) - 0.002
            if w > o.fit_width_m:
                scale *= o.fit_width_m / w
        return path, scale

    def _choose_mesh(self, o: MeshObject) -> str:
        """The mesh file of a mesh object: a glob draws one with the episode's generator."""
        from .scene import is_glob

        if is_glob(o.mesh):
            files = self.scene.resolve_glob(o.mesh)
            return files[int(self.rng.integers(len(files)))]
        path = self.scene.resolve(o.mesh)
        return path if path.startswith("/") else str(pybullet_data.getDataPath() + "/" + path)

    def _mesh_body(self, path: str, scale, mass: float, rgba, pos, orn) -> int:
        c = self.client
        col = p.createCollisionShape(p.GEOM_MESH, fileName=path, meshScale=scale, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_MESH, fileName=path, meshScale=scale, rgbaColor=rgba, physicsClientId=c)
        return p.createMultiBody(mass, col, vis, pos, orn, physicsClientId=c)

    def _rpy(self, o, yaw: float) -> np.ndarray:
        """Orientation of an object turned by its roll, then pitch (world x, y), then yaw."""
        roll, pitch = self._sample(o.roll_rad), self._sample(o.pitch_rad)
        if roll == 0.0 and pitch == 0.0:
            return quat_from_yaw(yaw)
        return np.array(p.getQuaternionFromEuler([roll, pitch, yaw]))

    #: Gap (m) left under an object put down by :meth:`_rest_on_table`.
    DROP_GAP_M = 0.001

    def _rest_on_table(self, body: int, always: bool) -> None:
        """Move ``body`` vertically so its lowest point is just above the table top: always (a mesh,
        whose origin may be anywhere), or only when it starts inside the table (a turned URDF)."""
        c = self.client
        links = range(-1, p.getNumJoints(body, physicsClientId=c))
        low = min(p.getAABB(body, j, physicsClientId=c)[0][2] for j in links) + 0.001  # AABB margin
        target = self.table_top_z + self.DROP_GAP_M
        if always or low < self.table_top_z - 0.001:
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
            p.resetBasePositionAndOrientation(body, [pos[0], pos[1], pos[2] + target - low], orn, physicsClientId=c)

    # -- stepping --------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.arm.control(self.dt)
            p.stepSimulation(physicsClientId=self.client)
            self.sim_time += self.dt
            self.steps += 1
            self.wrist.update()
            for hook in self.step_hooks:
                hook(self)

    #: Settling before the first frame: at least MIN, then until every free object has moved slower
    #: than STILL_MPS and STILL_RAD_S for STILL_FOR_S, at most MAX seconds.
    SETTLE_MIN_S = 0.3
    SETTLE_MAX_S = 4.0
    STILL_MPS = 0.005
    STILL_RAD_S = 0.05
    STILL_FOR_S = 0.1

    def moving_objects(self) -> list[tuple[str, float, float]]:
        """(name, speed m/s, turn rate rad/s) of the objects not at rest now."""
        out = []
        for o in self.objects.values():
            v, w = p.getBaseVelocity(o.body, physicsClientId=self.client)
            sv, sw = float(np.linalg.norm(v)), float(np.linalg.norm(w))
            if sv > self.STILL_MPS or sw > self.STILL_RAD_S:
                out.append((o.name, sv, sw))
        return out

    def settle_until_still(self) -> dict:
        """Step (no hooks) until every object is still, within SETTLE_MIN_S..SETTLE_MAX_S.

        Returns ``{'still': bool, 'settle_s': float, 'moving': [(name, m/s, rad/s), ...]}``; an
        object that never comes to rest (rolling, rocking) is named in ``moving`` and the episode
        goes on with it as it is.
        """
        self.settle(self.SETTLE_MIN_S)
        t, still_for = self.SETTLE_MIN_S, 0.0
        chunk = 0.05
        while True:
            moving = self.moving_objects()
            still_for = still_for + chunk if not moving else 0.0
            if (not moving and t <= self.SETTLE_MIN_S) or still_for >= self.STILL_FOR_S or t >= self.SETTLE_MAX_S - 1e-9:
                break
            self.settle(chunk)
            t += chunk
        return {"still": not moving, "settle_s": round(t, 3),
                "moving": [(n, round(v, 4), round(w, 4)) for n, v, w in moving]}

    def settle(self, seconds: float) -> None:
        """Step without hooks (scene start-up), so objects come to rest."""
        for _ in range(int(round(seconds / self.dt))):
            self.arm.control(self.dt)
            p.stepSimulation(physicsClientId=self.client)
            self.wrist.update()

    # -- camera ----------------------------------------------------------------------------
    def capture(self) -> Frame:
        """Render one RGB-D frame now; it becomes :attr:`last_frame` and goes to the frame hooks."""
        frame = self.camera.capture(self.sim_time)
        self.last_frame = frame
        for hook in self.frame_hooks:
            hook(frame)
        return frame

    # -- ground truth (criteria and logs only) -----------------------------------------------
    def true_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        pos, orn = p.getBasePositionAndOrientation(self.objects[name].body, physicsClientId=self.client)
        return np.array(pos), np.array(orn)

    def body_name(self, body: int) -> str:
        for o in self.objects.values():
            if o.body == body:
                return o.name
        if body == self.robot:
            return "robot"
        if body == self.table:
            return "table"
        if body == self.plane:
            return "floor"
        if body in getattr(self, "obstacles", {}):
            return self.obstacles[body]
        return f"body{body}"

    # -- contact sensing (what a real gripper feels through its fingers) ----------------------
    def finger_contacts(self) -> tuple[set[int], set[int]]:
        """Bodies touching the left and the right finger."""
        out = []
        for link in FINGER_JOINTS:
            pts = p.getContactPoints(bodyA=self.robot, linkIndexA=link, physicsClientId=self.client)
            out.append({pt[2] for pt in pts if pt[2] != self.robot})
        return out[0], out[1]

    def grasped_body(self, robot_contacts=None) -> int | None:
        """A body squeezed between both fingers, if any.

        Both fingers must touch it with contact normals along the closing axis, opposed: open
        fingertips that both land on top of a bar are touching it, not holding it.
        ``robot_contacts``: ``getContactPoints(bodyA=robot)`` of this step, if the caller has it
        (the fingers' contacts are then taken from it, in the order pybullet's link filter gives).
        """
        c = self.client
        if robot_contacts is not None:
            pts = [[pt for pt in robot_contacts if pt[3] == link] for link in FINGER_JOINTS]
        else:
            pts = [p.getContactPoints(bodyA=self.robot, linkIndexA=link, physicsClientId=c) for link in FINGER_JOINTS]
        if not (pts[0] and pts[1]):
            return None  # (runs at every physics step; mostly no finger touches anything)
        y = quat_to_matrix(p.getLinkState(self.robot, HAND_LINK, physicsClientId=c)[5])[:, 1]
        sides = [_normals_along(link_pts, y, self.robot) for link_pts in pts]
        both = _squeezed(sides)
        if both is None and (touched := set(sides[0]) & set(sides[1])):
            # Bullet keeps the normal of a contact point that persists as it was when the point was
            # made: a hand that turns a firmly held object (rubbery, high friction: nothing slides)
            # leaves the normals behind in the world, and past ~60 deg of turn they no longer lie
            # along the closing axis (measured: a friction-3 cup "left the fingers" while handover
            # turned it, 0.1 mm from where it sat in the hand). Before saying no, ask afresh.
            fresh = [[pt for b in sorted(touched) for pt in p.getClosestPoints(
                self.robot, b, CONTACT_MARGIN_M, linkIndexA=link, physicsClientId=c)] for link in FINGER_JOINTS]
            both = _squeezed([_normals_along(link_pts, y, self.robot) for link_pts in fresh])
        return both

    def grip_force_n(self) -> float:
        """Squeezing force: the finger motors' force when both fingers touch the same body."""
        if self.grasped_body() is None:
            return 0.0
        f = self.arm.finger_forces()
        return float(max(0.0, min(f)))

    def _reuse_key(self) -> tuple | None:
        """What a reused world must match: physics, floor, table and arm; None for a scene whose
        people or handover partner leave constraints and collision filters behind."""
        s = self.spec
        if s.humans or s.handover_partner is not None:
            return None
        ph, t, r = s.physics, s.table, s.robot
        return (ph.time_step_s, ph.gravity_mps2, ph.solver_iterations, str(self.scene.resolve(t.urdf)),
                tuple(t.position_m), tuple(r.base_position_m), r.base_yaw_rad, r.finger_friction)

    def close(self) -> None:
        if getattr(self, "_closed", False):
            return
        self._closed = True
        c = self.client
        if self._world_key is not None and p.isConnected(c) and self._world_state is not None:
            # Keep the world: every body but the floor, the table and the arm goes, the last made
            # first (pybullet then hands the next plant the same body ids a new world would), and
            # the arm's state as it was built comes back.
            static = {self.plane, self.table, self.robot}
            ids = sorted((p.getBodyUniqueId(i, physicsClientId=c) for i in range(p.getNumBodies(physicsClientId=c))),
                         reverse=True)
            for body in ids:
                if body not in static:
                    p.removeBody(body, physicsClientId=c)
            p.restoreState(stateId=self._world_state, physicsClientId=c)
            old = _WORLDS.pop(self._world_key, None)
            if old is not None:
                Plant._discard(old)
            _WORLDS[self._world_key] = (c, self.plane, self.table, self.arm, self._world_state)
            return
        self.arm.close()
        if p.isConnected(c):
            p.disconnect(c)

    @staticmethod
    def _discard(world: tuple) -> None:
        client, _, _, arm, _ = world
        arm.close()
        if p.isConnected(client):
            p.disconnect(client)

    @staticmethod
    def drop_worlds() -> None:
        """Close every world kept for reuse."""
        while _WORLDS:
            Plant._discard(_WORLDS.popitem()[1])

    def __enter__(self) -> "Plant":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
