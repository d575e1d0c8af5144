"""The autopilot IMU: MuJoCo's ``gyro`` and ``accelerometer`` on the ``imu`` site plus the
error model of :mod:`standoff_mj.sensing.noise`.

Outputs body FLU: angular rate [rad/s] and specific force [m/s^2] (at rest level it reads
+g along +z). MuJoCo evaluates the sensors inside ``mj_step`` before integrating, so a
read after a step sees the state one physics step (1 ms) old: a real sample delay of the
same order. Figures of the ``realistic`` profile: docs/sensors-and-navigation.md.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from standoff_mj.frames import Vec3
from standoff_mj.sensing.noise import ErrorProcess, ErrorSpec, ImuErrorSpec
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

    gyro, accel: :class:`ErrorSpec` in rad/s and m/s^2; an :class:`ImuErrorSpec` adds its
    scale factors, misalignments and warm-up drift (drawn from two further children of
    ``rng``, spawned only then, so the other streams are those of a run without them).
    rng: its own Generator (the gyro and accelerometer streams are spawned from it).
    prefix: the vehicle's name prefix in a fleet world (``"uav1/"``: its sensors
    ``uav1/imu_gyro``, ``uav1/imu_accel``).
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
        # The errors the navigator does not model (issue #25): the axis matrices C and the
        # warm-up drifts d of gyro and accelerometer, identity and zero when off.
        self.gyro_axes, self.accel_axes = np.eye(3), np.eye(3)
        self.gyro_drift, self.accel_drift = np.zeros(3), np.zeros(3)
        self._unmodelled = any(isinstance(s, ImuErrorSpec) and s.unmodelled for s in (gyro, accel))
        if self._unmodelled:
            cg, ca = rng.spawn(2)
            if isinstance(gyro, ImuErrorSpec):
                self.gyro_axes, self.gyro_drift = gyro.draw(cg)
            if isinstance(accel, ImuErrorSpec):
                self.accel_axes, self.accel_drift = accel.draw(ca)
            self._cg = self.gyro_axes.ravel().tolist()
            self._ca = self.accel_axes.ravel().tolist()
            self._dg, self._da = self.gyro_drift.tolist(), self.accel_drift.tolist()
            tau = (getattr(s, "thermal_time_constant_s", 1.0) for s in (gyro, accel))
            self._decay = tuple(math.exp(-dt / t) for t in tau)  # warm-up factor per sample
            self._warm = [1.0, 1.0]  # exp(-t / tau) of the next sample, gyro and accel

    @property
    def gyro_slice(self) -> slice:
        """Where the gyro's true rate [rad/s, body FLU] is in ``data.sensordata``."""
        return self._g

    @property
    def accel_slice(self) -> slice:
        """Where the accelerometer's true specific force [m/s^2, body FLU] is in
        ``data.sensordata``."""
        return self._a

    def read(self) -> tuple[Vec3, Vec3]:
        """(angular rate [rad/s], specific force [m/s^2]), body FLU, with their errors."""
        sd = self._data.sensordata
        w = sd[self._g].tolist()
        f = sd[self._a].tolist()
        eg = self.gyro_error.next()
        ea = self.accel_error.next()
        if self._unmodelled:
            return self._read_unmodelled(w, f, eg, ea)
        return (
            (w[0] + eg[0], w[1] + eg[1], w[2] + eg[2]),
            (f[0] + ea[0], f[1] + ea[1], f[2] + ea[2]),
        )

    def _read_unmodelled(self, w: list, f: list, eg, ea) -> tuple[Vec3, Vec3]:
        """``read`` with the axis matrices and the warm-up drift: C x + d (1 - e^(-t/tau)) + e,
        t the sample's time since power-up (the first sample at t = 0)."""
        wg, wa = self._warm
        self._warm = [wg * self._decay[0], wa * self._decay[1]]
        kg, ka = 1.0 - wg, 1.0 - wa
        c, d = self._cg, self._dg
        gyro = tuple(
            c[3 * i] * w[0] + c[3 * i + 1] * w[1] + c[3 * i + 2] * w[2] + d[i] * kg + eg[i]
            for i in range(3)
        )
        c, d = self._ca, self._da
        accel = tuple(
            c[3 * i] * f[0] + c[3 * i + 1] * f[1] + c[3 * i + 2] * f[2] + d[i] * ka + ea[i]
            for i in range(3)
        )
        return gyro, accel  # type: ignore[return-value]
