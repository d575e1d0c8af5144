"""The barometric altimeter: the height of the ``imu`` site (MuJoCo ``framepos``, world z
[m]) plus an error model (one axis): white noise from the pressure noise, a wandering
bias for the temperature drift and weather, a turn-on offset against the true height.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from standoff_mj.sensing.imu import sensor_slice
from standoff_mj.sensing.noise import ErrorProcess, ErrorSpec
from standoff_mj.validate import positive

__all__ = ["Barometer"]


class Barometer:
    """Barometric height [m] (world ENU z) at ``rate_hz`` [Hz]. prefix: the vehicle's name
    prefix in a fleet world (``"uav1/"`` reads ``uav1/imu_pos``)."""

    def __init__(self, model: Any, data: Any, spec: ErrorSpec, rate_hz: float,
                 rng: np.random.Generator, prefix: str = "") -> None:  # fmt: skip
        positive("Barometer", "rate_hz", rate_hz)
        self.rate_hz = float(rate_hz)
        self.spec = spec
        self._data = data
        self._z = sensor_slice(model, prefix + "imu_pos").start + 2
        self.error = ErrorProcess(spec, 1.0 / self.rate_hz, rng, axes=1)

    def read(self) -> float:
        """Measured height [m]."""
        return float(self._data.sensordata[self._z]) + self.error.next()[0]
