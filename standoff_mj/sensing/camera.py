"""Pinhole camera on a stabilised gimbal, and its box detector.

Camera frame ``_c`` = MuJoCo's: x right, y up, the camera looks along -z. Pixels: u to the
right from the left image edge, v downward from the top edge (continuous coordinates, so the
optical axis hits (width/2, height/2)). ``R_wc`` is a row-major 9-tuple whose columns are the
camera axes expressed in world ENU. The detector reports the centre (u, v) and size of a box
around the target's bounding sphere (radius r_b, centred on the ``target_center`` site): size
``s = 2 f r_b / rho`` with rho the camera-to-centre distance, so s halves when range doubles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from standoff_mj.frames import Mat3, Vec3, quat_to_mat, wrap_angle
from standoff_mj.params import key
from standoff_mj.sensing import pose_kernel
from standoff_mj.sensing.geometry import ray_plane_distance
from standoff_mj.sensing.image_model import ImageModelParams
from standoff_mj.signals import Detection, VehicleState
from standoff_mj.validate import non_negative, positive, probability

__all__ = [
    "BoxErrorParams",
    "CameraIntrinsics",
    "CameraParams",
    "Detection",
    "Gimbal",
    "Camera",
    "CameraPose",
    "camera_pose",
    "back_project_to_plane",
    "rotation_pan_tilt",
    "mount_offset_from_model",
    "target_radius_from_model",
]

DETECTORS = ("model", "rendered")
FINDERS = ("colour", "learned")

# Random numbers are drawn for this many frames at once (one Generator call per block).
_RNG_BLOCK = 256


@dataclass(frozen=True, slots=True)
class CameraIntrinsics:
    """Ideal pinhole intrinsics (MuJoCo's convention: ``fovy`` is the vertical field of view).

    width_px, height_px: image size [px] > 0. fovy_rad: vertical field of view [rad] in (0, pi).
    Derived: f_px = (height/2) / tan(fovy/2) focal length [px]; cx, cy = width/2, height/2
    principal point [px].
    """

    width_px: int
    height_px: int
    fovy_rad: float
    f_px: float = field(init=False)
    cx: float = field(init=False)
    cy: float = field(init=False)

    def __post_init__(self) -> None:
        positive("CameraIntrinsics", "width_px", self.width_px)
        positive("CameraIntrinsics", "height_px", self.height_px)
        fov = self.fovy_rad
        if not isinstance(fov, (int, float)) or not (0.0 < fov < math.pi):
            deg = math.degrees(fov) if isinstance(fov, (int, float)) else float("nan")
            raise ValueError(
                f"CameraIntrinsics.fovy_rad must be in (0, pi) rad = (0, 180) deg, "
                f"got {fov!r} ({deg:.6g} deg)"
            )
        object.__setattr__(self, "f_px", 0.5 * self.height_px / math.tan(0.5 * fov))
        object.__setattr__(self, "cx", 0.5 * self.width_px)
        object.__setattr__(self, "cy", 0.5 * self.height_px)

    @classmethod
    def from_model(cls, model: Any, camera_name: str = "gimbal") -> CameraIntrinsics:
        """Intrinsics of MuJoCo camera ``camera_name`` (``cam_fovy`` [deg], ``cam_resolution``)."""
        cam_id = _camera_id(model, camera_name)
        width, height = (int(x) for x in model.cam_resolution[cam_id])
        return cls(width, height, math.radians(float(model.cam_fovy[cam_id])))

    def project(self, point_w: Vec3, cam_pos_w: Vec3, R_wc: Mat3) -> tuple[float, float, float]:
        """Pixel (u, v) [px] and depth [m] along the optical axis of a world point.

        depth > 0 in front of the camera; for depth <= 0, u and v are NaN.
        """
        dx = point_w[0] - cam_pos_w[0]
        dy = point_w[1] - cam_pos_w[1]
        dz = point_w[2] - cam_pos_w[2]
        depth = -(R_wc[2] * dx + R_wc[5] * dy + R_wc[8] * dz)
        if depth <= 0.0:
            return math.nan, math.nan, depth
        k = self.f_px / depth
        xc = R_wc[0] * dx + R_wc[3] * dy + R_wc[6] * dz
        yc = R_wc[1] * dx + R_wc[4] * dy + R_wc[7] * dz
        return self.cx + k * xc, self.cy - k * yc, depth

    def project_array(
        self, points_w: np.ndarray, cam_pos_w: Vec3, R_wc: Mat3 | np.ndarray
    ) -> np.ndarray:
        """Vectorised :meth:`project`: ``(N, 3)`` world points -> ``(N, 3)`` of (u, v, depth).

        u, v are NaN where depth <= 0.
        """
        r = np.asarray(R_wc, dtype=float).reshape(3, 3)
        pc = (np.asarray(points_w, dtype=float) - np.asarray(cam_pos_w, dtype=float)) @ r
        depth = -pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(depth > 0.0, self.f_px / depth, np.nan)
        out = np.empty((pc.shape[0], 3))
        out[:, 0] = self.cx + k * pc[:, 0]
        out[:, 1] = self.cy - k * pc[:, 1]
        out[:, 2] = depth
        return out

    def ray_w(self, u_px: float, v_px: float, R_wc: Mat3) -> Vec3:
        """World direction of the ray through pixel (u, v): not normalised, camera-frame z = -1."""
        a = (u_px - self.cx) / self.f_px
        b = -(v_px - self.cy) / self.f_px
        return (
            R_wc[0] * a + R_wc[1] * b - R_wc[2],
            R_wc[3] * a + R_wc[4] * b - R_wc[5],
            R_wc[6] * a + R_wc[7] * b - R_wc[8],
        )


def _camera_id(model: Any, camera_name: str) -> int:
    try:
        return int(model.camera(camera_name).id)
    except KeyError:
        raise ValueError(f"MuJoCo model has no camera named {camera_name!r}") from None


def mount_offset_from_model(model: Any, camera_name: str = "gimbal") -> Vec3:
    """Camera position in its parent body's frame [m] (``model.cam_pos``), body FLU."""
    p = model.cam_pos[_camera_id(model, camera_name)]
    return (float(p[0]), float(p[1]), float(p[2]))


def target_radius_from_model(model: Any, site_name: str = "target_center") -> float:
    """Bounding-sphere radius of the target [m]: the size of site ``site_name``."""
    try:
        return float(model.site(site_name).size[0])
    except KeyError:
        raise ValueError(f"MuJoCo model has no site named {site_name!r}") from None


@dataclass(frozen=True, slots=True)
class BoxErrorParams:
    """Errors of the model detector's boxes that the target filter does not model
    (``[camera.errors]``, issue #25; all off by default: the paper's white noise).

    size_fraction: the 1-sigma of the box centre (each of u and v) and of its size grows by
    this fraction of the true box size [-] >= 0 (a detector's box jitters with the box: at
    0.05 a 40 px car jitters by 1 + 2 px). correlation_s: the noise is first-order
    Gauss-Markov with this time constant [s] >= 0, stationary at the same sigma (0: white,
    independent frame to frame). bias_px: 1-sigma of a constant box-centre bias per run,
    each of u and v [px] >= 0, drawn once from a stream of its own (a box drawn around the
    car's bright side, not its centre). The EKF keeps ``pixel_noise_px`` / ``size_noise_px``
    as its white measurement noise whatever these say.
    """

    size_fraction: float = field(
        default=0.0, metadata=key("-", "box noise 1-sigma grows by this fraction of the box size")
    )
    correlation_s: float = field(
        default=0.0, metadata=key("s", "box noise correlation time, Gauss-Markov (0: white)")
    )
    bias_px: float = field(
        default=0.0, metadata=key("px", "1-sigma of a constant box-centre bias per run")
    )

    def __post_init__(self) -> None:
        own = "camera.errors"
        for name in ("size_fraction", "correlation_s", "bias_px"):
            non_negative(own, name, getattr(self, name))

    @property
    def active(self) -> bool:
        """Whether any error is on (else the detector's arithmetic is the paper's)."""
        return self.size_fraction > 0.0 or self.correlation_s > 0.0 or self.bias_px > 0.0


@dataclass(frozen=True, slots=True)
class CameraParams:
    """Detector and gimbal parameters.

    rate_hz: frame rate [Hz] > 0 (capture must be called once per period 1/rate_hz).
    pixel_noise_px: Gaussian std of the box centre, each of u and v [px] >= 0 (0 = noise-free).
    size_noise_px: Gaussian std of the box size [px] >= 0 (0 = noise-free).
    miss_probability: chance a detectable target is not reported, in [0, 1).
    outlier_probability: chance a detection is replaced by a false one, uniformly placed in
    the image, with a plausible size (true size times 2^U(-1, 1)), in [0, 1).
    latency_s: delivery delay [s] >= 0, a whole multiple of the camera period.
    max_range_m: no detection beyond this camera-to-target distance [m] > 0.
    min_box_px: apparent sizes below this are not detected [px] >= 0.
    tilt_min_deg, tilt_max_deg: gimbal elevation limits [deg] in [-90, 90], min < max
    (negative = looking down). max_slew_rate_deg_s: gimbal slew limit per axis [deg/s] > 0
    (inf = unlimited); applied between consecutive captures.
    detector: ``"model"`` (this module: the truth projected, plus the noise above) or
    ``"rendered"`` (:mod:`standoff_mj.sensing.rendered`: the frame is rendered and searched;
    the noise, miss and outlier keys are then unused). render_width, render_height: size of
    the rendered frame [px] in [16, 4096] (the detections are mapped to the model camera's
    pixels whatever the size). image: ``[camera.image]``, what the sensor does to the
    rendered frame (:class:`standoff_mj.sensing.image_model.ImageModelParams`: noise, blur,
    anti-aliasing, gains, JPEG; the rendered detector only, all off by default). errors:
    ``[camera.errors]``, the model detector's box errors the filter does not model
    (:class:`BoxErrorParams`: size-proportional, correlated, biased; off by default).
    finder: the rendered detector's car finder, ``"colour"`` (the target's paint and glass,
    :mod:`standoff_mj.sensing.detector`; fast, blind to any other paint, fooled by clutter of
    the paint's hue) or ``"learned"`` (cars of any paint as a class,
    :mod:`standoff_mj.sensing.learned`; needs onnxruntime). finder_weights: the learned
    finder's ONNX file ("": ``models/detector/cars.onnx``). finder_threshold: its heat-map
    score a car needs, in (0, 1). max_box_ratio: a rendered detector's box larger than this
    many times the size the target car would have standing on the ground where the box's
    ray meets it is not a car (a facade, a roof, a car merged with one); 0 or >= 1 (0: no
    check; 2 leaves room for a van of 1.35x and the learned finder's +8 % size bias).
    window_px: the rendered detector's window [render px]: 0 (the default) renders every
    frame whole; otherwise, while the last frame found a box, only a square of this side
    around the aim's image is rendered and searched (an integer in [16, min(render_width,
    render_height)]; the whole frame instead when the box was over half of it, or when
    the window's search finds no box or one touching its edge). full_frame_every: while
    windowed, every N-th frame is rendered whole anyway (look-alikes outside the window;
    an integer >= 1).
    """

    rate_hz: float = field(
        default=25.0, metadata=key("Hz", "frame rate of the gimbal camera")
    )  # 40 ms: a whole number of 4 ms inner-loop ticks
    pixel_noise_px: float = field(
        default=1.0, metadata=key("px", "1-sigma noise of the box centre")
    )
    size_noise_px: float = field(default=1.0, metadata=key("px", "1-sigma noise of the box size"))
    miss_probability: float = field(
        default=0.05, metadata=key("-", "probability that a visible target is not detected")
    )
    outlier_probability: float = field(
        default=0.0, metadata=key("-", "probability of a false detection anywhere in the frame")
    )
    latency_s: float = field(default=0.0, metadata=key("s", "detection latency (whole frames)"))
    max_range_m: float = field(default=2500.0, metadata=key("m", "no detection beyond this range"))
    min_box_px: float = field(default=3.0, metadata=key("px", "no detection of a smaller box"))
    tilt_min_deg: float = field(
        default=-90.0, metadata=key("deg", "gimbal tilt lower limit (negative: down)")
    )
    tilt_max_deg: float = field(default=20.0, metadata=key("deg", "gimbal tilt upper limit"))
    max_slew_rate_deg_s: float = field(
        default=math.inf, metadata=key("deg/s", "gimbal slew-rate limit (inf: none)")
    )
    detector: str = field(
        default="model",
        metadata=key("", "'model' (truth projected + noise) or 'rendered' (frames searched)"),
    )
    render_width: int = field(
        default=320, metadata=key("px", "rendered frame width (rendered detector)")
    )
    render_height: int = field(
        default=240, metadata=key("px", "rendered frame height (rendered detector)")
    )
    image: ImageModelParams = field(default_factory=ImageModelParams)
    errors: BoxErrorParams = field(default_factory=BoxErrorParams)
    finder: str = field(
        default="colour",
        metadata=key(
            "", "rendered detector's car finder: 'colour' (the target's paint) or 'learned'"
        ),
    )
    finder_weights: str = field(
        default="", metadata=key("", "learned finder's ONNX file ('': the shipped one)")
    )
    finder_threshold: float = field(
        default=0.5, metadata=key("-", "learned finder's heat-map score a car needs, (0, 1)")
    )
    max_box_ratio: float = field(
        default=2.0,
        metadata=key("-", "rendered box over this times a ground car's size on its ray: none"),
    )
    window_px: int = field(
        default=0,
        metadata=key("px", "while tracking, render only a window of this side (0: whole frames)"),
    )
    full_frame_every: int = field(
        default=10, metadata=key("-", "while windowed, every N-th frame is rendered whole")
    )

    def __post_init__(self) -> None:
        own = "CameraParams"
        if self.detector not in DETECTORS:
            raise ValueError(
                f"{own}.detector must be one of {', '.join(DETECTORS)}, got {self.detector!r}"
            )
        if self.finder not in FINDERS:
            raise ValueError(
                f"{own}.finder must be one of {', '.join(FINDERS)}, got {self.finder!r}"
            )
        if not isinstance(self.finder_weights, str):
            raise ValueError(f"{own}.finder_weights must be a path string, got "
                             f"{self.finder_weights!r}")  # fmt: skip
        r = self.max_box_ratio
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not (r == 0 or r >= 1.0):
            raise ValueError(f"{own}.max_box_ratio must be 0 (no check) or >= 1, got {r!r}")
        th = self.finder_threshold
        if isinstance(th, bool) or not isinstance(th, (int, float)) or not 0.0 < th < 1.0:
            raise ValueError(f"{own}.finder_threshold must be in (0, 1), got {th!r}")
        for name in ("render_width", "render_height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not (16 <= v <= 4096):
                raise ValueError(f"{own}.{name} must be an integer in [16, 4096] px, got {v!r}")
        w = self.window_px
        side = min(self.render_width, self.render_height)
        if isinstance(w, bool) or not isinstance(w, int) or not (w == 0 or 16 <= w <= side):
            raise ValueError(
                f"{own}.window_px must be 0 or an integer in [16, {side}] px (the render's "
                f"smaller side), got {w!r}"
            )
        n = self.full_frame_every
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"{own}.full_frame_every must be an integer >= 1, got {n!r}")
        positive(own, "rate_hz", self.rate_hz)
        if not isinstance(self.image, ImageModelParams):
            raise ValueError(f"{own}.image must be an ImageModelParams, got {self.image!r}")
        if not isinstance(self.errors, BoxErrorParams):
            raise ValueError(f"{own}.errors must be a BoxErrorParams, got {self.errors!r}")
        if self.image.exposure_s >= 1.0 / self.rate_hz:
            raise ValueError(
                f"{own}.image.exposure_s must be below the camera period "
                f"{1.0 / self.rate_hz:.6g} s, got {self.image.exposure_s!r}"
            )
        non_negative(own, "pixel_noise_px", self.pixel_noise_px)
        non_negative(own, "size_noise_px", self.size_noise_px)
        probability(own, "miss_probability", self.miss_probability)
        probability(own, "outlier_probability", self.outlier_probability)
        non_negative(own, "latency_s", self.latency_s)
        frames = self.latency_s * self.rate_hz
        if abs(frames - round(frames)) > 1e-9 * max(1.0, frames):
            raise ValueError(
                f"CameraParams.latency_s must be a whole multiple of the camera period "
                f"{1.0 / self.rate_hz:.6g} s, got {self.latency_s!r}"
            )
        positive(own, "max_range_m", self.max_range_m)
        non_negative(own, "min_box_px", self.min_box_px)
        for name in ("tilt_min_deg", "tilt_max_deg"):
            val = getattr(self, name)
            if not isinstance(val, (int, float)) or not (-90.0 <= val <= 90.0):
                raise ValueError(f"{own}.{name} must be in [-90, 90] deg, got {val!r}")
        if self.tilt_min_deg >= self.tilt_max_deg:
            raise ValueError(
                f"{own}.tilt_min_deg must be < tilt_max_deg = {self.tilt_max_deg!r}, "
                f"got {self.tilt_min_deg!r}"
            )
        slew = self.max_slew_rate_deg_s
        if not isinstance(slew, (int, float)) or math.isnan(slew) or slew <= 0:
            raise ValueError(f"{own}.max_slew_rate_deg_s must be > 0 (inf allowed), got {slew!r}")

    @property
    def period_s(self) -> float:
        """Camera period [s]."""
        return 1.0 / self.rate_hz

    @property
    def latency_frames(self) -> int:
        """Latency in whole camera periods."""
        return round(self.latency_s * self.rate_hz)


class Gimbal:
    """Two-axis stabilised gimbal: orientation set by pan and tilt only, not by body attitude.

    pan: azimuth of the optical axis about world +z, from +x [rad] (attribute).
    tilt: elevation of the optical axis [rad] (negative = looking down; attribute), limited to
    [tilt_min_rad, tilt_max_rad]. max_slew_rate_rad_s: per-axis rate limit [rad/s] (inf = none).
    """

    __slots__ = (
        "tilt_min_rad",
        "tilt_max_rad",
        "max_slew_rate_rad_s",
        "_pan0",
        "_tilt0",
        "pan",
        "tilt",
        "_R_wc",
    )

    def __init__(
        self,
        tilt_min_rad: float = -0.5 * math.pi,
        tilt_max_rad: float = math.radians(20.0),
        max_slew_rate_rad_s: float = math.inf,
        pan: float = 0.0,
        tilt: float = 0.0,
    ) -> None:
        if not (-0.5 * math.pi - 1e-12 <= tilt_min_rad < tilt_max_rad <= 0.5 * math.pi + 1e-12):
            raise ValueError(
                f"Gimbal tilt limits must satisfy -pi/2 <= tilt_min_rad < tilt_max_rad <= pi/2, "
                f"got tilt_min_rad={tilt_min_rad!r}, tilt_max_rad={tilt_max_rad!r}"
            )
        if math.isnan(max_slew_rate_rad_s) or max_slew_rate_rad_s <= 0:
            raise ValueError(f"Gimbal.max_slew_rate_rad_s must be > 0, got {max_slew_rate_rad_s!r}")
        self.tilt_min_rad = tilt_min_rad
        self.tilt_max_rad = tilt_max_rad
        self.max_slew_rate_rad_s = max_slew_rate_rad_s
        self._pan0 = pan
        self._tilt0 = min(max(tilt, tilt_min_rad), tilt_max_rad)
        self.reset()

    def reset(self) -> None:
        """Back to the initial pan and tilt."""
        self.pan = self._pan0
        self.tilt = self._tilt0
        self._update_rotation()

    def point(self, mount_pos_w: Vec3, aim_w: Vec3, dt: float | None = None) -> None:
        """Turn towards ``aim_w`` [m, world] from ``mount_pos_w`` [m, world].

        Tilt is clamped to its limits; with ``dt`` [s] given, each axis moves at most
        max_slew_rate_rad_s * dt (pan the short way round). Aiming straight up or down keeps
        the current pan.
        """
        dx = aim_w[0] - mount_pos_w[0]
        dy = aim_w[1] - mount_pos_w[1]
        dz = aim_w[2] - mount_pos_w[2]
        horiz = math.hypot(dx, dy)
        pan = math.atan2(dy, dx) if horiz > 1e-9 else self.pan
        tilt = math.atan2(dz, horiz)
        tilt = min(max(tilt, self.tilt_min_rad), self.tilt_max_rad)
        if dt is not None and self.max_slew_rate_rad_s != math.inf:
            step = self.max_slew_rate_rad_s * dt
            dpan = wrap_angle(pan - self.pan)
            pan = self.pan + min(max(dpan, -step), step)
            tilt = self.tilt + min(max(tilt - self.tilt, -step), step)
        self.pan = wrap_angle(pan)
        self.tilt = tilt
        self._update_rotation()

    def rotation_wc(self) -> Mat3:
        """Camera orientation R_wc (row-major 9-tuple, columns = camera x, y, z in world)."""
        return self._R_wc

    def _update_rotation(self) -> None:
        self._R_wc = rotation_pan_tilt(self.pan, self.tilt)


def rotation_pan_tilt(pan: float, tilt: float) -> Mat3:
    """R_wc of a camera at azimuth ``pan`` and elevation ``tilt`` [rad] (row-major)."""
    ca, sa = math.cos(pan), math.sin(pan)
    ce, se = math.cos(tilt), math.sin(tilt)
    # forward f = (ce ca, ce sa, se); x = (sa, -ca, 0) (right, horizontal); z = -f;
    # y = z cross x = (-se ca, -se sa, ce) (up).
    return (sa, -se * ca, -ce * ca, -ca, -se * sa, -ce * sa, 0.0, ce, -se)


_I9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


class CameraPose:
    """The camera's pose errors and the pose it reports, for :class:`Camera`.

    gimbal: :class:`~standoff_mj.sensing.profiles.GimbalSpec`. rangefinder:
    :class:`~standoff_mj.sensing.profiles.RangefinderSpec` or None. navigator: the
    vehicle's own-state estimator (``estimate()`` -> VehicleState) or None (the reported
    pose then starts from the true vehicle state). rng: its own Generator (the
    misalignment is drawn from it at construction, fixed for the run).

    The true camera orientation is ``Exp(dtheta) Exp(-omega_w lag) R(pan, tilt) R_mis``:
    the gimbal is pointed through the navigator's attitude, so its attitude error dtheta
    (world) turns the camera; the stabiliser lags the body rate omega by ``lag``; the
    actual pan/tilt follow the command with the pointing time constant; R_mis is the
    mounting misalignment (camera frame). The reported pose: the estimated camera
    position and R(pan, tilt) from the encoders (noise, quantum), both carried forward by
    the camera/IMU time offset, with the stabiliser's lag rotation: the encoders read the
    actual joint angles, so the lag is measured, not a pose error (counting it as one
    put an unknown 1-2 Hz pointing jitter of 1.2 mrad, body rate 0.23 rad/s x 5 ms, into
    the target EKF, whose velocity took a 0.08 m/s vertical bias from it; see
    docs/sensors-and-navigation.md). Each detection carries the covariance of the reported
    pose's error as the navigator's live covariance gives it (:meth:`pose_covariance`).
    """

    def __init__(self, gimbal, rangefinder, navigator, rng: np.random.Generator) -> None:
        self.spec = gimbal
        self.rangefinder = rangefinder if rangefinder is not None and rangefinder.enabled else None
        self.navigator = navigator
        self._rng = rng
        m = rng.standard_normal(3) * gimbal.misalignment_rad
        # None for an exact mount (the error-free path gives the ideal camera's bits); else
        # the row-major 9-tuple (pose_kernel.rotvec_mat, the kernels' own Rodrigues).
        self.R_mis = pose_kernel.rotvec_mat(*m.tolist()) if gimbal.misalignment_rad > 0.0 else None
        self._k = pose_kernel.compiled()
        q = gimbal.encoder_resolution_rad
        self.white_var = gimbal.encoder_noise_rad**2 + q * q / 12.0
        self.reset()

    def reset(self) -> None:
        """Forget the pointing state."""
        self._pan: float | None = None
        self._tilt = 0.0
        self._pan_rate = 0.0
        self._tilt_rate = 0.0

    def estimated(self, vehicle: VehicleState) -> VehicleState:
        """The vehicle state the camera system believes (the navigator's, or the truth)."""
        nav = self.navigator
        return vehicle if nav is None else nav.estimate()

    def follow(self, pan_cmd: float, tilt_cmd: float, dt: float | None) -> tuple[float, float]:
        """Actual pan, tilt [rad] after a first-order lag towards the command."""
        tau = self.spec.slew_time_constant_s
        if self._pan is None or dt is None or tau <= 0.0:
            pan, tilt = pan_cmd, tilt_cmd
        else:
            a = 1.0 - math.exp(-dt / tau)
            pan = wrap_angle(self._pan + a * wrap_angle(pan_cmd - self._pan))
            tilt = self._tilt + a * (tilt_cmd - self._tilt)
        if self._pan is not None and dt:
            self._pan_rate = wrap_angle(pan - self._pan) / dt
            self._tilt_rate = (tilt - self._tilt) / dt
        self._pan, self._tilt = pan, tilt
        return pan, tilt

    def true_rotation(self, pan: float, tilt: float, vehicle: VehicleState,
                      est: VehicleState) -> Mat3:  # fmt: skip
        """The camera's true R_wc (see the class docstring;
        :func:`standoff_mj.sensing.pose_kernel.true_rotation`, compiled)."""
        lag = self.spec.stabilisation_lag_s
        exact_att = est.quat_wb == vehicle.quat_wb
        mis = self.R_mis
        if mis is None and lag <= 0.0 and exact_att:
            return rotation_pan_tilt(pan, tilt)
        has_mis = mis is not None
        return self._k.true_rotation(rotation_pan_tilt(pan, tilt), mis if has_mis else _I9,
                                     has_mis, tuple(vehicle.quat_wb), tuple(vehicle.rate_b),
                                     lag, tuple(est.quat_wb), exact_att)  # fmt: skip

    def reported(self, pan: float, tilt: float, cam_est: Vec3, est: VehicleState,
                 vehicle: VehicleState | None = None):  # fmt: skip
        """(camera position [m], R_wc, white pointing variance [rad^2]) as reported; the
        stabiliser's lag rotation (from the true ``vehicle`` rate) is in the encoder
        reading."""
        g = self.spec
        n = self._rng.standard_normal(2) * g.encoder_noise_rad
        dto = g.time_offset_s
        pe = pan + n[0] + self._pan_rate * dto
        te = tilt + n[1] + self._tilt_rate * dto
        q = g.encoder_resolution_rad
        if q > 0.0:
            pe, te = round(pe / q) * q, round(te / q) * q
        v = est.velocity_w
        cam = (cam_est[0] + v[0] * dto, cam_est[1] + v[1] * dto, cam_est[2] + v[2] * dto)
        R = rotation_pan_tilt(pe, te)
        lag = g.stabilisation_lag_s
        if lag > 0.0 and vehicle is not None:
            R = self._k.reported_rotation(R, tuple(vehicle.quat_wb), tuple(vehicle.rate_b), lag)
        return cam, R, self.white_var

    def pose_covariance(self) -> tuple[float, ...] | None:
        """Covariance of the reported pose's error [b_c (m), b_phi (rad)], world, row-major
        36-tuple: the navigator's live position and attitude blocks (b = estimate - truth,
        so the same matrix); the mounting misalignment is NOT in it: it is constant in the
        camera frame, so the target EKF carries it as camera-frame states of its own
        (``ekf.pose_misalignment_std_rad``; a world-frame figure had to let the state wander
        as the gimbal turned, which made the filter cautious); None without a
        navigator that has a covariance. Position and attitude blocks only (their
        cross-covariance is left out: the target EKF carries them as two Gauss-Markov
        blocks with their own time constants)."""
        nav = self.navigator
        if nav is None or not hasattr(nav, "covariance"):
            return None
        P = nav.covariance()
        C = np.zeros((6, 6))
        C[:3, :3] = P[0:3, 0:3]
        C[3:, 3:] = P[6:9, 6:9]
        return tuple(C.ravel().tolist())

    def nav_error(self):
        """The navigator's :class:`~standoff_mj.signals.NavErrorModel` since the previous
        detection (its ``take_error_model``; the mark moves to now), or None without one.
        Called once per detection, so consecutive detections chain."""
        nav = self.navigator
        if nav is None or not hasattr(nav, "take_error_model"):
            return None
        return nav.take_error_model()

    def range(self, cam: Vec3, R: Mat3, target: Vec3, radius: float) -> float:
        """Rangefinder return [m] along the true optical axis, NaN if none."""
        rf = self.rangefinder
        if rf is None:
            return math.nan
        z = self._rng.standard_normal()
        d = (target[0] - cam[0], target[1] - cam[1], target[2] - cam[2])
        along = -(R[2] * d[0] + R[5] * d[1] + R[8] * d[2])
        rho = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        off2 = rho * rho - along * along
        if along <= 0.0 or rho > rf.max_range_m or off2 > radius * radius:
            return math.nan
        return rho + rf.noise_m * z


class Camera:
    """Box detector on a stabilised gimbal mounted on the vehicle.

    Call :meth:`capture` once per camera period (``params.period_s``). ``line_of_sight``
    (optional): a ``los(cam_pos_w, target_w) -> bool`` occlusion test; without it nothing
    hides the target. Give the camera its own
    ``numpy.random.Generator`` (e.g. spawned from a SeedSequence): it draws its random numbers
    in blocks of 256 frames, a fixed number per frame whatever happens, so a given seed always
    gives the same detection sequence.
    """

    def __init__(
        self,
        intrinsics: CameraIntrinsics,
        params: CameraParams,
        mount_offset_b: Vec3,
        target_radius_m: float,
        rng: np.random.Generator,
        line_of_sight: Any = None,
        pose: CameraPose | None = None,
        look_alikes: Any = (),
    ) -> None:
        positive("Camera", "target_radius_m", target_radius_m)
        # Optional look-alike cars: ``(centre(t) -> Vec3 [m, world], los)`` pairs, ``los`` a
        # line-of-sight test as above (or None). With them the detector reports, as the
        # rendered one does, the visible car nearest the image centre (the aim point).
        self.look_alikes = tuple(look_alikes)
        # Optional occlusion test, ``los(cam_pos_w, target_w) -> bool`` (e.g.
        # sensing.occlusion.LineOfSight); None: the sky is clear (no test, same draws).
        self.line_of_sight = line_of_sight
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"Camera.rng must be a numpy.random.Generator, got {rng!r}")
        self.intrinsics = intrinsics
        self.params = params
        self.mount_offset_b: Vec3 = (
            float(mount_offset_b[0]),
            float(mount_offset_b[1]),
            float(mount_offset_b[2]),
        )
        self.target_radius_m = float(target_radius_m)
        self.pose = pose
        self.gimbal = Gimbal(
            math.radians(params.tilt_min_deg),
            math.radians(params.tilt_max_deg),
            math.radians(params.max_slew_rate_deg_s),
        )
        self._rng = rng
        self._normals: list[list[float]] = []
        self._uniforms: list[list[float]] = []
        self._i_rng = _RNG_BLOCK
        err = params.errors
        self._err = err if err.active else None
        if self._err is not None:
            # Per frame: e <- a e + sqrt(1 - a^2) n (unit variance, stationary); a = 0 white.
            tau = err.correlation_s
            self._gm_a = math.exp(-params.period_s / tau) if tau > 0.0 else 0.0
            self._gm_b = math.sqrt(1.0 - self._gm_a * self._gm_a)
            self._gm: list[float] | None = None
            # The bias from a child stream: the camera's own draws stay where they were.
            (bias_rng,) = rng.spawn(1)
            b = bias_rng.standard_normal(2) * err.bias_px
            self._bias = (float(b[0]), float(b[1]))
        n = params.latency_frames
        self._ring: list[Detection | None] = [None] * (n + 1)
        self.reset()

    @property
    def period_s(self) -> float:
        """Camera period [s]."""
        return self.params.period_s

    @property
    def cam_pos_w(self) -> Vec3:
        """Camera centre at the latest capture, world ENU [m]."""
        return self._cam_pos_w

    def reset(self) -> None:
        """Clear the latency buffer and re-centre the gimbal (the random stream continues)."""
        self.gimbal.reset()
        if self.pose is not None:
            self.pose.reset()
        self._t_last: float | None = None
        self._k = 0
        for i in range(len(self._ring)):
            self._ring[i] = None
        self._cam_pos_w: Vec3 = (0.0, 0.0, 0.0)

    log_columns = {"gimbal": (2,)}

    @property
    def rate_hz(self) -> float:
        """Capture rate [Hz] (``camera.rate_hz``)."""
        return self.params.rate_hz

    def log_row(self, t: float) -> tuple[float, float]:
        """Gimbal pan (azimuth) and tilt (elevation) [rad] for the log."""
        g = self.gimbal
        return (g.pan, g.tilt)

    def capture(
        self, t: float, vehicle: VehicleState, aim_w: Vec3, target_center_w: Vec3
    ) -> Detection | None:
        """:meth:`capture_pose` from a vehicle state (the :class:`Sensor` contract); with a
        :class:`CameraPose`, :meth:`capture_real` (pose errors, reported pose estimated)."""
        if self.pose is not None:
            return self.capture_real(t, vehicle, aim_w, target_center_w)
        return self.capture_pose(
            t, vehicle.position_w, quat_to_mat(vehicle.quat_wb), aim_w, target_center_w
        )

    def capture_pose(
        self,
        t: float,
        body_pos_w: Vec3,
        R_wb: Mat3,
        aim_w: Vec3,
        target_center_w: Vec3,
    ) -> Detection | None:
        """Capture a frame at time ``t`` [s] and return the detection due now, if any.

        body_pos_w: vehicle CoM [m, world]. R_wb: body-to-world rotation (row-major 9-tuple).
        aim_w: point the gimbal is aimed at (the current target estimate) [m, world].
        target_center_w: true target centre (``target_center`` site) [m, world].
        Returns the detection captured ``latency_frames`` calls ago (None if that frame had
        none), with its own capture time and pose.
        """
        o = self.mount_offset_b
        cam = (
            body_pos_w[0] + R_wb[0] * o[0] + R_wb[1] * o[1] + R_wb[2] * o[2],
            body_pos_w[1] + R_wb[3] * o[0] + R_wb[4] * o[1] + R_wb[5] * o[2],
            body_pos_w[2] + R_wb[6] * o[0] + R_wb[7] * o[1] + R_wb[8] * o[2],
        )
        self._cam_pos_w = cam
        dt = None if self._t_last is None else t - self._t_last
        self._t_last = t
        self.gimbal.point(cam, aim_w, dt)
        return self._delayed(self._detect(t, cam, self.gimbal.rotation_wc(), target_center_w))

    def _delayed(self, det: Detection | None) -> Detection | None:
        """The detection captured ``latency_frames`` calls ago (``det`` without latency)."""
        ring = self._ring
        if len(ring) == 1:
            return det
        n = len(ring)
        k = self._k
        ring[k % n] = det
        self._k = k + 1
        # The slot written next holds the frame captured latency_frames calls ago.
        return ring[(k + 1) % n]

    def capture_real(
        self, t: float, vehicle: VehicleState, aim_w: Vec3, target_center_w: Vec3
    ) -> Detection | None:
        """A frame with the pose errors of :class:`CameraPose`: the image from the true
        camera pose, the detection carrying the reported (estimated) pose."""
        pose = self.pose
        est = pose.estimated(vehicle)
        o = self.mount_offset_b
        cam_true = rotate_offset(vehicle.position_w, quat_to_mat(vehicle.quat_wb), o)
        cam_est = rotate_offset(est.position_w, quat_to_mat(est.quat_wb), o)
        self._cam_pos_w = cam_est
        dt = None if self._t_last is None else t - self._t_last
        self._t_last = t
        self.gimbal.point(cam_est, aim_w, dt)
        pan, tilt = pose.follow(self.gimbal.pan, self.gimbal.tilt, dt)
        R_true = pose.true_rotation(pan, tilt, vehicle, est)
        det = self._detect(t, cam_true, R_true, target_center_w)
        cam_rep, R_rep, var = pose.reported(pan, tilt, cam_est, est, vehicle)
        rng_m = pose.range(cam_true, R_true, target_center_w, self.target_radius_m)
        if det is not None:
            # The other blobs of the frame share its pose and its pose error model: any of
            # them may be the one the association feeds to the filter.
            cov, ne = pose.pose_covariance(), pose.nav_error()
            others = tuple(Detection(o.t_capture, o.u_px, o.v_px, o.size_px, cam_rep, R_rep,
                                     o.is_outlier, math.nan, var, cov, nav_error=ne)
                           for o in det.others)  # fmt: skip
            det = Detection(det.t_capture, det.u_px, det.v_px, det.size_px, cam_rep, R_rep,
                            det.is_outlier, rng_m, var, cov,
                            others=others, nav_error=ne)  # fmt: skip
        return self._delayed(det)

    def _draw(self) -> tuple[list[float], list[float]]:
        if self._i_rng >= _RNG_BLOCK:
            self._normals = self._rng.standard_normal((_RNG_BLOCK, 3)).tolist()
            self._uniforms = self._rng.random((_RNG_BLOCK, 5)).tolist()
            self._i_rng = 0
        i = self._i_rng
        self._i_rng = i + 1
        nrm = self._normals[i]
        if self._err is not None:
            # The frame's unit normals through the Gauss-Markov process (one step a frame,
            # detected or not), from its stationary distribution at the first frame.
            e = self._gm
            a, b = self._gm_a, self._gm_b
            e = list(nrm) if e is None else [a * x + b * n for x, n in zip(e, nrm, strict=True)]
            self._gm = nrm = e
        return nrm, self._uniforms[i]

    def _box(self, t: float, u: float, v: float, s_true: float, nrm, cam: Vec3, R: Mat3,
             wrong: bool) -> Detection | None:  # fmt: skip
        """The noisy box of a car seen at (u, v) [px] with true size ``s_true`` [px]."""
        p = self.params
        err = self._err
        if err is None:  # the paper's white noise
            size = s_true + p.size_noise_px * nrm[2]
            if size <= 0.0:  # a box cannot have a non-positive size (~10-sigma at 2500 m)
                return None
            return Detection(
                t, u + p.pixel_noise_px * nrm[0], v + p.pixel_noise_px * nrm[1], size, cam, R,
                wrong,
            )  # fmt: skip
        grow = err.size_fraction * s_true
        size = s_true + (p.size_noise_px + grow) * nrm[2]
        if size <= 0.0:
            return None
        sig = p.pixel_noise_px + grow
        bu, bv = self._bias
        return Detection(t, u + bu + sig * nrm[0], v + bv + sig * nrm[1], size, cam, R, wrong)

    def _detect(self, t: float, cam: Vec3, R: Mat3, target: Vec3) -> Detection | None:
        if self.look_alikes:
            return self._detect_among(t, cam, R, target)
        nrm, uni = self._draw()
        p = self.params
        intr = self.intrinsics
        f = intr.f_px
        dx, dy, dz = target[0] - cam[0], target[1] - cam[1], target[2] - cam[2]
        depth = -(R[2] * dx + R[5] * dy + R[8] * dz)
        rho = math.sqrt(dx * dx + dy * dy + dz * dz)
        if depth <= 0.0 or rho > p.max_range_m:
            return None
        s_true = 2.0 * f * self.target_radius_m / rho
        k = f / depth
        u = intr.cx + k * (R[0] * dx + R[3] * dy + R[6] * dz)
        v = intr.cy - k * (R[1] * dx + R[4] * dy + R[7] * dz)
        if not (0.0 <= u < intr.width_px and 0.0 <= v < intr.height_px):
            return None
        if s_true < p.min_box_px or uni[0] < p.miss_probability:
            return None
        los = self.line_of_sight
        if los is not None and not los(cam, target):
            return None
        if uni[1] < p.outlier_probability:
            size = max(s_true * 2.0 ** (2.0 * uni[4] - 1.0), p.min_box_px)
            return Detection(t, uni[2] * intr.width_px, uni[3] * intr.height_px, size, cam, R, True)
        return self._box(t, u, v, s_true, nrm, cam, R, False)

    def _seen(self, cam: Vec3, R: Mat3, point: Vec3, los: Any):
        """(u, v, true size) [px] of a car centre at ``point`` if detectable, else None."""
        p = self.params
        intr = self.intrinsics
        dx, dy, dz = point[0] - cam[0], point[1] - cam[1], point[2] - cam[2]
        depth = -(R[2] * dx + R[5] * dy + R[8] * dz)
        rho = math.sqrt(dx * dx + dy * dy + dz * dz)
        if depth <= 0.0 or rho > p.max_range_m:
            return None
        s_true = 2.0 * intr.f_px * self.target_radius_m / rho
        k = intr.f_px / depth
        u = intr.cx + k * (R[0] * dx + R[3] * dy + R[6] * dz)
        v = intr.cy - k * (R[1] * dx + R[4] * dy + R[7] * dz)
        if not (0.0 <= u < intr.width_px and 0.0 <= v < intr.height_px) or s_true < p.min_box_px:
            return None
        if los is not None and not los(cam, point):
            return None
        return u, v, s_true

    def _detect_among(self, t: float, cam: Vec3, R: Mat3, target: Vec3) -> Detection | None:
        """The model detector among look-alikes: the same draws per frame as :meth:`_detect`;
        the visible car nearest the image centre is reported (``is_outlier`` if it is not
        the target); a miss draw blinds the frame."""
        nrm, uni = self._draw()
        p = self.params
        intr = self.intrinsics
        if uni[0] < p.miss_probability:
            return None
        best, best_d2, wrong = self._seen(cam, R, target, self.line_of_sight), math.inf, False
        if best is not None:
            best_d2 = (best[0] - intr.cx) ** 2 + (best[1] - intr.cy) ** 2
        for centre, los in self.look_alikes:
            c = self._seen(cam, R, centre(t), los)
            if c is not None:
                d2 = (c[0] - intr.cx) ** 2 + (c[1] - intr.cy) ** 2
                if d2 < best_d2:
                    best, best_d2, wrong = c, d2, True
        if best is None:
            return None
        u, v, s_true = best
        if uni[1] < p.outlier_probability:
            size = max(s_true * 2.0 ** (2.0 * uni[4] - 1.0), p.min_box_px)
            return Detection(t, uni[2] * intr.width_px, uni[3] * intr.height_px, size, cam, R, True)
        return self._box(t, u, v, s_true, nrm, cam, R, wrong)


