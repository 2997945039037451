"""A simulated RGB-D camera: pybullet's tiny renderer (headless), rendered only when asked.

A :class:`Frame` holds what a real RGB-D camera with an instance-segmentation network gives: a colour
image, a metric depth image (range along the optical axis, with noise), an instance mask and the
label of each instance (object name and category), the intrinsics and the camera pose. It holds no
object pose: poses come from fitting the points (``bt_manip.perception``).

Conventions: intrinsics ``K`` and ``world_from_camera`` use the OpenCV camera frame (x right, y
down, z forward); pixel (u, v) is column u, row v from the top-left, its centre at (u + 0.5, v + 0.5).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from .scene import CameraSpec


@dataclass
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth_m: np.ndarray  # (H, W) float32, range along the optical axis; nan where nothing was hit
    segmentation: np.ndarray  # (H, W) int32 instance ids, -1 for background
    labels: dict[int, tuple[str, str]]  # instance id -> (name, category)
    K: np.ndarray  # (3, 3)
    world_from_camera: np.ndarray  # (4, 4), OpenCV camera frame
    sim_time_s: float
    render_ms: float = 0.0
    meta: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth_m.shape

    def instances(self, category: str | None = None) -> list[int]:
        """Instance ids seen in this frame (optionally of one category), by label order."""
        seen = set(np.unique(self.segmentation).tolist())
        return [i for i, (_, cat) in self.labels.items() if i in seen and (category is None or cat == category)]

    def instance_of(self, name: str) -> int | None:
        for i, (n, _) in self.labels.items():
            if n == name:
                return i
        return None


def gl_projection(fx: float, fy: float, cx: float, cy: float, w: int, h: int, near: float, far: float) -> list[float]:
    """OpenGL projection matrix (column-major, 16 floats) equivalent to the pinhole K."""
    m = np.array([
        [2 * fx / w, 0.0, 1 - 2 * cx / w, 0.0],
        [0.0, 2 * fy / h, 2 * cy / h - 1, 0.0],
        [0.0, 0.0, -(far + near) / (far - near), -2 * far * near / (far - near)],
        [0.0, 0.0, -1.0, 0.0],
    ])
    return m.T.reshape(-1).tolist()


class Camera:
    """The scene's camera. :meth:`capture` renders one frame (about 47 ms at 320x240)."""

    def __init__(self, client: int, spec: CameraSpec, rng: np.random.Generator,
                 labels: dict[int, tuple[str, str]]):
        self.client = client
        self.spec = spec
        self.rng = rng
        self.labels = labels
        self.w, self.h = spec.width_px, spec.height_px
        fx, fy, cx, cy = spec.intrinsics_px()
        self.K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
        self.view = p.computeViewMatrix(list(spec.position_m), list(spec.target_m), list(spec.up))
        self.proj = gl_projection(fx, fy, cx, cy, self.w, self.h, spec.near_m, spec.far_m)
        view = np.array(self.view).reshape(4, 4).T  # world -> OpenGL eye
        gl_to_cv = np.diag([1.0, -1.0, -1.0, 1.0])
        self.world_from_camera = np.linalg.inv(view) @ gl_to_cv
        self.frames_rendered = 0

    def capture(self, sim_time_s: float) -> Frame:
        import time

        t0 = time.perf_counter()  # render cost, for logs only; never used for control
        _, _, rgba, depth_buf, seg = p.getCameraImage(
            self.w, self.h, self.view, self.proj, renderer=p.ER_TINY_RENDERER,
            physicsClientId=self.client,
        )
        render_ms = (time.perf_counter() - t0) * 1000.0
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.h, self.w, 4)[:, :, :3].copy()
        d = np.asarray(depth_buf, dtype=np.float64).reshape(self.h, self.w)
        n, f = self.spec.near_m, self.spec.far_m
        z = f * n / (f - (f - n) * d)
        z[d >= 1.0 - 1e-7] = np.nan
        if self.spec.depth_noise_std_m > 0:
            z = z + self.rng.normal(0.0, 1.0, z.shape) * self.spec.depth_noise_std_m * z * z
        segm = np.asarray(seg, dtype=np.int64).reshape(self.h, self.w)
        segm = np.where(segm < 0, -1, segm & ((1 << 24) - 1)).astype(np.int32)
        self.frames_rendered += 1
        return Frame(rgb, z.astype(np.float32), segm, dict(self.labels), self.K.copy(),
                     self.world_from_camera.copy(), float(sim_time_s), render_ms)
