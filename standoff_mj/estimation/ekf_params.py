"""The target EKF's parameters (the scenario's ``[ekf]`` section), apart from the filter so
that loading a scenario imports neither filterpy nor scipy."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from standoff_mj.params import key
from standoff_mj.sensing.camera import CameraParams
from standoff_mj.sensing.detector_noise import measurement_noise
from standoff_mj.validate import finite, non_negative, positive

__all__ = ["EKFParams"]


@dataclass(frozen=True, slots=True)
class EKFParams:
    """Target EKF tuning.

    dim: 2 (state [x, y, vx, vy], centre height known) or 3 ([x, y, z, vx, vy, vz]).
    measurement: "camera" (u, v, size) or "ground" (back-projected position, see module doc).
    accel_intensity: PSD q of the white-noise acceleration per axis [m^2/s^3] > 0. Default
    0.5 ~ (manoeuvre accel ~1 m/s^2)^2 * (correlation time ~0.5 s): a car's turns and speed
    changes; it lets the velocity drift by sqrt(q t) = 2.2 m/s over 10 s.
    init_velocity_std: std of the zero initial velocity [m/s] > 0.
    gate_probability: chi-square gate on the NIS, in (0, 1) (dof = measurement size: 3 for
    "camera", dim for "ground"); 0.997 rejects 0.3 % of valid detections.
    lost_after_s: time without an accepted update after which the track is "lost" [s] > 0; the
    next detection re-initialises it.
    coast_after_s: time without an accepted update after which the track is "coasting" [s],
    in (0, lost_after_s]; default 0.25 s = 5 frames at 20 Hz (5 random misses in a row at 5 %
    each: p = 3e-7).
    pixel_noise_px, size_noise_px: measurement std of the box centre (u and v each) and size
    [px] > 0 (strictly: R must be positive definite); unset (None): the detector's own,
    measured (:func:`standoff_mj.sensing.detector_noise.measurement_noise`: the model
    detector's keys, the rendered one's figures at its render size); a filter built
    without a scenario takes 1 px.
    cue_position_std_m: std of the cue (prior) position [m] > 0, reported while "searching".
    pose_horizontal_std_m, pose_vertical_std_m: 1-sigma of the reported camera position's
    error (the navigator's: GNSS bias) [m] >= 0; pose_tilt_std_rad, pose_yaw_std_rad:
    1-sigma of the reported camera orientation's error about world x/y and z (navigator
    attitude and gimbal misalignment) [rad] >= 0. Any of them > 0 adds 6 states of their
    own (camera position and pointing errors, world frame, first-order Gauss-Markov with
    pose_position_time_constant_s and pose_attitude_time_constant_s [s] > 0); all 0: the
    pose is exact (the paper's assumption). A detection that carries its pose covariance
    (``Detection.pose_cov``: the navigator's live figures) replaces these fixed 1-sigma:
    the pose states start from it and their Gauss-Markov stationary covariance follows
    it, times pose_cov_scale [-] > 0 (1: as reported; tests set it wrong to see the
    filter become inconsistent). pose_misalignment_std_rad: 1-sigma per axis of the
    camera's mounting misalignment [rad] >= 0; > 0 adds 3 more states: a rotation fixed in
    the CAMERA frame (constant, no process noise), turned into the world by the reported
    R_wc in h(x), so an orbiting gimbal sees it rotate in the world without the filter
    having to let a world-frame state wander (the world attitude states then carry only
    the navigator's error: ``Detection.pose_cov`` must not contain the misalignment, see
    CameraPose.pose_covariance). Its prior is scaled by pose_cov_scale too.
    pose_model: "gauss_markov" (the 6 pose states above) or "navigator": the pose block
    is the navigator's whole error state (``Detection.nav_error``, a
    :class:`~standoff_mj.signals.NavErrorModel` with each detection, required), moved
    between detections by the navigator's own error transition A and noise
    C2 - A C1 A^T, so its slow (gyro- and GNSS-bias-driven) part stays correlated as long
    as it really is and only what the navigator's updates correct is forgotten; the
    Gauss-Markov time constants are then unused, pose_cov_scale scales C1, C2.
    init_fuse_cue: the first initialisation (from "searching") starts from the cue, N(cue,
    (cue_position_std_m^2 + init_velocity_std^2 dt^2) I) after dt [s] since the filter
    started, and fuses the first box into it as an ordinary update linearised at the cue
    (a Bayesian start from the hand-off prior instead of the first box alone: in 3-D a
    8 px box at 1.4 km gives the range to 13 %, a Gaussian the EKF's linearisation does
    not hold); False: the box alone (back-projection).
    range_noise_m: rangefinder noise the filter assumes [m] > 0 (used when a detection
    carries a range). ground_height_std_m: > 0 adds
    a pseudo-measurement "the target base is at ground_height_m [m]" with this 1-sigma
    [m] (3-D only; 2-D has the plane built in); 0 off. log_covariance: log the full
    target covariance (column ``target_est_cov``, (6, 6), order x y z vx vy vz).
    """

    dim: int = field(
        default=2,
        metadata=key(
            "", "2 (ground target, known height) or 3; follows guidance.dimension if unset"
        ),
    )
    measurement: str = field(
        default="camera",
        metadata=key("", "'camera' (box u, v, size) or 'ground' (back-projected position)"),
    )
    accel_intensity: float = field(
        default=0.5, metadata=key("m^2/s^3", "process noise: white-acceleration PSD q per axis")
    )
    init_velocity_std: float = field(
        default=5.0, metadata=key("m/s", "1-sigma of the initial velocity")
    )
    gate_probability: float = field(default=0.997, metadata=key("-", "chi-square gate probability"))
    lost_after_s: float = field(
        default=3.0, metadata=key("s", "track declared lost after this long without an update")
    )
    coast_after_s: float = field(
        default=0.25, metadata=key("s", "status 'coasting' after this long without an update")
    )
    lost_below_fraction: float = field(
        default=0.0,
        metadata=key(
            "-",
            "track declared lost when it took fewer than this fraction of its last "
            "lost_window detections (0: never; a track locked out of its own detections)",
        ),
    )
    lost_window: int = field(
        default=50, metadata=key("detections", "the window of lost_below_fraction")
    )
    pixel_noise_px: float | None = field(
        default=None,
        metadata=key("px", "measurement noise the filter assumes, centre (unset: the detector's)"),
    )
    size_noise_px: float | None = field(
        default=None,
        metadata=key("px", "measurement noise the filter assumes, size (unset: the detector's)"),
    )
    cue_position_std_m: float = field(
        default=50.0, metadata=key("m", "1-sigma of the hand-off cue before the first detection")
    )
    pose_horizontal_std_m: float = field(
        default=0.0,
        metadata=key(
            "m",
            "1-sigma of the camera position error (GNSS bias); 0 with all pose_* off: exact pose",
        ),
    )
    pose_vertical_std_m: float = field(
        default=0.0, metadata=key("m", "1-sigma of the camera height error")
    )
    pose_tilt_std_rad: float = field(
        default=0.0,
        metadata=key("rad", "1-sigma of the camera orientation error about world x and y"),
    )
    pose_yaw_std_rad: float = field(
        default=0.0, metadata=key("rad", "1-sigma of the camera orientation error about world z")
    )
    pose_position_time_constant_s: float = field(
        default=300.0, metadata=key("s", "correlation time of the camera position error")
    )
    pose_attitude_time_constant_s: float = field(
        default=30.0, metadata=key("s", "correlation time of the camera orientation error")
    )
    pose_cov_scale: float = field(
        default=1.0,
        metadata=key(
            "-", "factor on the detections' live pose covariance (navigator's); 1 = as reported"
        ),
    )
    pose_misalignment_std_rad: float = field(
        default=0.0,
        metadata=key(
            "rad",
            "1-sigma per axis of the camera mounting misalignment (camera-frame constant states)",
        ),
    )
    pose_model: str = field(
        default="gauss_markov",
        metadata=key(
            "",
            "'gauss_markov' (6 pose states) or 'navigator' (the navigator's error states, "
            "moved by its own error transition; needs navigation.source = 'estimate')",
        ),
    )
    init_fuse_cue: bool = field(
        default=False,
        metadata=key(
            "",
            "the first track starts from the hand-off cue (cue_position_std_m), the box fused "
            "into it",
        ),
    )
    range_noise_m: float = field(
        default=1.0, metadata=key("m", "rangefinder noise the filter assumes")
    )
    ground_height_m: float = field(
        default=0.0,
        metadata=key("m", "known ground height for the ground pseudo-measurement (3-D)"),
    )
    ground_height_std_m: float = field(
        default=0.0, metadata=key("m", "1-sigma of the ground pseudo-measurement; 0 off")
    )
    log_covariance: bool = field(
        default=False, metadata=key("", "log the full target covariance (target_est_cov, (6, 6))")
    )

    @property
    def pose_states(self) -> bool:
        """True when the filter carries camera-pose error states."""
        return bool(self.pose_horizontal_std_m or self.pose_vertical_std_m
                    or self.pose_tilt_std_rad or self.pose_yaw_std_rad
                    or self.pose_misalignment_std_rad)  # fmt: skip

    def __post_init__(self) -> None:
        own = "EKFParams"
        if self.dim not in (2, 3):
            raise ValueError(f"{own}.dim must be 2 or 3, got {self.dim!r}")
        if self.measurement not in ("camera", "ground"):
            raise ValueError(
                f"{own}.measurement must be 'camera' or 'ground', got {self.measurement!r}"
            )
        for name in (
            "accel_intensity",
            "init_velocity_std",
            "lost_after_s",
            "coast_after_s",
            "cue_position_std_m",
            "pose_position_time_constant_s",
            "pose_attitude_time_constant_s",
            "pose_cov_scale",
            "range_noise_m",
        ):
            positive(own, name, getattr(self, name))
        for name in ("pixel_noise_px", "size_noise_px"):
            if getattr(self, name) is not None:
                positive(own, name, getattr(self, name))
        for name in ("pose_horizontal_std_m", "pose_vertical_std_m", "pose_tilt_std_rad",
                     "pose_yaw_std_rad", "pose_misalignment_std_rad",
                     "ground_height_std_m"):  # fmt: skip
            non_negative(own, name, getattr(self, name))
        finite(own, "ground_height_m", self.ground_height_m)
        if self.pose_model not in ("gauss_markov", "navigator"):
            raise ValueError(
                f"{own}.pose_model must be 'gauss_markov' or 'navigator', got {self.pose_model!r}"
            )
        if self.pose_states and self.measurement != "camera":
            raise ValueError(
                f"{own}.measurement must be 'camera' when pose error states are on "
                f"(pose_*_std > 0), got {self.measurement!r}"
            )
        g = self.gate_probability
        if not isinstance(g, (int, float)) or not (0.0 < g < 1.0):
            raise ValueError(f"{own}.gate_probability must be in (0, 1), got {g!r}")
        f = self.lost_below_fraction
        if not isinstance(f, (int, float)) or isinstance(f, bool) or not (0.0 <= f < 1.0):
            raise ValueError(f"{own}.lost_below_fraction must be in [0, 1), got {f!r}")
        w = self.lost_window
        if isinstance(w, bool) or not isinstance(w, int) or w < 1:
            raise ValueError(f"{own}.lost_window must be an integer >= 1, got {w!r}")
        if self.coast_after_s > self.lost_after_s:
            raise ValueError(
                f"{own}.coast_after_s must be <= lost_after_s = {self.lost_after_s!r}, "
                f"got {self.coast_after_s!r}"
            )

    @classmethod
    def for_camera(cls, camera: CameraParams, **overrides: Any) -> EKFParams:
        """Parameters whose measurement noise is ``camera``'s detector's (other fields, and
        the noise if given: overrides)."""
        return cls(**overrides).resolved(camera)

    def resolved(self, camera: CameraParams | None) -> EKFParams:
        """These parameters with an unset measurement noise filled in: the detector's
        (:func:`~standoff_mj.sensing.detector_noise.measurement_noise` of ``camera``), or
        1 px without a camera."""
        if self.pixel_noise_px is not None and self.size_noise_px is not None:
            return self
        pix, size = measurement_noise(camera) if camera is not None else (1.0, 1.0)
        return replace(
            self,
            pixel_noise_px=pix if self.pixel_noise_px is None else self.pixel_noise_px,
            size_noise_px=size if self.size_noise_px is None else self.size_noise_px,
        )
