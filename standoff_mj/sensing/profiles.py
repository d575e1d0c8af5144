"""Sensor profiles: every error figure of the vehicle's sensors in one section
(``[sensors]`` of a scenario), and the two shipped sets of figures.

* ``ideal``: no error anywhere (the paper's assumption of known own state and camera
  pose; what the ``paper-*`` presets fly).
* ``unmatched``: ``realistic`` plus errors the navigator does not model (IMU scale
  factors, misalignments, warm-up drift; magnetometer hard and soft iron, motor-current
  interference; barometer static-pressure error) and GNSS at the datasheet's 2.0 m CEP.
* ``realistic``: a PX4-class autopilot (BMI088 / ICM-42688 IMU, u-blox M8/M9 GNSS, a
  calibrated magnetometer, an MS5611 / BMP388 barometer) and a two-axis gimbal with
  14-bit encoders. Every figure and its source: docs/sensors-and-navigation.md.

A scenario names a profile and overrides any figure (``sensors.gyro.noise_density`` ...).
Units: gyro rad/s, accelerometer m/s^2, magnetometer T, barometer m; densities per
sqrt(Hz) (see :mod:`standoff_mj.sensing.noise`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import ClassVar

from standoff_mj.params import key
from standoff_mj.sensing.gnss import GnssSpec
from standoff_mj.sensing.noise import ErrorSpec, ImuErrorSpec
from standoff_mj.validate import finite, non_negative, positive

__all__ = [
    "GyroSpec", "AccelSpec", "MagSpec", "BaroSpec", "GimbalSpec", "RangefinderSpec",
    "SensorsSpec", "PROFILES", "REALISTIC", "UNMATCHED", "profile",
]  # fmt: skip

_DEG = math.pi / 180.0
_G = 9.80665


@dataclass(frozen=True, slots=True)
class GyroSpec(ImuErrorSpec):
    """Gyro error figures [rad/s, rad/s/sqrt(Hz), rad/s^2/sqrt(Hz)] (:class:`ImuErrorSpec`)."""

    KEY_VARS: ClassVar[dict[str, str]] = {"unit": "rad/s", "sensor": "gyro"}


@dataclass(frozen=True, slots=True)
class AccelSpec(ImuErrorSpec):
    """Accelerometer error figures [m/s^2 ...] (:class:`ImuErrorSpec`)."""

    KEY_VARS: ClassVar[dict[str, str]] = {"unit": "m/s^2", "sensor": "accelerometer"}


@dataclass(frozen=True, slots=True)
class MagSpec(ErrorSpec):
    """Magnetometer error figures [T ...]; turn_on_bias = hard-iron residual (the navigator's
    bias state). The rest is not in the navigator's model (issue #25; all 0: off):

    hard_iron_t: 1-sigma per axis of a further constant offset [T] >= 0, fixed per seed (the
    vehicle changed since its calibration: another battery, payload). soft_iron: 1-sigma of
    each of the six terms of a symmetric soft-iron matrix S [-] in [0, 0.2], fixed per seed:
    the reading is ``(I + S) m_b``. interference_t_per_a: field per ampere of the total motor
    current [T/A] >= 0 along a body direction drawn once per seed (the power leads and ESCs
    near the sensor). hover_current_a: per-motor current at hover [A] > 0, for the current
    estimated from the thrust commands when the vehicle has no power train
    (:class:`~standoff_mj.sensing.magnetometer.ThrustCurrent`).
    """

    KEY_VARS: ClassVar[dict[str, str]] = {"unit": "T", "sensor": "magnetometer"}

    hard_iron_t: float = field(
        default=0.0,
        metadata=key(
            "T", "magnetometer hard-iron offset beyond the calibrated one, 1-sigma per axis"
        ),
    )
    soft_iron: float = field(
        default=0.0,
        metadata=key("-", "magnetometer soft-iron matrix term, 1-sigma, fixed per seed"),
    )
    interference_t_per_a: float = field(
        default=0.0,
        metadata=key("T/A", "magnetometer field per ampere of total motor current"),
    )
    hover_current_a: float = field(
        default=8.3,
        metadata=key("A", "per-motor hover current for the thrust-to-current estimate"),
    )

    def __post_init__(self) -> None:
        ErrorSpec.__post_init__(self)  # (slots: no zero-argument super())
        non_negative("MagSpec", "hard_iron_t", self.hard_iron_t)
        non_negative("MagSpec", "soft_iron", self.soft_iron)
        if self.soft_iron > 0.2:  # a calibration residual, not an uncalibrated sensor
            raise ValueError(f"MagSpec.soft_iron must be in [0, 0.2], got {self.soft_iron!r}")
        non_negative("MagSpec", "interference_t_per_a", self.interference_t_per_a)
        positive("MagSpec", "hover_current_a", self.hover_current_a)

    @property
    def unmodelled(self) -> bool:
        """True when any of the errors the navigator does not model is on."""
        return bool(self.hard_iron_t or self.soft_iron or self.interference_t_per_a)


@dataclass(frozen=True, slots=True)
class BaroSpec(ErrorSpec):
    """Barometric altitude error figures [m, m/sqrt(Hz) ...].

    static_pressure_coefficient: C [-] in [-1, 1], the static-pressure error per dynamic
    pressure of the airspeed (PX4's EKF2_PCOEF_*, ArduPilot's BARO1_WCF_*): the height
    reads ``-C q / (rho g) = -C V^2 / (2 g)`` off, V the airspeed at the vehicle. Not in the
    navigator's model (issue #25); 0: off.
    """

    KEY_VARS: ClassVar[dict[str, str]] = {"unit": "m", "sensor": "barometric height"}

    static_pressure_coefficient: float = field(
        default=0.0,
        metadata=key(
            "-", "barometer static-pressure error / dynamic pressure (height -C V^2 / 2g)"
        ),
    )

    def __post_init__(self) -> None:
        ErrorSpec.__post_init__(self)  # (slots: no zero-argument super())
        c = self.static_pressure_coefficient
        finite("BaroSpec", "static_pressure_coefficient", c)
        if abs(c) > 1.0:  # PX4's and ArduPilot's range for the coefficient
            raise ValueError(f"BaroSpec.static_pressure_coefficient must be in [-1, 1], got {c!r}")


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
            "sensor figures: 'ideal' (no errors), 'realistic' or 'unmatched' (realistic plus "
            "errors the navigator does not model; docs/sensors-and-navigation.md)",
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

# ``realistic`` plus the errors the navigator does not model (issue #25), and GNSS figures
# at the u-blox M8/M9 datasheet's 2.0 m CEP; the navigator keeps the ``realistic`` error
# model (it reads only the ErrorSpec figures) and the GNSS figures below (its R and bias
# state). Every figure and its source: docs/sensors-and-navigation.md ("unmatched").
_WARM_UP_K = 10.0  # board warm-up after power-up [K] (the drifts below are TCO x this)
UNMATCHED = replace(
    REALISTIC,
    profile="unmatched",
    # Factory-trimmed gyro scale factor 0.3 %, 0.2 deg axis misalignment (cross-axis
    # 0.35 %), zero-rate drift 0.005 deg/s/K (ICM-42688-P class) over the 10 K warm-up.
    gyro=replace(
        REALISTIC.gyro,
        scale_factor_ppm=3000.0,
        misalignment_rad=0.2 * _DEG,
        thermal_drift=0.005 * _DEG * _WARM_UP_K,
        thermal_time_constant_s=600.0,
    ),
    # Accelerometer scale factor 0.5 %, 0.2 deg misalignment, zero-g drift 0.15 mg/K.
    accel=replace(
        REALISTIC.accel,
        scale_factor_ppm=5000.0,
        misalignment_rad=0.2 * _DEG,
        thermal_drift=0.15e-3 * _G * _WARM_UP_K,
        thermal_time_constant_s=600.0,
    ),
    # 1 uT of hard iron beyond the calibration's, 1 % soft iron, 0.3 mGauss/A = 3e-8 T/A of
    # motor-current interference (1.0 uT at the 33 A of hover).
    mag=replace(REALISTIC.mag, hard_iron_t=1.0e-6, soft_iron=0.01, interference_t_per_a=3.0e-8),
    # Static-pressure error 0.075 q: the height reads 1.53 m low at 20 m/s airspeed.
    baro=replace(REALISTIC.baro, static_pressure_coefficient=0.075),
    # u-blox M8/M9 2.0 m CEP: sqrt(1.6^2 + 0.5^2) = 1.68 m per axis, CEP = 1.1774 x 1.68 =
    # 1.98 m, most of it the slow bias; vertical 1.5 x horizontal.
    gnss=replace(
        REALISTIC.gnss,
        horizontal_noise_m=0.5,
        vertical_noise_m=0.8,
        horizontal_bias_m=1.6,
        vertical_bias_m=2.5,
    ),
)

PROFILES: dict[str, SensorsSpec] = {
    "ideal": SensorsSpec(),
    "realistic": REALISTIC,
    "unmatched": UNMATCHED,
}


def profile(name: str) -> SensorsSpec:
    """The figures of profile ``name`` (``ValueError`` naming the allowed ones)."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(
            f"sensors.profile must be one of {', '.join(PROFILES)}, got {name!r}"
        ) from None
