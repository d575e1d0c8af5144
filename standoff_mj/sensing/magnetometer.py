"""The magnetometer: MuJoCo's ``magnetometer`` on the ``imu`` site (the scene's
``option/magnetic`` field [T, world ENU] seen in body FLU) plus an error model; its
turn-on bias stands for the hard-iron residual after calibration, which a navigator
estimates as a body-frame bias (PX4 EKF2 does the same).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from standoff_mj.frames import Vec3
from standoff_mj.sensing.imu import sensor_slice
from standoff_mj.sensing.noise import ErrorProcess, ErrorSpec
from standoff_mj.validate import positive

__all__ = ["Magnetometer"]


class Magnetometer:
    """Body-frame magnetic field [T] at ``rate_hz`` [Hz]; ``field_w`` is the model's
    reference field [T, world ENU]. prefix: the vehicle's name prefix in a fleet world
    (``"uav1/"`` reads ``uav1/imu_mag``)."""

    def __init__(self, model: Any, data: Any, spec: ErrorSpec, rate_hz: float,
                 rng: np.random.Generator, prefix: str = "") -> None:  # fmt: skip
        positive("Magnetometer", "rate_hz", rate_hz)
        self.rate_hz = float(rate_hz)
        self.spec = spec
        self.field_w: Vec3 = tuple(float(v) for v in model.opt.magnetic)  # type: ignore[assignment]
        self._data = data
        self._s = sensor_slice(model, prefix + "imu_mag")
        self.error = ErrorProcess(spec, 1.0 / self.rate_hz, rng)

    def read(self) -> Vec3:
        """Measured field, body FLU [T]."""
        m = self._data.sensordata[self._s].tolist()
        e = self.error.next()
        return (m[0] + e[0], m[1] + e[1], m[2] + e[2])
