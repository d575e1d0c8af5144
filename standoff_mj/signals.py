"""Signals passed between the blocks of the closed loop (frozen; unit and frame on every field).

The data flow, and the signal on each arrow::

    target motion --TargetState--> sensor --Detection--> estimator --TargetEstimate-->
    guidance --VelocitySetpoint--> flight controller --rotor thrusts [N]--> physics
    physics --VehicleState--> (sensor, guidance, flight controller)

plus :class:`VehicleConstants`, the vehicle's physical constants that physics reads from
the MJCF and the flight controller needs.

Every block module imports its inputs and outputs from here, so no layer imports
another layer for a type. Frames: ``_w`` world ENU (z up), ``_b`` body FLU, ``_c``
camera (MuJoCo's: x right, y up, looking along -z); quaternions wxyz.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from standoff_mj.frames import Mat3, Quat, Vec3
from standoff_mj.validate import non_negative, positive

__all__ = [
    "TargetState",
    "Detection",
    "NavErrorModel",
    "TrackStatus",
    "TargetEstimate",
    "VehicleState",
    "VelocitySetpoint",
    "VehicleConstants",
    "Frame",
    "extrapolate",
]


class TrackStatus(str, enum.Enum):
    """State of a target track; compares equal to its name (``TrackStatus.TRACKING == "tracking"``).

    ``code`` is the integer written to the log's ``track_status`` column.
    """

    SEARCHING = "searching"  # no detection yet: the estimate is the cue
    TRACKING = "tracking"
    COASTING = "coasting"  # predicting through missing detections
    LOST = "lost"
    TRUTH = "truth"  # not an estimate: the target's true state

    @property
    def code(self) -> int:
        """Log code: 0 searching, 1 tracking, 2 coasting, 3 lost, -1 truth."""
        return _TRACK_CODES[self]

    @classmethod
    def from_code(cls, code: int) -> TrackStatus:
        """The status of a log code (see :attr:`code`)."""
        return _TRACK_BY_CODE[int(code)]


_TRACK_CODES = {
    TrackStatus.SEARCHING: 0,
    TrackStatus.TRACKING: 1,
    TrackStatus.COASTING: 2,
    TrackStatus.LOST: 3,
    TrackStatus.TRUTH: -1,
}
_TRACK_BY_CODE = {v: k for k, v in _TRACK_CODES.items()}


@dataclass(frozen=True, slots=True)
class TargetState:
    """Kinematic state of the target at one instant.

    t: time [s]. position_w: target body origin (base, on the ground), world ENU [m].
    velocity_w: world ENU [m/s]. accel_w: world ENU [m/s^2].
    yaw: heading of the horizontal velocity [rad, from +x towards +y]; kept when stopped.
    """

    t: float
    position_w: Vec3
    velocity_w: Vec3
    accel_w: Vec3
    yaw: float


@dataclass(frozen=True, slots=True, eq=False)
class NavErrorModel:
    """A navigator's error e = truth - estimate as a linear model between two instants.

    t: time of this model [s]. t_prev: time of the previous model from the same navigator
    [s] (NaN: none). n: number of error states. covariance: cov(e(t)), (n, n).
    transition: A with e(t) = A e(t_prev) + w, w independent of e(t_prev), (n, n) (so
    cov(w) = covariance - A cov(e(t_prev)) A^T). Both are read-only float64 arrays (the
    529 numbers of a 23-state navigator cost ~50 us a frame as tuples, out and back); the
    model compares by identity. position_index, attitude_index: first of the 3 position
    [m, world] and 3 attitude [rad, world, R_true = Exp(e) R_est] error components.
    """

    t: float
    t_prev: float
    n: int
    covariance: np.ndarray
    transition: np.ndarray
    position_index: int = 0
    attitude_index: int = 6


@dataclass(frozen=True, slots=True)
class Detection:
    """One box detection, with the camera pose at capture.

    t_capture: capture time [s]. u_px, v_px: box centre [px] (u right from the left edge,
    v down from the top edge). size_px: box size (bounding-sphere diameter) [px].
    cam_pos_w: camera centre at capture, world ENU [m]. R_wc: camera orientation at capture,
    row-major 9-tuple, columns = camera axes (x right, y up, z backward) in world.
    is_outlier: truth flag (false detection) for tests and logs; estimators must not read it.
    range_m: laser rangefinder slant range to the target [m] (NaN: none fitted or no return).
    pointing_var_rad2: white variance of the reported pointing per camera axis [rad^2]
    (encoder noise and quantum, stabiliser lag) the estimator adds to its pixel noise.
    pose_cov: covariance of the reported pose's error (camera position [m], pointing
    [rad], world; the sender's live figures, e.g. its navigator's), row-major 6 x 6
    36-tuple, or None (not known: the estimator uses its own figures).
    nav_error: the sender navigator's linear error model at capture
    (:class:`NavErrorModel`), or None; a target EKF with ``pose_model = "navigator"``
    carries the navigator's error states with it.
    others: the frame's other candidate boxes (a detector that sees several car-like
    blobs: this one is the nearest the aim point), each a Detection of the same capture
    (time, pose) with ``others`` empty; () for a single-candidate detector. A data-
    association stage may pick one of them instead (the EKF reads this detection only).
    """

    t_capture: float
    u_px: float
    v_px: float
    size_px: float
    cam_pos_w: Vec3
    R_wc: Mat3
    is_outlier: bool = False
    range_m: float = math.nan
    pointing_var_rad2: float = 0.0
    pose_cov: tuple[float, ...] | None = None
    others: tuple = ()
    nav_error: NavErrorModel | None = None


@dataclass(frozen=True, slots=True)
class TargetEstimate:
    """Estimated target state.

    t: filter time [s]. position_w: target body origin (base; = estimated centre minus the
    known centre height), world ENU [m]; in 2-D its z is the known ground height.
    velocity_w: world ENU [m/s] (z = 0 in 2-D). covariance: copy of the state covariance,
    numpy (n, n), n = 2 dim, state order [position, velocity] of the target centre, [m, m/s]
    (while "searching": diag of cue_position_std_m^2 and init_velocity_std^2).
    std: 1-sigma of position (x, y, z) [m] and velocity (x, y, z) [m/s], the sqrt of the
    covariance diagonal; in 2-D the known z and vz have std 0.
    status: "searching" (no detection yet: the estimate is the cue), "tracking", "coasting"
    (predicting through missing detections), "lost". last_nis: NIS of the latest gated
    innovation (NaN before the first and right after an initialisation).
    """

    t: float
    position_w: Vec3
    velocity_w: Vec3
    covariance: np.ndarray
    std: tuple[float, float, float, float, float, float]
    status: TrackStatus
    last_nis: float


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Rigid-body state of the vehicle.

    t: simulation time [s]. position_w: centre of mass, world ENU [m].
    velocity_w: world ENU [m/s]. quat_wb: attitude, wxyz, body FLU -> world ENU.
    rate_b: angular velocity in body FLU [rad/s].
    """

    t: float
    position_w: Vec3
    velocity_w: Vec3
    quat_wb: Quat
    rate_b: Vec3


