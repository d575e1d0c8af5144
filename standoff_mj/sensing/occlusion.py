"""Line of sight from the camera to the target through the scene: ``mj_ray``.

The model detector (:class:`standoff_mj.sensing.camera.Camera`) sees the target only if the
ray from the camera centre to the target centre meets a target geom (or nothing) before it
arrives: a building, a tree or another car in between hides it. The rendered detector needs
no such test (the occluder is drawn over the target). Partial occlusion is not modelled: the
centre decides.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from standoff_mj.frames import Vec3

__all__ = ["LineOfSight"]


class LineOfSight:
    """``los(cam_pos_w, target_w) -> bool``: True if nothing but the target is in between.

    model, data: the world (read only; geom poses as of the last physics step).
    vehicle_body: body excluded from the ray (the camera's own vehicle). target_body: the
    body whose geoms are the target (a hit on one of them means visible).
    """

    def __init__(
        self, model: Any, data: Any, vehicle_body: str = "quadrotor", target_body: str = "target"
    ) -> None:
        import mujoco

        self._mj = mujoco
        self.model, self.data = model, data
        self._exclude = int(model.body(vehicle_body).id)
        self._target = int(model.body(target_body).id)
        self._pnt = np.zeros(3)
        self._vec = np.zeros(3)
        self._gid = np.zeros(1, np.int32)
        self.n_rays = 0

    @property
    def excluded_body(self) -> int:
        """Id of the body the rays ignore (``vehicle_body``: the camera's own vehicle)."""
        return self._exclude

    def __call__(self, cam_pos_w: Vec3, target_w: Vec3) -> bool:
        p, v = self._pnt, self._vec
        p[:] = cam_pos_w
        v[0] = target_w[0] - cam_pos_w[0]
        v[1] = target_w[1] - cam_pos_w[1]
        v[2] = target_w[2] - cam_pos_w[2]
        self.n_rays += 1
        # All geom groups, static geoms included; the vector's length is the range, so a
        # hit at distance < 1 is in front of the target centre.
        dist = self._mj.mj_ray(self.model, self.data, p, v, None, 1, self._exclude, self._gid)
        if dist < 0.0 or dist >= 1.0 or math.isinf(dist):
            return True
        return int(self.model.geom_bodyid[self._gid[0]]) == self._target
