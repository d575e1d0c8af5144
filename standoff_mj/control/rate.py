"""Rate loop: body-rate setpoint -> body torque (PID, derivative on measurement).

``tau = J (kp e + ki int(e) - kd d(omega)/dt) + omega x J omega`` with the inertia
``J`` read from the model, so the gains are in angular-acceleration units and do
not change with the vehicle's size.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from standoff_mj.control import inner_kernel as ik
from standoff_mj.control.setpoints import RateSetpoint, TorqueSetpoint
from standoff_mj.frames import Vec3
from standoff_mj.params import key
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

    kp_rp: float = field(
        default=25.0, metadata=key("1/s", "roll/pitch rate P gain (on angular acceleration)")
    )
    ki_rp: float = field(default=6.0, metadata=key("1/s^2", "roll/pitch rate I gain"))
    kd_rp: float = field(default=0.3, metadata=key("-", "roll/pitch rate D gain"))
    kp_yaw: float = field(default=8.0, metadata=key("1/s", "yaw rate P gain"))
    ki_yaw: float = field(default=2.0, metadata=key("1/s^2", "yaw rate I gain"))
    kd_yaw: float = field(default=0.0, metadata=key("-", "yaw rate D gain"))
    integrator_limit: float = field(default=20.0, metadata=key("rad/s^2", "rate integrator bound"))
    integrator_limit_yaw: float = field(
        default=7.0,
        metadata=key(
            "rad/s^2", "yaw integrator bound, below the yaw authority km m g / Jz (inf: as above)"
        ),
    )
    d_cutoff_hz: float = field(
        default=30.0,
        metadata=key(
            "Hz", "low-pass cutoff of the D term (30: PX4's IMU_DGYRO_CUTOFF; inf: unfiltered)"
        ),
    )
    freeze_on_saturation: bool = field(
        default=True,
        metadata=key("", "hold rate integrators while the mixer saturates (false: wind up)"),
    )

    def __post_init__(self) -> None:
        for name in ("kp_rp", "kp_yaw", "integrator_limit"):
            positive("RateGains", name, getattr(self, name))
        for name in ("integrator_limit_yaw", "d_cutoff_hz"):  # inf allowed: off
            if not getattr(self, name) > 0:
                raise ValueError(f"RateGains.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("ki_rp", "kd_rp", "ki_yaw", "kd_yaw"):
            non_negative("RateGains", name, getattr(self, name))


class RateController:
    """``update(rate_b, setpoint) -> TorqueSetpoint`` at a fixed period ``dt`` [s].

    The maths is :func:`standoff_mj.control.inner_kernel.rate_torque` (compiled); its state
    (integrals, last rates, filtered derivative) lives in ``state``, the kernel's ``st``
    vector (a cascade passes the one its compiled inner loop uses; default: its own).
    """

    def __init__(
        self, gains: RateGains, inertia_b: Vec3, dt: float, state: np.ndarray | None = None
    ) -> None:
        positive("RateController", "dt", dt)
        for i, j in enumerate(inertia_b):
            positive("RateController", f"inertia_b[{i}]", j)
        self._gains, self._inertia_b, self._dt = gains, tuple(float(j) for j in inertia_b), dt
        self._prm = ik.make_params(None, gains, self._inertia_b, dt, None, 0.0)
        self._st = np.zeros(ik.S_SIZE) if state is None else state
        self._torque = ik.compiled().rate_torque
        self.mixer = None  # set by the cascade for freeze_on_saturation
        self.reset()

    # Fixed at construction (the compiled step reads them from its parameter vector).
    gains = property(lambda self: self._gains, doc="The PID gains (read-only).")
    inertia_b = property(lambda self: self._inertia_b, doc="Inertia [kg m^2], body (read-only).")
    dt = property(lambda self: self._dt, doc="The loop period [s] (read-only).")

    def reset(self) -> None:
        """Zero the integrators and the derivative memory."""
        self._st[ik.S_I : ik.S_D + 3] = 0.0

    @property
    def integral(self) -> Vec3:
        """Integral terms [rad/s^2], body FLU."""
        i = ik.S_I
        return tuple(self._st[i : i + 3].tolist())

    @integral.setter
    def integral(self, value: Vec3) -> None:
        self._st[ik.S_I : ik.S_I + 3] = value

    def update(self, rate_b: Vec3, sp: RateSetpoint) -> TorqueSetpoint:
        """One rate-loop step; ``rate_b`` is the measured body rate [rad/s]."""
        return TorqueSetpoint(self.torque(rate_b, sp.rate_b), sp.thrust)

    def torque(self, rate_b: Vec3, rate_sp_b: Vec3) -> Vec3:
        """One rate-loop step on plain tuples: body torque [N m, FLU] (updates the state)."""
        mx = self.mixer
        hold_rp = mx is not None and mx.saturated_rp
        hold_yaw = mx is not None and mx.saturated_yaw
        return self._torque(*rate_b, *rate_sp_b, hold_rp, hold_yaw, self._prm, self._st)
