"""The navigator's parameters (the scenario's ``[navigation]`` tuning), apart from the
filter so that loading a scenario imports no estimator or scipy."""

from __future__ import annotations

from dataclasses import dataclass, field

from standoff_mj.params import key
from standoff_mj.validate import positive

__all__ = ["NavParams"]


@dataclass(frozen=True, slots=True)
class NavParams:
    """Own-state estimator settings (the sensors' figures come with the sensors).

    rate_hz: IMU sample and strapdown rate [Hz] (also the estimate's rate).
    covariance_hz: covariance propagation rate [Hz] (rate_hz a whole multiple of it).
    mag_hz, baro_hz: magnetometer and barometer rates [Hz].
    init_velocity_std_m_s: 1-sigma of the initial velocity [m/s].
    init_tilt_std_rad, init_yaw_std_rad: 1-sigma of the initial roll/pitch and yaw [rad].
    noise_scale: the filter's assumed sensor noise and bias figures = the sensors' times
    this factor (1 = matched; tests set it wrong to see the filter become inconsistent).
    """

    rate_hz: float = field(default=250.0, metadata=key("Hz", "IMU sample and strapdown rate"))
    covariance_hz: float = field(
        default=50.0, metadata=key("Hz", "navigator covariance propagation rate")
    )
    mag_hz: float = field(default=25.0, metadata=key("Hz", "magnetometer rate"))
    baro_hz: float = field(default=25.0, metadata=key("Hz", "barometer rate"))
    init_velocity_std_m_s: float = field(
        default=0.1, metadata=key("m/s", "1-sigma of the initial velocity estimate")
    )
    init_tilt_std_rad: float = field(
        default=0.005, metadata=key("rad", "1-sigma of the initial roll/pitch estimate")
    )
    init_yaw_std_rad: float = field(
        default=0.01, metadata=key("rad", "1-sigma of the initial yaw estimate")
    )
    noise_scale: float = field(
        default=1.0,
        metadata=key("-", "navigator's assumed sensor figures / the sensors' (1: matched)"),
    )

    def __post_init__(self) -> None:
        own = "NavParams"
        for name in ("rate_hz", "covariance_hz", "mag_hz", "baro_hz", "init_velocity_std_m_s",
                     "init_tilt_std_rad", "init_yaw_std_rad", "noise_scale"):  # fmt: skip
            positive(own, name, getattr(self, name))
