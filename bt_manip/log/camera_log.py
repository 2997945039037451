"""The camera's images in the recording, each time a skill renders a frame.

The recorder registers :meth:`CameraLogger.on_frame` in ``plant.frame_hooks``; the plant calls it
with every :class:`~bt_manip.plant.camera.Frame` it renders (``detect_object`` renders on demand).
Each frame is logged at the tick during which it was taken and at its own sim time:

* ``world/camera``: the camera pose (``Transform3D``) and its pinhole (``K``, resolution, OpenCV
  axes), so the 3D view shows the frustum and the back-projected depth;
* ``world/camera/rgb`` (JPEG), ``world/camera/depth`` (millimetres as uint16; 0 where nothing
  was hit),
  ``world/camera/segmentation`` (class 0 background, class ``i + 1`` instance ``i``, labelled with
  the object's name and category through an annotation context).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

#: The colour image is stored as JPEG (about 20 kB instead of 230 kB at 320 x 240).
JPEG_QUALITY = 90


class CameraLogger:
    def __init__(self, rec: rr.RecordingStream, plant):
        self.rec = rec
        self.plant = plant
        self.frames = 0
        #: The tick being executed (set by the recorder), for frames rendered inside a tick.
        self.tick = 1
        self._labels: dict | None = None

    @property
    def available(self) -> bool:
        return getattr(self.plant, "camera", None) is not None and hasattr(self.plant, "frame_hooks")

    def attach(self) -> None:
        if self.available:
            self.plant.frame_hooks.append(self.on_frame)

    def detach(self) -> None:
        hooks = getattr(self.plant, "frame_hooks", None)
        if hooks is not None and self.on_frame in hooks:
            hooks.remove(self.on_frame)

    def on_frame(self, frame) -> None:
        rec = self.rec
        rec.set_time("tick", sequence=self.tick)
        rec.set_time("sim_time", duration=float(getattr(frame, "sim_time_s", self.plant.sim_time)))
        self.frames += 1
        h, w = frame.depth_m.shape
        T = np.asarray(frame.world_from_camera, dtype=float)
        rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]),
                rr.Pinhole(image_from_camera=np.asarray(frame.K, dtype=float), resolution=[w, h],
                           camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.15))
        rgb = rr.Image(np.ascontiguousarray(frame.rgb[:, :, :3], dtype=np.uint8))
        rec.log("world/camera/rgb", rgb.compress(jpeg_quality=JPEG_QUALITY))
        depth = np.nan_to_num(np.asarray(frame.depth_m, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
        depth_mm = np.clip(np.round(depth * 1000.0), 0, 65535).astype(np.uint16)
        rec.log("world/camera/depth", rr.DepthImage(depth_mm, meter=1000.0))
        seg = np.asarray(frame.segmentation)
        labels = dict(getattr(frame, "labels", {}) or {})
        for inst in np.unique(seg).tolist():  # instances are body ids: name the unlabelled ones
            if inst >= 0 and inst not in labels:
                labels[inst] = (self.plant.body_name(inst), "scene")
        if labels != self._labels:
            infos = [rr.AnnotationInfo(id=0, label="background", color=(0, 0, 0))]
            for inst, (name, category) in sorted(labels.items()):
                infos.append(rr.AnnotationInfo(id=int(inst) + 1, label=f"{name} ({category})"))
            rec.log("world/camera/segmentation", rr.AnnotationContext(infos), static=True)
            self._labels = labels
        rec.log("world/camera/segmentation", rr.SegmentationImage(np.where(seg < 0, 0, seg + 1).astype(np.uint16)))
