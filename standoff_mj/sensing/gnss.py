"""The GNSS receiver: position and velocity fixes at 5-10 Hz with white noise, a slowly
wandering position bias (multipath, ionosphere, orbit/clock errors: a first-order
Gauss-Markov process) and a delivery latency.

Truth from MuJoCo's ``framepos`` / ``framelinvel`` of the ``imu`` site (the antenna sits
at the IMU here). A fix is measured at its epoch ``t_fix`` and handed out ``latency_s``
later; a navigator fuses it against its own state at ``t_fix``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from standoff_mj.frames import Vec3
from standoff_mj.params import key
from standoff_mj.sensing.imu import sensor_slice
from standoff_mj.validate import non_negative, positive

__all__ = ["GnssSpec", "GnssFix", "Gnss"]


@dataclass(frozen=True, slots=True)
class GnssSpec:
    """GNSS figures.

    rate_hz: fix rate [Hz] > 0. latency_s: delivery delay [s] >= 0.
    horizontal_noise_m, vertical_noise_m: white position noise per fix, 1-sigma [m] >= 0.
    horizontal_bias_m, vertical_bias_m: steady-state 1-sigma of the wandering bias [m] >= 0.
    bias_correlation_time_s: its correlation time [s] > 0.
    velocity_noise_m_s: white velocity noise per axis, 1-sigma [m/s] >= 0.
    """

    rate_hz: float = field(
        default=5.0, metadata=key("Hz", "GNSS fix rate (period a whole multiple of the IMU period)")
    )
    latency_s: float = field(
        default=0.0, metadata=key("s", "GNSS delivery delay (whole IMU periods)")
    )
    horizontal_noise_m: float = field(
        default=0.0, metadata=key("m", "GNSS white horizontal position noise, 1-sigma")
    )
    vertical_noise_m: float = field(
        default=0.0, metadata=key("m", "GNSS white vertical position noise, 1-sigma")
    )
    horizontal_bias_m: float = field(
        default=0.0, metadata=key("m", "GNSS wandering horizontal bias, 1-sigma")
    )
    vertical_bias_m: float = field(
        default=0.0, metadata=key("m", "GNSS wandering vertical bias, 1-sigma")
    )
    bias_correlation_time_s: float = field(
        default=300.0, metadata=key("s", "GNSS bias correlation time")
    )
    velocity_noise_m_s: float = field(
        default=0.0, metadata=key("m/s", "GNSS white velocity noise per axis, 1-sigma")
    )

    def __post_init__(self) -> None:
        own = "GnssSpec"
        positive(own, "rate_hz", self.rate_hz)
        positive(own, "bias_correlation_time_s", self.bias_correlation_time_s)
        for name in ("latency_s", "horizontal_noise_m", "vertical_noise_m",
                     "horizontal_bias_m", "vertical_bias_m", "velocity_noise_m_s"):  # fmt: skip
            non_negative(own, name, getattr(self, name))

    @property
    def position_noise(self) -> tuple[float, float, float]:
        """White position std per axis (x, y, z) [m]."""
        h, v = self.horizontal_noise_m, self.vertical_noise_m
        return (h, h, v)

    @property
    def position_bias(self) -> tuple[float, float, float]:
        """Bias std per axis (x, y, z) [m]."""
        h, v = self.horizontal_bias_m, self.vertical_bias_m
        return (h, h, v)


@dataclass(frozen=True, slots=True)
class GnssFix:
    """One fix. t_fix: epoch [s]; position_w [m], velocity_w [m/s], world ENU."""

    t_fix: float
    position_w: Vec3
    velocity_w: Vec3


class Gnss:
    """Polled every tick of its reader; measures at its epochs (every 1/rate_hz from t = 0)
    and returns each fix once, ``latency_s`` after its epoch. prefix: the vehicle's name
    prefix in a fleet world (``"uav1/"`` reads ``uav1/imu_pos``, ``uav1/imu_vel``)."""

    def __init__(self, model: Any, data: Any, spec: GnssSpec, rng: np.random.Generator,
                 prefix: str = "") -> None:  # fmt: skip
        self.spec = spec
        self.rate_hz = spec.rate_hz
        self._data = data
        self._p = sensor_slice(model, prefix + "imu_pos")
        self._v = sensor_slice(model, prefix + "imu_vel")
        self._rng = rng
        self._period = 1.0 / spec.rate_hz
        self._phi = math.exp(-self._period / spec.bias_correlation_time_s)
        self._sb = np.array(spec.position_bias)
        self._sn = np.array(spec.position_noise)
        self.bias = rng.standard_normal(3) * self._sb  # stationary start [m]
        self._queue: deque = deque()
        self._next_epoch = 0.0

    data = property(lambda self: self._data, doc="The MuJoCo data it reads (read-only).")

    @property
    def position_slice(self) -> slice:
        """Where the true position [m, world ENU] it measures is in ``data.sensordata``."""
        return self._p

    @property
    def velocity_slice(self) -> slice:
        """Where the true velocity [m/s, world ENU] it measures is in ``data.sensordata``."""
        return self._v

    def reset(self) -> None:
        """Empty the delivery queue and restart the epochs at t = 0 (the bias stays)."""
        self._queue.clear()
        self._next_epoch = 0.0

    def poll(self, t: float) -> GnssFix | None:
        """Measure if an epoch is due at ``t`` [s]; return the fix due for delivery, if any."""
        if t >= self._next_epoch - 1e-9:
            self._next_epoch += self._period
            z = self._rng.standard_normal(9)
            self.bias = self._phi * self.bias + math.sqrt(1.0 - self._phi**2) * self._sb * z[:3]
            sd = self._data.sensordata
            p = sd[self._p] + self.bias + self._sn * z[3:6]
            v = sd[self._v] + self.spec.velocity_noise_m_s * z[6:9]
            self._queue.append(GnssFix(t, tuple(p.tolist()), tuple(v.tolist())))
        q = self._queue
        if q and q[0].t_fix + self.spec.latency_s <= t + 1e-9:
            return q.popleft()
        return None
