"""The camera's images in the recording, whenever a skill rendered a new frame.

The plant's camera (``plant.camera``) keeps its latest frame in ``last_frame``; a frame has ``rgb``
(H x W x 3 or 4, uint8), ``depth_m`` (H x W, metres), ``segmentation`` (H x W, body ids, -1 for
nothing) and optionally the camera pose and intrinsics. Each new frame object is logged once, at
the tick it appeared: ``camera/rgb``, ``camera/depth``, ``camera/segmentation`` (with the body
names as annotation classes) and, when the pose is known, the camera frustum ``world/camera``.
"""

from __future__ import annotations

import numpy as np
import rerun as rr


def _first(obj, *names):
    for n in names:
        v = getattr(obj, n, None)
        if v is not None:
            return v
    return None


class CameraLogger:
    def __init__(self, rec: rr.RecordingStream, plant):
        self.rec = rec
        self.plant = plant
        self.last = None
        self.frames = 0
        self.annotated = False

    @property
    def available(self) -> bool:
        return getattr(self.plant, "camera", None) is not None

    def tick(self) -> None:
        cam = getattr(self.plant, "camera", None)
        if cam is None:
            return
        frame = _first(cam, "last_frame", "frame")
        if frame is None or frame is self.last:
            return
        self.last = frame
        self.frames += 1
        self.log_frame(frame)

    def log_frame(self, frame) -> None:
        rec = self.rec
        rgb = _first(frame, "rgb", "color")
        depth = _first(frame, "depth_m", "depth")
        seg = _first(frame, "segmentation", "seg")
        if rgb is not None:
            a = np.asarray(rgb)
            if a.ndim == 3 and a.shape[2] == 4:
                a = a[:, :, :3]
            rec.log("camera/rgb", rr.Image(np.ascontiguousarray(a, dtype=np.uint8)))
        if depth is not None:
            rec.log("camera/depth", rr.DepthImage(np.asarray(depth, dtype=np.float32), meter=1.0))
        if seg is not None:
            s = np.asarray(seg)
            ids = np.where(s < 0, 0, (s & 0xFFFFFF) + 1).astype(np.uint16)
            if not self.annotated:
                self._annotate()
            rec.log("camera/segmentation", rr.SegmentationImage(ids))
        pose = _first(frame, "pose", "camera_pose")
        if pose is not None:
            try:
                pos, orn = pose
                rec.log("world/camera", rr.Transform3D(translation=pos, quaternion=orn))
            except (TypeError, ValueError):
                pass

    def _annotate(self) -> None:
        """Segmentation class k+1 is body k (0 is nothing), labelled with the body's name."""
        import pybullet as p

        plant = self.plant
        infos = [rr.AnnotationInfo(id=0, label="nothing", color=(0, 0, 0))]
        for i in range(p.getNumBodies(physicsClientId=plant.client)):
            uid = p.getBodyUniqueId(i, physicsClientId=plant.client)
            infos.append(rr.AnnotationInfo(id=uid + 1, label=plant.body_name(uid)))
        self.rec.log("camera/segmentation", rr.AnnotationContext(infos), static=True)
        self.annotated = True
