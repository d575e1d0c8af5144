"""The navigator's parameters (the scenario's ``[navigation]`` tuning), apart from the
filter so that loading a scenario imports no estimator or scipy."""

from __future__ import annotations

from dataclasses import dataclass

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

    rate_hz: float = 250.0
    covariance_hz: float = 50.0
    mag_hz: float = 25.0
    baro_hz: float = 25.0
    init_velocity_std_m_s: float = 0.1
    init_tilt_std_rad: float = 0.005
    init_yaw_std_rad: float = 0.01
    noise_scale: float = 1.0

    def __post_init__(self) -> None:
        own = "NavParams"
        for name in ("rate_hz", "covariance_hz", "mag_hz", "baro_hz", "init_velocity_std_m_s",
                     "init_tilt_std_rad", "init_yaw_std_rad", "noise_scale"):  # fmt: skip
            positive(own, name, getattr(self, name))
