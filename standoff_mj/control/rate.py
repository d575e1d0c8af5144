"""Rate loop: body-rate setpoint -> body torque (PID, derivative on measurement).

``tau = J (kp e + ki int(e) - kd d(omega)/dt) + omega x J omega`` with the inertia
``J`` read from the model, so the gains are in angular-acceleration units and do
not change with the vehicle's size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from standoff_mj.control.setpoints import RateSetpoint, TorqueSetpoint
from standoff_mj.frames import Vec3
from standoff_mj.validate import non_negative, positive


@dataclass(frozen=True, slots=True)
class RateGains:
    """PID gains, separate for roll/pitch (rp) and yaw.

    kp: [1/s] (rad/s^2 per rad/s); ki: [1/s^2]; kd: [-] (rad/s^2 per rad/s^2);
    integrator_limit: bound on the integral term [rad/s^2]; integrator_limit_yaw: a
    tighter bound on the yaw integral [rad/s^2] (inf: integrator_limit; keep
    Jz * limit below the yaw torque the mixer can give: 7.0 against the 7.8 rad/s^2 of the
    x500-class airframe at hover, km m g / Jz = 0.31 N m / 0.040 kg m^2); d_cutoff_hz:
    first-order low-pass on the D term's derivative [Hz] (inf: unfiltered; 30 is PX4's
    ``IMU_DGYRO_CUTOFF``); freeze_on_saturation: hold the roll/pitch (yaw) integrators while
    the mixer saturated roll/pitch (yaw) last tick. The last three are the review's fixes
    of issue 13, on by default (docs/rotors-and-air.md has the presets before and after).
    """

    kp_rp: float = 25.0
    ki_rp: float = 6.0
    kd_rp: float = 0.3
    kp_yaw: float = 8.0
    ki_yaw: float = 2.0
    kd_yaw: float = 0.0
    integrator_limit: float = 20.0
    integrator_limit_yaw: float = 7.0
    d_cutoff_hz: float = 30.0
    freeze_on_saturation: bool = True

    def __post_init__(self) -> None:
        for name in ("kp_rp", "kp_yaw", "integrator_limit"):
            positive("RateGains", name, getattr(self, name))
        for name in ("integrator_limit_yaw", "d_cutoff_hz"):  # inf allowed: off
            if not getattr(self, name) > 0:
                raise ValueError(f"RateGains.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("ki_rp", "kd_rp", "ki_yaw", "kd_yaw"):
            non_negative("RateGains", name, getattr(self, name))


class RateController:
    """``update(rate_b, setpoint) -> TorqueSetpoint`` at a fixed period ``dt`` [s]."""

    def __init__(self, gains: RateGains, inertia_b: Vec3, dt: float) -> None:
        positive("RateController", "dt", dt)
        for i, j in enumerate(inertia_b):
            positive("RateController", f"inertia_b[{i}]", j)
        self.gains = gains
        self.inertia_b = tuple(float(j) for j in inertia_b)
        self.dt = dt
        self._lim_z = min(gains.integrator_limit, gains.integrator_limit_yaw)
        fc = gains.d_cutoff_hz
        # Discrete first-order low-pass on the derivative: a = dt / (dt + 1 / (2 pi fc)).
        self._d_alpha = dt / (dt + 1.0 / (2.0 * math.pi * fc)) if math.isfinite(fc) else 1.0
        self.mixer = None  # set by the cascade for freeze_on_saturation
        self.reset()

    def reset(self) -> None:
        """Zero the integrators and the derivative memory."""
        self.integral = (0.0, 0.0, 0.0)
        self._prev = None
        self._d = (0.0, 0.0, 0.0)

    def update(self, rate_b: Vec3, sp: RateSetpoint) -> TorqueSetpoint:
        """One rate-loop step; ``rate_b`` is the measured body rate [rad/s]."""
        return TorqueSetpoint(self.torque(rate_b, sp.rate_b), sp.thrust)

    def torque(self, rate_b: Vec3, rate_sp_b: Vec3) -> Vec3:
        """One rate-loop step on plain tuples: body torque [N m, FLU] (updates the state)."""
        g = self.gains
        dt = self.dt
        p, q, r = rate_b
        sx, sy, sz = rate_sp_b
        ex, ey, ez = sx - p, sy - q, sz - r
        prev = self._prev if self._prev is not None else rate_b
        dp, dq, dr = (p - prev[0]) / dt, (q - prev[1]) / dt, (r - prev[2]) / dt
        self._prev = rate_b
        a = self._d_alpha
        if a < 1.0:
            fp, fq, fr = self._d
            dp, dq, dr = fp + a * (dp - fp), fq + a * (dq - fq), fr + a * (dr - fr)
            self._d = (dp, dq, dr)
        lim = g.integrator_limit
        limz = self._lim_z
        ix, iy, iz = self.integral
        mx = self.mixer
        if mx is None or not mx.saturated_rp:
            ix += g.ki_rp * ex * dt
            iy += g.ki_rp * ey * dt
        if mx is None or not mx.saturated_yaw:
            iz += g.ki_yaw * ez * dt
        # Clamps as conditional expressions: cheaper than min()/max() calls at 250 Hz.
        ix = lim if ix > lim else (-lim if ix < -lim else ix)
        iy = lim if iy > lim else (-lim if iy < -lim else iy)
        iz = limz if iz > limz else (-limz if iz < -limz else iz)
        self.integral = (ix, iy, iz)
        jx, jy, jz = self.inertia_b
        ax = g.kp_rp * ex + ix - g.kd_rp * dp
        ay = g.kp_rp * ey + iy - g.kd_rp * dq
        az = g.kp_yaw * ez + iz - g.kd_yaw * dr
        # Gyroscopic term omega x J omega cancels the coupling between axes.
        return (
            jx * ax + (jz - jy) * q * r,
            jy * ay + (jx - jz) * p * r,
            jz * az + (jy - jx) * p * q,
        )
