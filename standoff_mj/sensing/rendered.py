"""The gimbal camera that really looks: each frame is rendered off-screen, then searched.

:class:`RenderedCamera` is a :class:`standoff_mj.sensing.camera.Camera` (same gimbal pointing,
mount offset, latency buffer, ``gimbal`` log column) whose detector is not the pinhole model
of the truth but a car finder run on the RGB frame that MuJoCo renders (``camera.finder``:
:class:`standoff_mj.sensing.detector.BlobDetector`, the target's colours, or
:class:`standoff_mj.sensing.learned.LearnedDetector`, cars of any paint), rendered with
EGL as the videos are, from the gimbal pose at the camera's rate and at
``camera.render_width x render_height``. The view is rendered from a private ``MjData`` of a
private copy of the model, filled from the world's state (vehicle, target, distractors) and
posed like the onboard view of the videos (``cam_xpos``/``cam_xmat`` overwritten after
kinematics), so rendering never changes the physics.

The frame's pixels are mapped to the model camera's intrinsics (``cam_fovy``,
``cam_resolution``: the EKF's pixels) through the focal lengths, so any render resolution
serves the same estimator. What a real sensor does to the frame (noise, blur, gains, JPEG:
``[camera.image]``, :mod:`standoff_mj.sensing.image_model`) is applied between the render
and the detector; by default none is, and the noise is then the detector's own (pixel
quantisation, blob shape, partial occlusion). ``is_outlier`` (a truth flag for logs and tests, never
read by the estimator) is set when the reported box is farther than one box size from the
true target's projection.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from typing import Any

import numpy as np

from standoff_mj.frames import Vec3, quat_to_mat
from standoff_mj.sensing.camera import (
    Camera,
    CameraIntrinsics,
    CameraParams,
    back_project_to_plane,
)
from standoff_mj.sensing.detector import BlobDetector, BlobParams, CarModel
from standoff_mj.sensing.image_model import ImageModel, camera_rate_c
from standoff_mj.signals import Detection, VehicleState

__all__ = ["RenderedCamera", "FrameRenderer"]


class FrameRenderer:
    """Renders the gimbal camera of a world from a pose, read-only on the world.

    model, data: the world (never written). width, height: render size [px]. camera: the
    model camera whose fovy is used. near_m: near clip [m] (hides the vehicle's own arms and
    rotors, as the onboard video view does). offsamples: multisampling samples per pixel
    (anti-aliasing; 0: none, 4 is MuJoCo's default, about 2x the render time on llvmpipe).
    """

    def __init__(
        self, model: Any, data: Any, width: int, height: int, camera: str = "gimbal",
        near_m: float = 1.0, offsamples: int = 0,
    ) -> None:  # fmt: skip
        from standoff_mj.offscreen.backend import check_backend, import_mujoco
        from standoff_mj.offscreen.gl import GLResources

        mj = import_mujoco()
        check_backend()  # RenderBackendError with the backend's message if none works
        self._mj = mj
        self._src = data
        self.model = m = copy.copy(model)  # offscreen size, near clip: ours, not the world's
        m.vis.quality.offsamples = int(offsamples)  # read when the GL context is made
        m.vis.map.znear = near_m / float(m.stat.extent)
        self.data = mj.MjData(m)
        self.width, self.height = int(width), int(height)
        self.cam_id = int(m.camera(camera).id)
        self.gl = GLResources(mj, m, fast=True)
        self._renderer = self.gl.renderer(self.width, self.height)
        self._windows: dict[int, Any] = {}  # side [px] -> its renderer
        self._seg = None
        # The render's focal length [px] (square pixels, as MuJoCo's fovy gives them).
        self._f_px = 0.5 * self.height / math.tan(math.radians(float(m.cam_fovy[self.cam_id])) / 2)

    def _pose(self, cam_pos_w: Vec3, R_wc) -> None:
        src, d = self._src, self.data
        d.qpos[:] = src.qpos
        d.mocap_pos[:] = src.mocap_pos
        d.mocap_quat[:] = src.mocap_quat
        self._mj.mj_kinematics(self.model, d)
        self._mj.mj_camlight(self.model, d)  # the lights' poses (a fresh MjData has none)
        # The gimbal is stabilised: its pose is the sensor's, not the body's (as viz does).
        d.cam_xpos[self.cam_id] = cam_pos_w
        d.cam_xmat[self.cam_id] = np.asarray(R_wc, float).ravel()

    def render(self, cam_pos_w: Vec3, R_wc, out: np.ndarray | None = None) -> np.ndarray:
        """(height, width, 3) uint8 RGB frame from ``cam_pos_w`` [m, world] with ``R_wc``."""
        self._pose(cam_pos_w, R_wc)
        r = self._renderer
        r.update_scene(self.data, camera=self.cam_id)
        return r.render(out=out)

    def render_window(
        self, cam_pos_w: Vec3, R_wc, u0: int, v0: int, side: int, out: np.ndarray | None = None
    ) -> np.ndarray:
        """(side, side, 3) uint8 RGB: the pixels [v0, v0 + side) x [u0, u0 + side) of
        :meth:`render`'s frame, rendered alone (the same frustum cut to the window, by a
        sensor size and principal point in pixels). Equal to the crop of the whole frame
        but for the rasteriser's rounding of edges (0.1-1 % of the pixels differ, by a few
        DN; tests/test_rendered_window.py)."""
        r = self._windows.get(side)
        if r is None:
            r = self._windows[side] = self.gl.renderer(side, side)
        m, c = self.model, self.cam_id
        f = self._f_px
        m.cam_sensorsize[c] = (side, side)
        # The principal point's offset from the window's centre [px], u right, v down.
        m.cam_intrinsic[c] = (f, f, u0 + 0.5 * side - 0.5 * self.width,
                              v0 + 0.5 * side - 0.5 * self.height)  # fmt: skip
        try:
            self._pose(cam_pos_w, R_wc)
            r.update_scene(self.data, camera=c)
            return r.render(out=out)
        finally:
            m.cam_sensorsize[c] = (0.0, 0.0)  # back to the fovy: the whole frame

    def segmentation(self, cam_pos_w: Vec3, R_wc) -> np.ndarray:
        """(height, width, 2) int32 (object id, object type): the tests' oracle only."""
        self._pose(cam_pos_w, R_wc)
        r = self._renderer
        r.enable_segmentation_rendering()
        try:
            r.update_scene(self.data, camera=self.cam_id)
            return r.render()
        finally:
            r.disable_segmentation_rendering()

    def close(self) -> None:
        """Free the GL context."""
        self.gl.close()