@dataclass(frozen=True, slots=True)
class VelocitySetpoint:
    """Output of guidance, input of the velocity loop.

    velocity_w: desired ground velocity, world ENU [m/s].
    accel_ff_w: acceleration feed-forward, world ENU [m/s^2].
    yaw: desired heading [rad] (from +x towards +y).
    yaw_rate_ff: heading-rate feed-forward [rad/s].
    """

    velocity_w: Vec3
    accel_ff_w: Vec3 = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    yaw_rate_ff: float = 0.0


@dataclass(frozen=True, slots=True)
class VehicleConstants:
    """Physical constants the outer loop needs, read from the MJCF (see physics.py).

    mass [kg]; gravity [m/s^2] (magnitude, along world -z); thrust_max: total
    collective thrust with every rotor at its ctrlrange maximum [N];
    drag_coefficient k [N/(m/s)^2] of the body drag ``F = -k |v_air| v_air``;
    rotor_drag c [N/(m/s)]: the rotors' linear drag ``F = -c v_air`` at hover speed (a
    rotor-speed model's; 0: none).
    """

    mass: float
    gravity: float
    thrust_max: float
    drag_coefficient: float = 0.0
    rotor_drag: float = 0.0

    def __post_init__(self) -> None:
        positive("VehicleConstants", "mass", self.mass)
        positive("VehicleConstants", "gravity", self.gravity)
        positive("VehicleConstants", "thrust_max", self.thrust_max)
        non_negative("VehicleConstants", "drag_coefficient", self.drag_coefficient)
        non_negative("VehicleConstants", "rotor_drag", self.rotor_drag)


@dataclass(frozen=True, slots=True)
class Frame:
    """What the loop holds at one instant, for observers (live links, monitors).

    t [s]; vehicle: true vehicle state; target: true target state; estimate: the
    estimator's latest posterior; target_est_w: its position extrapolated to ``t`` [m, world
    ENU] (what guidance flies on); rotor_thrusts: commands [N] in rotor order, or None;
    gimbal: (pan, tilt) [rad], or None.
    """

    t: float
    vehicle: VehicleState
    target: TargetState
    estimate: TargetEstimate
    target_est_w: Vec3
    rotor_thrusts: tuple[float, float, float, float] | None
    gimbal: tuple[float, float] | None


def extrapolate(estimate: TargetEstimate, t: float) -> Vec3:
    """Position [m, world ENU] of ``estimate`` carried to time ``t`` [s] at its velocity.

    The constant-velocity mean of the estimators' process model, without its matrices:
    what guidance, the gimbal and the log use between two estimator updates.
    """
    h = t - estimate.t
    p, v = estimate.position_w, estimate.velocity_w
    return (p[0] + v[0] * h, p[1] + v[1] * h, p[2] + v[2] * h)
