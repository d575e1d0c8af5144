"""The barometric altimeter: the height of the ``imu`` site (MuJoCo ``framepos``, world z
[m]) plus an error model (one axis): white noise from the pressure noise, a wandering
bias for the temperature drift and weather, a turn-on offset against the true height.

A static-pressure (position) error the navigator does not model (issue #25,
``BaroSpec.static_pressure_coefficient`` C; 0: off): the airframe's flow raises the static
pressure at the port by C q, q = rho V^2 / 2 the dynamic pressure of the airspeed V, so the
height reads ``-C q / (rho g)`` off. Airspeed: the ``imu`` site's velocity (MuJoCo
``framelinvel``) minus ``option/wind``, the wind the world blocks set at the vehicle
(:class:`~standoff_mj.world.wind.WindField`, a steady wind, a gust fault) and MuJoCo's drag
acts on.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from standoff_mj.sensing.imu import sensor_slice
from standoff_mj.sensing.noise import ErrorProcess, ErrorSpec
from standoff_mj.validate import positive

__all__ = ["Barometer", "static_pressure_height_error"]


def static_pressure_height_error(coefficient: float, airspeed_m_s: float, gravity: float) -> float:
    """Height error [m] of a static-pressure error ``C q``: ``-C q / (rho g) = -C V^2 /
    (2 g)`` (rho cancels), V = ``airspeed_m_s`` [m/s], g = ``gravity`` [m/s^2]."""
    return -coefficient * airspeed_m_s * airspeed_m_s / (2.0 * gravity)


class Barometer:
    """Barometric height [m] (world ENU z) at ``rate_hz`` [Hz]. prefix: the vehicle's name
    prefix in a fleet world (``"uav1/"`` reads ``uav1/imu_pos``, ``uav1/imu_vel``)."""

    def __init__(self, model: Any, data: Any, spec: ErrorSpec, rate_hz: float,
                 rng: np.random.Generator, prefix: str = "") -> None:  # fmt: skip
        positive("Barometer", "rate_hz", rate_hz)
        self.rate_hz = float(rate_hz)
        self.spec = spec
        self._data = data
        self._z = sensor_slice(model, prefix + "imu_pos").start + 2
        self.error = ErrorProcess(spec, 1.0 / self.rate_hz, rng, axes=1)
        self._cp = float(getattr(spec, "static_pressure_coefficient", 0.0))
        self._v = sensor_slice(model, prefix + "imu_vel")
        self._wind = model.opt.wind  # a live view: the world blocks write it in place
        self._g = float(-model.opt.gravity[2])

    def airspeed(self) -> float:
        """Airspeed at the vehicle [m/s]: its velocity minus the wind (module docstring)."""
        v = self._data.sensordata[self._v].tolist()
        w = self._wind.tolist()
        dx, dy, dz = v[0] - w[0], v[1] - w[1], v[2] - w[2]
        return (dx * dx + dy * dy + dz * dz) ** 0.5

    def read(self) -> float:
        """Measured height [m]."""
        h = float(self._data.sensordata[self._z]) + self.error.next()[0]
        if self._cp:
            h += static_pressure_height_error(self._cp, self.airspeed(), self._g)
        return h