class RenderedCamera(Camera):
    """A :class:`Camera` whose detections come from rendered frames (the Sensor contract).

    intrinsics: the model camera's (the EKF's pixels); params: ``[camera]`` (rate, latency,
    gimbal limits, max range, min box, render size, ``image``: the image model; the model
    detector's noise/miss/outlier keys are not used). mount_offset_b, target_radius_m: as
    Camera. model, data: the world to render (read only). rng: a Generator; drawn from only
    through a child spawned when the image model is on (so a run without it has the streams
    of one before it existed). blob: :class:`BlobParams`. camera: the model camera of this
    vehicle (``uav{i}/gimbal`` in a fleet; its fovy, the pose is the sensor's).
    """

    def __init__(
        self,
        intrinsics: CameraIntrinsics,
        params: CameraParams,
        mount_offset_b: Vec3,
        target_radius_m: float,
        rng: np.random.Generator,
        model: Any,
        data: Any,
        blob: BlobParams | None = None,
        pose=None,
        camera: str = "gimbal",
    ) -> None:
        super().__init__(intrinsics, params, mount_offset_b, target_radius_m, rng, pose=pose)
        w, h = params.render_width, params.render_height
        self.frames = FrameRenderer(model, data, w, h, camera=camera,
                                    offsamples=params.image.offsamples)  # fmt: skip
        self.render_intrinsics = CameraIntrinsics(w, h, intrinsics.fovy_rad)
        self.image_model = None
        if params.image.enabled:
            (child,) = rng.spawn(1)  # a child: the camera's own stream is not shifted
            self.image_model = ImageModel(params.image, self.render_intrinsics.f_px, child)
        car = CarModel.from_model(model)
        if params.finder == "learned":
            from standoff_mj.sensing.learned import LearnedDetector

            self.detector = LearnedDetector(car, params.finder_weights or None,
                                            threshold=params.finder_threshold)  # fmt: skip
        else:
            self.detector = BlobDetector(blob or BlobParams(), car)
        self._img = np.empty((h, w, 3), np.uint8)
        self._side = params.window_px
        self._win_img = np.empty((self._side, self._side, 3), np.uint8) if self._side else None
        self.n_frames = 0
        self.n_window_frames = 0  # frames searched in a window only
        self.n_window_fallbacks = 0  # windows whose search found no box inside: rendered whole
        self.n_candidates_max = 0
        self.n_oversize = 0  # boxes refused by max_box_ratio
        self.last_blob = None
        # Height [m] of the target's centre above its ground (the box check's plane): the
        # site's height in the target body, which stands on the ground (z = 0).
        self._centre_z = float(model.site("target_center").pos[2])

    def close(self) -> None:
        """Free the GL context."""
        self.frames.close()

    def reset(self) -> None:
        """As :meth:`Camera.reset`, and the image model's motion and gain state."""
        super().reset()
        self._rate_w: Vec3 = (0.0, 0.0, 0.0)
        self._prev: tuple[float, Any] | None = None
        # The last frame's chosen box (centre u, v and size [render px]); None: none found.
        self._last_box: tuple[float, float, float] | None = None
        self._since_full = 0  # windowed frames since the last whole one
        if getattr(self, "image_model", None) is not None:
            self.image_model.reset()

    def capture(
        self, t: float, vehicle: VehicleState, aim_w: Vec3, target_center_w: Vec3
    ) -> Detection | None:
        """:meth:`Camera.capture`, keeping the body rate for the image model's motion blur."""
        if self.image_model is not None:
            R = quat_to_mat(vehicle.quat_wb)
            w = vehicle.rate_b
            self._rate_w = tuple(R[3 * i] * w[0] + R[3 * i + 1] * w[1] + R[3 * i + 2] * w[2]
                                 for i in range(3))  # fmt: skip
        return super().capture(t, vehicle, aim_w, target_center_w)

    def _camera_rate(self, t: float, R) -> Vec3:
        """The camera's angular rate [rad/s, camera frame]: the gimbal's mean rate since the
        last frame plus the leaked fraction of the body rate."""
        gim = (0.0, 0.0, 0.0)
        if self._prev is not None and t > self._prev[0]:
            gim = camera_rate_c(self._prev[1], R, t - self._prev[0])
        self._prev = (t, R)
        k = self.params.image.body_rate_leak
        if k == 0.0:
            return gim
        w = self._rate_w  # world -> camera: R_wc^T (the columns of R are the camera axes)
        return tuple(gim[i] + k * (R[i] * w[0] + R[3 + i] * w[1] + R[6 + i] * w[2])
                     for i in range(3))  # fmt: skip

    def _window(self) -> tuple[int, int] | None:
        """The window's top-left corner (u0, v0) [render px] for this frame, or None for the
        whole frame: a window while the last frame found a box no larger than half the
        window, centred on that box (the image alone places it: no pose, no truth), except
        every ``full_frame_every``-th frame."""
        side, box = self._side, self._last_box
        if not side or box is None or self._since_full >= self.params.full_frame_every - 1:
            return None
        if box[2] > 0.5 * side:
            return None
        ri = self.render_intrinsics
        u0 = min(max(int(round(box[0] - 0.5 * side)), 0), ri.width_px - side)
        v0 = min(max(int(round(box[1] - 0.5 * side)), 0), ri.height_px - side)
        return u0, v0

    def _search_window(self, t: float, cam: Vec3, R, omega) -> list | None:
        """The blobs of this frame's window in the whole frame's pixels, or None when there
        is no window, or its search found no blob or one touching its edge (cut off: its
        box would be wrong)."""
        corner = self._window()
        if corner is None:
            return None
        u0, v0 = corner
        side = self._side
        img = self.frames.render_window(cam, R, u0, v0, side, out=self._win_img)
        if self.image_model is not None:
            img = self.image_model.apply(img, t, omega)
        self.n_window_frames += 1
        blobs = self.detector.detect_all(img, self.gimbal.tilt)
        for b in blobs:
            hw, hh = 0.5 * b.width_px, 0.5 * b.height_px
            if (b.box_u_px - hw <= 1.0 or b.box_u_px + hw >= side - 1.0
                    or b.box_v_px - hh <= 1.0 or b.box_v_px + hh >= side - 1.0):  # fmt: skip
                blobs = []
                break
        if not blobs:
            self.n_window_fallbacks += 1
            return None
        self._since_full += 1
        return [replace(b, u_px=b.u_px + u0, v_px=b.v_px + v0, box_u_px=b.box_u_px + u0,
                        box_v_px=b.box_v_px + v0) for b in blobs]  # fmt: skip

    def _detect(self, t: float, cam: Vec3, R, target: Vec3) -> Detection | None:
        ri = self.render_intrinsics
        omega = self._camera_rate(t, R) if self.image_model is not None else None
        blobs = self._search_window(t, cam, R, omega)
        if blobs is None:
            img = self.frames.render(cam, R, out=self._img)
            if self.image_model is not None:
                img = self.image_model.apply(img, t, omega)
            blobs = self.detector.detect_all(img, self.gimbal.tilt)
            self._since_full = 0
        self.n_frames += 1
        dets = [d for d in (self._box(t, cam, R, target, b) for b in blobs) if d is not None]
        if not dets:
            self.last_blob = None
            self._last_box = None
            return None
        self.n_candidates_max = max(self.n_candidates_max, len(blobs))
        # The gimbal is aimed at the estimate: the blob nearest the image centre (by its
        # bounding box) is the detection; the others ride along for data association.
        k = min(range(len(dets)), key=lambda i: (dets[i][1].box_u_px - ri.cx) ** 2
                + (dets[i][1].box_v_px - ri.cy) ** 2)  # fmt: skip
        det, self.last_blob = dets[k]
        b = self.last_blob
        self._last_box = (b.box_u_px, b.box_v_px, max(b.width_px, b.height_px))
        others = tuple(d for i, (d, _) in enumerate(dets) if i != k)
        if others:
            det = replace(det, others=others)
        return det

    def _box(self, t: float, cam: Vec3, R, target: Vec3, blob):
        """(Detection, blob) of one blob in the model camera's pixels, or None if it is too
        small, beyond the camera's range or too large for a car (``max_box_ratio``)."""
        p = self.params
        ri, mi = self.render_intrinsics, self.intrinsics
        scale = mi.f_px / ri.f_px
        u = mi.cx + (blob.u_px - ri.cx) * scale
        v = mi.cy + (blob.v_px - ri.cy) * scale
        size = blob.size_px * scale
        if size < p.min_box_px:
            return None
        # Beyond the camera's range the rendered detector is as blind as the model one.
        rng_m = 2.0 * mi.f_px * self.target_radius_m / size
        if rng_m > p.max_range_m:
            return None
        tu, tv, depth = mi.project(target, cam, R)
        far = not (depth > 0.0 and math.hypot(u - tu, v - tv) <= max(size, 2.0 * scale))
        det = Detection(t, u, v, size, cam, R, far)
        if p.max_box_ratio > 0.0:
            # Where the box's ray meets the ground (at the car centre's height), a car would
            # be 2 f r / range across: a box many times that is a facade or a roof.
            g = back_project_to_plane(det, mi, self._centre_z)
            if g is not None:
                limit = p.max_box_ratio * 2.0 * mi.f_px * self.target_radius_m / math.dist(cam, g)
                if size > limit:
                    self.n_oversize += 1
                    return None
        return det, blob