def camera_pose(sensors, navigator, rng: np.random.Generator) -> CameraPose | None:
    """The :class:`CameraPose` of a ``[sensors]`` section (None when the pose is exact:
    ideal gimbal, no rangefinder, no navigator)."""
    if navigator is None and sensors.gimbal.ideal and not sensors.rangefinder.enabled:
        return None
    return CameraPose(sensors.gimbal, sensors.rangefinder, navigator, rng)


def rotate_offset(p_w: Vec3, R_wb: Mat3, o_b: Vec3) -> Vec3:
    """``p_w + R_wb o_b`` [m, world]: a body-fixed point's world position."""
    return (
        p_w[0] + R_wb[0] * o_b[0] + R_wb[1] * o_b[1] + R_wb[2] * o_b[2],
        p_w[1] + R_wb[3] * o_b[0] + R_wb[4] * o_b[1] + R_wb[5] * o_b[2],
        p_w[2] + R_wb[6] * o_b[0] + R_wb[7] * o_b[1] + R_wb[8] * o_b[2],
    )


def back_project_to_plane(
    detection: Detection, intrinsics: CameraIntrinsics, plane_z: float
) -> Vec3 | None:
    """World point [m] where the ray through the box centre meets the plane z = plane_z [m].

    Returns None when the ray is parallel to the plane or meets it behind the camera (e.g. a
    ray at or above the horizon for a plane below the camera).
    """
    d = intrinsics.ray_w(detection.u_px, detection.v_px, detection.R_wc)
    c = detection.cam_pos_w
    lam = ray_plane_distance(c[2], d[2], plane_z)
    if lam is None:
        return None
    return (c[0] + lam * d[0], c[1] + lam * d[1], plane_z)
