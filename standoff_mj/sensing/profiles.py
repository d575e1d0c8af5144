"""Sensor profiles: every error figure of the vehicle's sensors in one section
(``[sensors]`` of a scenario), and the two shipped sets of figures.

* ``ideal``: no error anywhere (the paper's assumption of known own state and camera
  pose; what the ``paper-*`` presets fly).
* ``realistic``: a PX4-class autopilot (BMI088 / ICM-42688 IMU, u-blox M8/M9 GNSS, a
  calibrated magnetometer, an MS5611 / BMP388 barometer) and a two-axis gimbal with
  14-bit encoders. Every figure and its source: docs/sensors-and-navigation.md.

A scenario names a profile and overrides any figure (``sensors.gyro.noise_density`` ...).
Units: gyro rad/s, accelerometer m/s^2, magnetometer T, barometer m; densities per
sqrt(Hz) (see :mod:`standoff_mj.sensing.noise`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

from standoff_mj.params import key
from standoff_mj.sensing.gnss import GnssSpec
from standoff_mj.sensing.noise import ErrorSpec
from standoff_mj.validate import non_negative, positive

__all__ = [
    "GyroSpec", "AccelSpec", "MagSpec", "BaroSpec", "GimbalSpec", "RangefinderSpec",
    "SensorsSpec", "PROFILES", "profile",
]  # fmt: skip

_DEG = math.pi / 180.0
_G = 9.80665


@dataclass(frozen=True, slots=True)
class GyroSpec(ErrorSpec):
    """Gyro error figures [rad/s, rad/s/sqrt(Hz), rad/s^2/sqrt(Hz)] (:class:`ErrorSpec`)."""

    KEY_VARS: ClassVar[dict[str, str]] = {"unit": "rad/s", "sensor": "gyro"}


@dataclass(frozen=True, slots=True)
class AccelSpec(ErrorSpec):
    """Accelerometer error figures [m/s^2 ...] (:class:`ErrorSpec`)."""

    KEY_VARS: ClassVar[dict[str, str]] = {"unit": "m/s^2", "sensor": "accelerometer"}


@dataclass(frozen=True, slots=True)
class MagSpec(ErrorSpec):
    """Magnetometer error figures [T ...]; turn_on_bias = hard-iron residual."""

    KEY_VARS: ClassVar[dict[str, str]] = {"unit": "T", "sensor": "magnetometer"}


@dataclass(frozen=True, slots=True)
class BaroSpec(ErrorSpec):
    """Barometric altitude error figures [m, m/sqrt(Hz) ...]."""

    KEY_VARS: ClassVar[dict[str, str]] = {"unit": "m", "sensor": "barometric height"}


@dataclass(frozen=True, slots=True)
class GimbalSpec:
    """Gimbal and camera-pose errors.

    encoder_noise_rad: white noise of each angle encoder [rad] >= 0.
    encoder_resolution_rad: encoder quantum [rad] >= 0 (0: continuous).
    misalignment_rad: 1-sigma per axis of the camera's fixed mounting misalignment, drawn
    once per seed [rad] >= 0. stabilisation_lag_s: the stabiliser's lag behind the body
    motion [s] >= 0 (pointing error = body rate x lag). slew_time_constant_s: first-order
    time constant of the pointing response [s] >= 0. time_offset_s: camera/IMU clock
    offset [s] (the pose attached to a frame is the pose this much later) >= 0.
    """

    encoder_noise_rad: float = field(
        default=0.0, metadata=key("rad", "gimbal encoder white noise, 1-sigma")
    )
    encoder_resolution_rad: float = field(
        default=0.0, metadata=key("rad", "gimbal encoder quantum (0: continuous)")
    )
    misalignment_rad: float = field(
        default=0.0,
        metadata=key("rad", "camera mounting misalignment per axis, 1-sigma, fixed per seed"),
    )
    stabilisation_lag_s: float = field(
        default=0.0, metadata=key("s", "stabiliser lag: pointing error = body rate x lag")
    )
    slew_time_constant_s: float = field(
        default=0.0, metadata=key("s", "first-order pointing time constant")
    )
    time_offset_s: float = field(default=0.0, metadata=key("s", "camera/IMU timestamp offset"))

    def __post_init__(self) -> None:
        for name in ("encoder_noise_rad", "encoder_resolution_rad", "misalignment_rad",
                     "stabilisation_lag_s", "slew_time_constant_s", "time_offset_s"):  # fmt: skip
            non_negative("GimbalSpec", name, getattr(self, name))

    @property
    def ideal(self) -> bool:
        """True when the gimbal adds no error."""
        return not any(
            getattr(self, n) for n in ("encoder_noise_rad", "encoder_resolution_rad",
                                       "misalignment_rad", "stabilisation_lag_s",
                                       "slew_time_constant_s", "time_offset_s")
        )  # fmt: skip


@dataclass(frozen=True, slots=True)
class RangefinderSpec:
    """Optional laser rangefinder on the gimbal, boresighted with the camera.

    enabled: fit it. noise_m: 1-sigma range noise [m] > 0. max_range_m: no return beyond
    [m] > 0. A return needs the target within its bounding radius of the beam axis.
    """

    enabled: bool = field(
        default=False, metadata=key("", "fit a laser rangefinder boresighted with the camera")
    )
    noise_m: float = field(default=0.5, metadata=key("m", "rangefinder range noise, 1-sigma"))
    max_range_m: float = field(default=1500.0, metadata=key("m", "rangefinder maximum range"))

    def __post_init__(self) -> None:
        positive("RangefinderSpec", "noise_m", self.noise_m)
        positive("RangefinderSpec", "max_range_m", self.max_range_m)


@dataclass(frozen=True)
class SensorsSpec:
    """The ``[sensors]`` section: a profile name and every figure (overridable)."""

    profile: str = field(
        default="ideal",
        metadata=key(
            "",
            "sensor figures: 'ideal' (no errors) or 'realistic' (docs/sensors-and-navigation.md)",
        ),
    )
    gyro: GyroSpec = field(default_factory=GyroSpec)
    accel: AccelSpec = field(default_factory=AccelSpec)
    mag: MagSpec = field(default_factory=MagSpec)
    baro: BaroSpec = field(default_factory=BaroSpec)
    gnss: GnssSpec = field(default_factory=GnssSpec)
    gimbal: GimbalSpec = field(default_factory=GimbalSpec)
    rangefinder: RangefinderSpec = field(default_factory=RangefinderSpec)


REALISTIC = SensorsSpec(
    profile="realistic",
    # BMI088 gyro: 0.014 deg/s/sqrt(Hz), bias stability 2 deg/h (datasheet); the turn-on
    # residual after the start-up calibration 0.2 deg/s (zero-rate offset spec +-1 deg/s).
    gyro=GyroSpec(
        noise_density=0.014 * _DEG,
        bias_instability=2.0 * _DEG / 3600.0,
        bias_correlation_time_s=300.0,
        bias_random_walk=1.0e-6,
        turn_on_bias=0.2 * _DEG,
    ),
    # BMI088 accelerometer: 175 ug/sqrt(Hz) (datasheet); bias instability 40 ug and a 3 mg
    # residual after a six-point calibration (class figures, not in the datasheet).
    accel=AccelSpec(
        noise_density=175e-6 * _G,
        bias_instability=40e-6 * _G,
        bias_correlation_time_s=300.0,
        bias_random_walk=1.0e-5,
        turn_on_bias=3e-3 * _G,
    ),
    # Calibrated 3-axis magnetometer (IST8310 / RM3100 class): 0.3 uT RMS at 25 Hz,
    # 0.3 uT hard-iron residual (0.8 deg of heading in a 21 uT horizontal field).
    mag=MagSpec(
        noise_density=0.3e-6 / math.sqrt(25.0),
        bias_instability=0.02e-6,
        bias_correlation_time_s=300.0,
        turn_on_bias=0.3e-6,
    ),
    # MS5611 / BMP388 class: 0.1 m RMS at 25 Hz, 0.3 m drift (temperature, weather) over
    # ~5 min, 0.5 m offset against the true height at power-up.
    baro=BaroSpec(
        noise_density=0.1 / math.sqrt(25.0),
        bias_instability=0.3 / 1.076,
        bias_correlation_time_s=300.0,
        turn_on_bias=0.5,
    ),
    # u-blox M8/M9 class (datasheet: 2.5 / 1.5 m CEP, 0.05 m/s velocity) at 5 Hz with PX4's
    # default 110 ms delay rounded to the 4 ms IMU tick (0.108 s).
    gnss=GnssSpec(
        rate_hz=5.0,
        latency_s=0.108,
        horizontal_noise_m=0.3,
        vertical_noise_m=0.5,
        horizontal_bias_m=0.8,
        vertical_bias_m=1.5,
        bias_correlation_time_s=300.0,
        velocity_noise_m_s=0.05,
    ),
    # 14-bit magnetic encoders (0.38 mrad quantum, 0.2 mrad noise), a 0.2 deg boresight
    # residual per axis, 5 ms stabiliser lag, 30 ms pointing time constant, 5 ms
    # camera/IMU timestamp offset.
    gimbal=GimbalSpec(
        encoder_noise_rad=0.2e-3,
        encoder_resolution_rad=2.0 * math.pi / 2**14,
        misalignment_rad=0.2 * _DEG,
        stabilisation_lag_s=0.005,
        slew_time_constant_s=0.03,
        time_offset_s=0.005,
    ),
)

PROFILES: dict[str, SensorsSpec] = {"ideal": SensorsSpec(), "realistic": REALISTIC}


def profile(name: str) -> SensorsSpec:
    """The figures of profile ``name`` (``ValueError`` naming the allowed ones)."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(
            f"sensors.profile must be one of {', '.join(PROFILES)}, got {name!r}"
        ) from None
