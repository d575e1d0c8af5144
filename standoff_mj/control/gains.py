"""The inner loop's gains: the attitude P loop's and the rate PID's (parameter classes).

Light (no kernel, no numpy): :mod:`standoff_mj.control.inner_kernel` lays its parameter
vector out from these fields (:mod:`standoff_mj.kernel_layout`), and
:mod:`~standoff_mj.control.attitude` / :mod:`~standoff_mj.control.rate` fly them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from standoff_mj.params import key
from standoff_mj.validate import non_negative, positive

__all__ = ["AttitudeGains", "RateGains"]


@dataclass(frozen=True, slots=True)
class AttitudeGains:
    """kp_rp, kp_yaw: proportional gains [1/s] (rad/s per rad); rate_max_rp, rate_max_yaw:
    body-rate setpoint limits [rad/s]."""

    kp_rp: float = field(default=6.0, metadata=key("1/s", "roll/pitch attitude P gain"))
    kp_yaw: float = field(default=2.5, metadata=key("1/s", "yaw attitude P gain"))
    rate_max_rp: float = field(default=4.0, metadata=key("rad/s", "roll/pitch rate limit"))
    rate_max_yaw: float = field(default=1.5, metadata=key("rad/s", "yaw rate limit"))

    def __post_init__(self) -> None:
        for name in ("kp_rp", "kp_yaw", "rate_max_rp", "rate_max_yaw"):
            positive("AttitudeGains", name, getattr(self, name))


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
