"""The magnetometer: MuJoCo's ``magnetometer`` on the ``imu`` site (the scene's
``option/magnetic`` field [T, world ENU] seen in body FLU) plus an error model; its
turn-on bias stands for the hard-iron residual after calibration, which a navigator
estimates as a body-frame bias (PX4 EKF2 does the same).

Errors the navigator does not model (issue #25, :class:`~standoff_mj.sensing.profiles.MagSpec`;
off by default): a further hard-iron offset h and a symmetric soft-iron matrix S, both
fixed per seed, and a field proportional to the total motor current I along a body
direction u drawn once: ``m = (I3 + S) m_b + h + k I u + e``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from standoff_mj.frames import Vec3
from standoff_mj.sensing.imu import sensor_slice
from standoff_mj.sensing.noise import ErrorProcess, ErrorSpec
from standoff_mj.validate import positive

__all__ = ["Magnetometer", "ThrustCurrent", "current_from_thrust"]


def current_from_thrust(thrust_n, hover_thrust_n: float, hover_current_a: float) -> float:
    """Total motor current [A] estimated from the rotor thrusts ``thrust_n`` [N]: each motor
    draws ``hover_current_a (T / T_hover)^1.5`` (momentum theory: shaft power ~ T^1.5, and
    current ~ power at a steady pack voltage; negative thrusts count as 0)."""
    return sum(hover_current_a * (max(t, 0.0) / hover_thrust_n) ** 1.5 for t in thrust_n)


class ThrustCurrent:
    """``()`` -> total motor current [A] of ``sim``'s vehicle, estimated from its rotor
    thrust commands (:func:`current_from_thrust`, hover thrust m g / 4): the stand-in when
    the vehicle flies no power train (``rotors.thrust_map != "esc"``)."""

    def __init__(self, sim, hover_current_a: float) -> None:
        positive("ThrustCurrent", "hover_current_a", hover_current_a)
        self.sim = sim
        self.hover_current_a = float(hover_current_a)
        self.hover_thrust_n = sim.mass * sim.gravity / 4.0

    def __call__(self) -> float:
        u = self.sim.rotor_commands().tolist()
        return current_from_thrust(u, self.hover_thrust_n, self.hover_current_a)


class Magnetometer:
    """Body-frame magnetic field [T] at ``rate_hz`` [Hz]; ``field_w`` is the model's
    reference field [T, world ENU]. prefix: the vehicle's name prefix in a fleet world
    (``"uav1/"`` reads ``uav1/imu_mag``). current_source: ``() -> total motor current [A]``,
    needed when ``spec`` has a current interference (``MagSpec.interference_t_per_a``);
    it may be set after construction (the rotor model is built after the navigator).

    The fixed errors of the module docstring are drawn from a child of ``rng`` spawned
    only when one is on: ``hard_iron_t`` (3,) [T], ``soft_iron`` (3, 3) [-],
    ``interference_b`` (3,) unit vector, body FLU."""

    def __init__(self, model: Any, data: Any, spec: ErrorSpec, rate_hz: float,
                 rng: np.random.Generator, prefix: str = "",
                 current_source: Callable[[], float] | None = None) -> None:  # fmt: skip
        positive("Magnetometer", "rate_hz", rate_hz)
        self.rate_hz = float(rate_hz)
        self.spec = spec
        self.field_w: Vec3 = tuple(float(v) for v in model.opt.magnetic)  # type: ignore[assignment]
        self._data = data
        self._s = sensor_slice(model, prefix + "imu_mag")
        self.error = ErrorProcess(spec, 1.0 / self.rate_hz, rng)
        self.current_source = current_source
        self.hard_iron_t = np.zeros(3)
        self.soft_iron = np.zeros((3, 3))
        self.interference_b = np.zeros(3)
        self._k = float(getattr(spec, "interference_t_per_a", 0.0))
        self._unmodelled = bool(getattr(spec, "unmodelled", False))
        if self._unmodelled:
            (r,) = rng.spawn(1)  # a child: the error stream above is not shifted
            z = r.standard_normal(12)
            self.hard_iron_t = z[:3] * spec.hard_iron_t
            s = z[3:9] * spec.soft_iron  # xx yy zz xy xz yz
            self.soft_iron = np.array([[s[0], s[3], s[4]], [s[3], s[1], s[5]],
                                       [s[4], s[5], s[2]]])  # fmt: skip
            n = math.sqrt(float(z[9:12] @ z[9:12]))
            self.interference_b = z[9:12] / n  # uniform on the sphere
            self._c = (np.eye(3) + self.soft_iron).ravel().tolist()
            self._h = self.hard_iron_t.tolist()
            self._u = self.interference_b.tolist()

    def read(self) -> Vec3:
        """Measured field, body FLU [T]."""
        m = self._data.sensordata[self._s].tolist()
        e = self.error.next()
        if self._unmodelled:
            return self._read_unmodelled(m, e)
        return (m[0] + e[0], m[1] + e[1], m[2] + e[2])

    def _read_unmodelled(self, m: list, e) -> Vec3:
        """``(I3 + S) m + h + k I u + e`` (module docstring)."""
        ki = 0.0
        if self._k:
            if self.current_source is None:
                raise ValueError(
                    "sensors.mag.interference_t_per_a > 0 needs the motor current: give the "
                    "Magnetometer a current_source"
                )
            ki = self._k * float(self.current_source())
        c, h, u = self._c, self._h, self._u
        return tuple(
            c[3 * i] * m[0] + c[3 * i + 1] * m[1] + c[3 * i + 2] * m[2] + h[i] + ki * u[i] + e[i]
            for i in range(3)
        )  # type: ignore[return-value]
