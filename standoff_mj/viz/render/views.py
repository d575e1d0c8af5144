"""The views of a run log (chase, onboard, overview) and composites: :class:`LogRenderer`.

The renderer composes one module per concept: :mod:`.gl` (contexts and buffers),
:mod:`.cameras` (the three camera models), :mod:`.decorations` (scene geoms: circle, trail,
markers; the extended ground), :mod:`.hud` (box, cross, info text), :mod:`.layout`
(letterbox, panels). It replays each log sample into a private ``MjData`` of a private copy
of the model, so rendering never changes a run.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from standoff_mj.frames import quat_from_yaw
from standoff_mj.offscreen.backend import _resolve_quality, check_backend, import_mujoco
from standoff_mj.offscreen.gl import GLResources
from standoff_mj.sensing.camera import CameraIntrinsics, mount_offset_from_model
from standoff_mj.sim.log import Log
from standoff_mj.viz.render.cameras import ChaseCamera, OnboardCamera, OverviewCamera, finite
from standoff_mj.viz.render.decorations import OverviewDecorations, extend_ground
from standoff_mj.viz.render.hud import draw_onboard, info_lines
from standoff_mj.viz.render.layout import panel_bounds, view_size
from standoff_mj.viz.render.overlay import font
from standoff_mj.viz.render.params import (
    GIMBAL_CAMERA,
    TARGET_BODY,
    TARGET_SITE,
    VEHICLE_BODY,
    VIEWS,
    ViewParams,
    check_log,
    check_size,
    check_view,
    check_views,
)

__all__ = ["LogRenderer"]


class LogRenderer:
    """Renders a log's views and composites; owns the GL contexts (use ``with`` or close()).

    model: the scene the log was made with (default: the log's ``scene`` meta, ``world.scene``,
    e.g. ``models/street.xml`` with its look-alikes moved on their profiles; logs without it:
    ``models/scene.xml``); it is copied, so
    its settings changed here (offscreen size, multisampling, the ground's extent) never
    reach the caller. quality: ``auto``, ``fast`` or ``full``.
    """

    def __init__(
        self,
        log: Log,
        *,
        model: Any = None,
        quality: str = "auto",
        params: ViewParams | None = None,
    ) -> None:
        check_log(log)
        mujoco = import_mujoco()
        self._mj = mujoco
        self.log = log
        self.params = p = params if params is not None else ViewParams()
        self.quality = _resolve_quality(quality)
        self.gl_renderer = check_backend()
        # The scene the log was flown in (meta "scene", world.scene; older logs: default).
        scene = str(log.meta.get("scene", "default"))
        # A scenario's [[traffic]] and world.scene_cars (meta "traffic", "scene_cars").
        traffic, scene_cars = _traffic(log.meta)
        if model is None:
            from standoff_mj.world.scenes import load_world
            from standoff_mj.world.street_layout import StreetLayout

            raw = log.meta.get("building_colors")  # world.building_colors, when set
            paint = json.loads(str(raw)) if raw is not None else ()
            raw = log.meta.get("street_layout")  # world.street, when its seed draws the buildings
            street = None
            if raw is not None:
                street = StreetLayout(**{k: tuple(v) if isinstance(v, list) else v
                                       for k, v in json.loads(str(raw)).items()})  # fmt: skip
            model = load_world(scene, traffic=traffic, scene_cars=scene_cars,
                               building_colors=paint, street=street)  # fmt: skip
        else:
            model = copy.copy(model)  # a deep copy: the caller's model is never touched
        self.model = m = model
        self.data = mujoco.MjData(m)
        if self.quality == "fast":
            m.vis.quality.offsamples = 0  # read when a context is made, so set it first
        self.ground_half_m = extend_ground(mujoco, m, log, p.ground_margin_m)

        def _id(kind, name: str, what: str) -> int:
            i = mujoco.mj_name2id(m, kind, name)
            if i < 0:
                raise ValueError(f"model has no {what} named {name!r}")
            return i

        obj = mujoco.mjtObj
        body = _id(obj.mjOBJ_BODY, VEHICLE_BODY, "body")
        jnt = m.body_jntadr[body]
        if jnt < 0 or m.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"body {VEHICLE_BODY!r} has no free joint")
        self._qadr = int(m.jnt_qposadr[jnt])
        tb = _id(obj.mjOBJ_BODY, TARGET_BODY, "body")
        self._mocap = int(m.body_mocapid[tb])
        if self._mocap < 0:
            raise ValueError(f"body {TARGET_BODY!r} is not a mocap body")
        self.target_geom_ids = np.flatnonzero(m.geom_bodyid == tb)
        self.target_center_offset = m.site_pos[_id(obj.mjOBJ_SITE, TARGET_SITE, "site")].copy()
        self._cam_id = _id(obj.mjOBJ_CAMERA, GIMBAL_CAMERA, "camera")
        self.intrinsics = CameraIntrinsics.from_model(m, GIMBAL_CAMERA)
        fovy_free = math.radians(float(m.vis.global_.fovy))
        # znear is in units of the model extent (MJCF <map znear>, <statistic extent>).
        self._znear_default = float(m.vis.map.znear)
        self._znear_onboard = p.onboard_near_m / float(m.stat.extent)

        meta = log.meta
        self.radius = float(meta.get("radius", math.nan))
        self.height = float(meta.get("height", math.nan))
        self.dimension = int(meta.get("dimension", 2))

        self.gl = GLResources(mujoco, m, self.quality == "fast")
        self.chase = ChaseCamera(mujoco, log, p)
        self.onboard = OnboardCamera(
            log, np.array(mount_offset_from_model(m, GIMBAL_CAMERA)), self.target_center_offset
        )
        self.overview = OverviewCamera(
            mujoco, log, p, fovy_free, self.radius, self.dimension, self.height
        )
        self.decorations = OverviewDecorations(
            mujoco, log, p, self.radius, self.height, self.dimension,
            self.target_center_offset, fovy_free,
        )  # fmt: skip
        self.camera_period = self.onboard.period
        self._state_index = -1
        # The scene's look-alike cars move on fixed profiles (world.scenes.DISTRACTORS): the
        # log does not record them, their motion is replayed from the same profiles.
        from standoff_mj.world.scenes import look_alikes

        self._movers = []
        for name, motion in look_alikes(scene, traffic, scene_cars).items():
            b = mujoco.mj_name2id(m, obj.mjOBJ_BODY, name)
            if b >= 0 and m.body_mocapid[b] >= 0:
                self._movers.append((int(m.body_mocapid[b]), motion))

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> LogRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Free the GL contexts."""
        self.gl.close()

    def renderer(self, width: int, height: int) -> Any:
        """The ``mujoco.Renderer`` for this image size (made on first use, then reused)."""
        return self.gl.renderer(width, height)

    # ------------------------------------------------------------------ state replay
    def _set_state(self, i: int) -> None:
        if i == self._state_index:
            return
        log, d = self.log, self.data
        q, a = d.qpos, self._qadr
        q[a : a + 3] = log.uav_pos[i]
        quat = log.uav_quat[i]
        q[a + 3 : a + 7] = quat if finite(quat) else (1.0, 0.0, 0.0, 0.0)
        tp = log.target_pos[i]
        d.mocap_pos[self._mocap] = tp if finite(tp) else 0.0
        yaw = float(log.target_yaw[i]) if math.isfinite(log.target_yaw[i]) else 0.0
        d.mocap_quat[self._mocap] = quat_from_yaw(yaw)
        for mid, motion in self._movers:
            st = motion.state(float(log.t[i]))
            d.mocap_pos[mid] = st.position_w
            d.mocap_quat[mid] = quat_from_yaw(st.yaw)
        self._mj.mj_forward(self.model, d)
        self._state_index = i

    def _index(self, index: int) -> int:
        n = len(self.log)
        if not isinstance(index, (int, np.integer)) or not -n <= index < n:
            raise ValueError(f"index must be an int in [-{n}, {n}), got {index!r}")
        return int(index) % n

    # ------------------------------------------------------------------ cameras
    def chase_camera(self, index: int) -> Any:
        """The chase view's free ``mjvCamera`` at a sample (reused object)."""
        return self.chase.camera(self._index(index))

    def overview_camera(self, index: int, aspect: float) -> Any:
        """The overview's free ``mjvCamera`` (UAV, target and standoff circle in frame)."""
        return self.overview.camera(self._index(index), aspect)

    def onboard_pose(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Gimbal camera centre [m, world] and ``R_wc`` (3, 3) at a sample."""
        return self.onboard.pose(self._index(index))

    def detection_at(self, t: float, exact: bool) -> int:
        """Row of the latest detection at or before ``t`` [s] (exact, or within one period)."""
        return self.onboard.detection_at(t, exact)

    def view_size(self, view: str, width: int, height: int) -> tuple[int, int, int, int]:
        """Rendered (w, h) and offset (x0, y0) of ``view`` in a (width, height) panel."""
        intr = self.intrinsics
        return view_size(view, width, height, (intr.width_px, intr.height_px))

    def prepare(self, index: int, view: str, width: int, height: int) -> Any:
        """Build the scene of ``view`` at a sample for a (width, height) panel; return the
        ``mujoco.Renderer`` holding it (``render()`` draws exactly what the view shows,
        without overlays)."""
        check_view(view)
        i = self._index(index)
        w, h, _, _ = self.view_size(view, width, height)
        r = self.gl.renderer(w, h)
        d = self.data
        self._set_state(i)
        if view == "onboard":
            pos, rot = self.onboard.pose(i)
            # mj_forward placed the camera rigidly on the body; the gimbal is stabilised, so
            # overwrite its pose (update_scene reads cam_xpos/cam_xmat for fixed cameras).
            d.cam_xpos[self._cam_id] = pos
            d.cam_xmat[self._cam_id] = rot.ravel()
            # Clip the vehicle's own arms and rotors (tens of cm away), which swing into the
            # picture when the body tilts: the detector model does not occlude either.
            vmap = self.model.vis.map
            vmap.znear = self._znear_onboard
            try:
                r.update_scene(d, camera=self._cam_id)
            finally:
                vmap.znear = self._znear_default
            self._state_index = -1  # cam_xpos is no longer what mj_forward left
        elif view == "chase":
            r.update_scene(d, camera=self.chase.camera(i))
        else:
            r.update_scene(d, camera=self.overview.camera(i, w / h))
            self.decorations.add(r.scene, i, h, self.overview.distance)
        return r

    def view_camera(self, index: int, view: str, width: int, height: int):
        """(position [m], R_wc (3, 3), fovy [rad]) of the GL camera a view renders with.

        Read back from MuJoCo's scene after ``update_scene``, so tests can project world
        points exactly as the picture does.
        """
        r = self.prepare(index, view, width, height)
        gl = r.scene.camera[0]
        fwd = np.array(gl.forward, float)
        up = np.array(gl.up, float)
        right = np.cross(fwd, up)
        rot = np.stack((right, up, -fwd), axis=1)
        fovy = 2.0 * math.atan((gl.frustum_top - gl.frustum_bottom) / (2.0 * gl.frustum_near))
        return np.array(gl.pos, float), rot, fovy

    # ------------------------------------------------------------------ rendering
    def render_view(
        self,
        index: int,
        view: str,
        width: int,
        height: int,
        *,
        overlay: bool = True,
        segmentation: bool = False,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """One view at a log sample: (height, width, 3) uint8 RGB.

        The onboard view keeps the camera's aspect ratio, letterboxed (black) in the panel.
        ``overlay`` draws the detection box and EKF cross (onboard). ``segmentation`` returns
        MuJoCo's (height, width, 2) int32 (object id, object type) image instead, no overlays
        (-1 outside the onboard picture).
        """
        check_view(view)
        check_size(width, height, even=False)
        i = self._index(index)
        w, h, x0, y0 = self.view_size(view, width, height)
        r = self.prepare(i, view, width, height)
        if segmentation:
            r.enable_segmentation_rendering()
            try:
                seg = r.render()
            finally:
                r.disable_segmentation_rendering()
            if (w, h) == (width, height):
                return seg
            full = np.full((height, width, 2), -1, np.int32)
            full[y0 : y0 + h, x0 : x0 + w] = seg
            return full
        if out is None:
            out = np.empty((height, width, 3), np.uint8)
        elif out.shape != (height, width, 3) or out.dtype != np.uint8:
            raise ValueError(f"out must be a ({height}, {width}, 3) uint8 array, got {out.shape}")
        if (w, h) == (width, height) and out.flags.c_contiguous:
            img = r.render(out=out)
        else:
            img = r.render(out=self.gl.buffer(w, h))
            out[:] = 0
            out[y0 : y0 + h, x0 : x0 + w] = img
            img = out[y0 : y0 + h, x0 : x0 + w]
        if overlay and view == "onboard":
            draw_onboard(img, i, self.log, self.intrinsics, self.onboard, self.params)
        return out

    def info_lines(self, index: int) -> list[str]:
        """Overlay text: sim time, standoff distance and error, height (error), track status."""
        i = self._index(index)
        return info_lines(self.log, i, self.radius, self.height, self.dimension)

    def render_composite(
        self,
        index: int,
        width: int,
        height: int,
        views: Sequence[str] = VIEWS,
        *,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Views side by side in a (height, width, 3) uint8 frame, labelled, with the info text."""
        views = check_views(views)
        check_size(width, height, even=False)
        n = len(views)
        if width // n < 16 or height < 16:
            raise ValueError(
                f"composite {width}x{height} px is too small for {n} views (>= 16 px each)"
            )
        if out is None:
            out = np.empty((height, width, 3), np.uint8)
        bounds = panel_bounds(width, n)
        f = font(max(9, min(24, round(height / 26))))
        for k, view in enumerate(views):
            x0, x1 = bounds[k], bounds[k + 1]
            panel = out[:, x0:x1]
            buf = self.gl.panel(x1 - x0, height)
            self.render_view(index, view, x1 - x0, height, out=buf)
            panel[:] = buf
            f.draw(panel, 0, 0, [view])
        lines = self.info_lines(index)
        text_h = len(lines) * f.h + 4
        x, y = 0, height - text_h
        if "onboard" in views:
            # The letterbox under the onboard picture is free space: put the text there.
            k = views.index("onboard")
            _, h, _, _ = self.view_size("onboard", bounds[k + 1] - bounds[k], height)
            if height - h >= text_h:
                x, y = bounds[k], h + (height - h - text_h) // 2
        f.draw(out, x, y, lines)
        return out


def _traffic(meta: dict) -> tuple[tuple, bool]:
    """The ``[[traffic]]`` cars and ``world.scene_cars`` a log's meta records (none, True for
    a run without traffic and for older logs)."""
    raw = meta.get("traffic")
    if raw is None:
        return (), True
    import json

    from standoff_mj.world.traffic import CarSpec

    cars = tuple(CarSpec(**d) for d in json.loads(str(raw)))
    return cars, bool(meta.get("scene_cars", True))
