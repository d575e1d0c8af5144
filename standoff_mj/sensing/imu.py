"""The autopilot IMU: MuJoCo's ``gyro`` and ``accelerometer`` on the ``imu`` site plus the
error model of :mod:`standoff_mj.sensing.noise`.

Outputs body FLU: angular rate [rad/s] and specific force [m/s^2] (at rest level it reads
+g along +z). MuJoCo evaluates the sensors inside ``mj_step`` before integrating, so a
read after a step sees the state one physics step (1 ms) old: a real sample delay of the
same order. Figures of the ``realistic`` profile: docs/sensors-and-navigation.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from standoff_mj.frames import Vec3
from standoff_mj.sensing.noise import ErrorProcess, ErrorSpec
from standoff_mj.validate import positive

__all__ = ["Imu", "sensor_slice"]


def sensor_slice(model: Any, name: str) -> slice:
    """The slice of ``MjData.sensordata`` that holds sensor ``name``."""
    try:
        s = model.sensor(name)
    except KeyError:
        raise ValueError(f"MuJoCo model has no sensor named {name!r}") from None
    a = int(s.adr[0])
    return slice(a, a + int(s.dim[0]))


class Imu:
    """Gyro + accelerometer sampled at ``rate_hz`` [Hz] from MuJoCo data ``data``.

    gyro, accel: :class:`ErrorSpec` in rad/s and m/s^2. rng: its own Generator (the
    gyro and accelerometer streams are spawned from it). prefix: the vehicle's name prefix
    in a fleet world (``"uav1/"``: its sensors ``uav1/imu_gyro``, ``uav1/imu_accel``).
    ``read()`` returns ``(gyro_b, accel_b)``; call it once per period 1/rate_hz.
    """

    def __init__(self, model: Any, data: Any, gyro: ErrorSpec, accel: ErrorSpec,
                 rate_hz: float, rng: np.random.Generator, prefix: str = "") -> None:  # fmt: skip
        positive("Imu", "rate_hz", rate_hz)
        self.rate_hz = float(rate_hz)
        self.gyro_spec, self.accel_spec = gyro, accel
        self._data = data
        self._g = sensor_slice(model, prefix + "imu_gyro")
        self._a = sensor_slice(model, prefix + "imu_accel")
        rg, ra = rng.spawn(2)
        dt = 1.0 / self.rate_hz
        self.gyro_error = ErrorProcess(gyro, dt, rg)
        self.accel_error = ErrorProcess(accel, dt, ra)

    def read(self) -> tuple[Vec3, Vec3]:
        """(angular rate [rad/s], specific force [m/s^2]), body FLU, with their errors."""
        sd = self._data.sensordata
        w = sd[self._g].tolist()
        f = sd[self._a].tolist()
        eg = self.gyro_error.next()
        ea = self.accel_error.next()
        return (
            (w[0] + eg[0], w[1] + eg[1], w[2] + eg[2]),
            (f[0] + ea[0], f[1] + ea[1], f[2] + ea[2]),
        )
