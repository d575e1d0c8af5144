"""Target state estimation: an extended Kalman filter on the camera's box detections.

Paper section 3, eq. (10): state X = [x, y, vx, vy] (``dim=2``, the target centre moves on a
known horizontal plane) or [x, y, z, vx, vy, vz] (``dim=3``), world ENU; process model f =
continuous white-noise acceleration (exact discretisation, F and Q from dt); measurement h:

* ``"camera"``: the box (u, v, size) itself, h(x) = project(p - v * age) with the pinhole
  model of :mod:`standoff_mj.sensing.camera` and size = 2 f r_b / rho; age = filter time - capture
  time (latency), so H has position AND velocity columns (analytic Jacobian). It neglects the
  process noise accrued over ``age`` (q age^3 / 3: 4e-5 m^2 for 0.1 s at q = 0.5).
* ``"ground"``: the paper's simpler variant, a position measurement z = back-projection of
  the box centre (2-D: onto the target-centre plane; 3-D: along the ray at the range implied
  by the box size), linear H = [I, -age I], with covariance R = G diag(sigma^2) G^T
  propagated from the pixel noise through the back-projection Jacobian G, evaluated at the
  measured pixel (first order).

Built on ``filterpy.kalman.ExtendedKalmanFilter`` (its predict and Joseph-form update).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from standoff_mj.estimation import ekf_kernel, kalman_kernel
from standoff_mj.estimation.ekf_params import EKFParams  # noqa: F401  (re-exported)
from standoff_mj.frames import Vec3
from standoff_mj.sensing.camera import CameraIntrinsics
from standoff_mj.sensing.geometry import ray_plane_distance
from standoff_mj.signals import Detection, TargetEstimate, TrackStatus
from standoff_mj.validate import positive

__all__ = ["EKFParams", "TargetEKF", "chi2_ppf"]

SEARCHING = TrackStatus.SEARCHING
TRACKING = TrackStatus.TRACKING
COASTING = TrackStatus.COASTING
LOST = TrackStatus.LOST


# Identities and the log's (6, 6) index of the target states, built once (np.eye and
# np.ix_ cost ~1-2 us a call; the log row is made at every log sample).
_LOG_IX = {3: np.ix_([0, 1, 2, 3, 4, 5], [0, 1, 2, 3, 4, 5]), 2: np.ix_([0, 1, 3, 4], [0, 1, 3, 4])}


def _chi2_cdf(x: float, dof: int) -> float:
    """Chi-square CDF for 1 to 4 degrees of freedom (closed forms, no scipy)."""
    if x <= 0.0:
        return 0.0
    if dof == 1:
        return math.erf(math.sqrt(0.5 * x))
    if dof == 2:
        return -math.expm1(-0.5 * x)
    if dof == 3:
        return math.erf(math.sqrt(0.5 * x)) - math.sqrt(2.0 * x / math.pi) * math.exp(-0.5 * x)
    if dof == 4:
        return -math.expm1(-0.5 * x) - 0.5 * x * math.exp(-0.5 * x)
    raise ValueError(f"chi2_ppf: dof must be 1 to 4, got {dof!r}")


def chi2_ppf(p: float, dof: int) -> float:
    """Inverse chi-square CDF for 1-4 dof (bisection to machine precision)."""
    if not (0.0 < p < 1.0):
        raise ValueError(f"chi2_ppf: p must be in (0, 1), got {p!r}")
    lo, hi = 0.0, 1.0
    while _chi2_cdf(hi, dof) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _chi2_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-13 * hi:
            break
    return 0.5 * (lo + hi)


class _EKF(ExtendedKalmanFilter):
    """filterpy's ``ExtendedKalmanFilter`` with its predict and update done the cheap way.

    The equations are filterpy's own (``x = F x``, ``P = F P F^T + Q``; Joseph-form
    update), with the same attributes (``y``, ``S``, ``SI``, ``K``), computed by the compiled
    kernels of :mod:`standoff_mj.estimation.kalman_kernel` (loops instead of ~15 numpy calls
    on 4-vectors: ~25 us a camera frame before, 5.4-6.5 us now, ``timeit``). What is left
    out is work nobody reads on the camera's hot path (25 Hz):

    * ``predict``: no ``B u`` (there is no control input) and no ``x_prior`` / ``P_prior``
      copies;
    * :meth:`gated_update`: the innovation and its NIS first, and the state touched only if
      the NIS passes the gate (filterpy's ``update`` then a restore on rejection did the
      whole update twice over for a rejected frame and copied x and P for every frame);
      no ``x_post`` / ``P_post`` copies.
    """

    def __init__(self, dim_x: int, dim_z: int, dim_u: int = 0) -> None:
        super().__init__(dim_x, dim_z, dim_u)
        k = kalman_kernel.compiled()
        self._predict, self._update = k.predict, k.gated_update

    def predict(self, u=0):
        x, P = self.x, self.P
        xo, Po = np.empty(x.shape), np.empty(P.shape)
        self._predict(self.F, x, P, self.Q, xo, Po)
        self.x, self.P = xo, Po

    def gated_update(self, z, H, hx, R, gate: float) -> float:
        """Innovation ``z - hx`` through ``H`` with noise ``R``; the state is updated only if
        its NIS is <= ``gate``. Returns the NIS."""
        x, P = self.x, self.P
        m, n = H.shape
        S, SI, y = np.empty((m, m)), np.empty((m, m)), np.empty((m, 1))
        K, xo, Po = np.empty((n, m)), np.empty(x.shape), np.empty(P.shape)
        nis, ok = self._update(x, P, H, z, hx, R, float(gate), S, SI, y, K, xo, Po)
        self.S, self.SI, self.y = S, SI, y
        if ok:
            self.K, self.x, self.P = K, xo, Po
        return nis

    def update(self, z, HJacobian, Hx, R=None, args=(), hx_args=(), residual=np.subtract):
        """filterpy's signature, on :meth:`gated_update` with no gate."""
        if R is None:
            R = self.R
        H = HJacobian(self.x, *args)
        c = np.ascontiguousarray  # the kernels take C-contiguous float64 (a caller's may not be)
        self.gated_update(c(z, dtype=float), c(H, dtype=float), c(Hx(self.x, *hx_args),
                          dtype=float), c(R, dtype=float), math.inf)  # fmt: skip
        self.z = np.array(z, copy=True)
        self._log_likelihood = self._likelihood = self._mahalanobis = None


class TargetEKF:
    """EKF on the target's centre (paper eq. 10) fed by :class:`~standoff_mj.sensing.Detection`.

    target_center_height_m: height of the detector's aim point (``target_center`` site) above
    the target body origin [m]. cue_position_w: prior target body origin [m, world] (a
    hand-off); in 2-D its z is the ground height, so the centre plane is cue z + centre height.
    target_radius_m: bounding-sphere radius used by the size model [m].
    """

    rate_hz = None  # runs on the sensor's frames (the Estimator contract)

    def __init__(
        self,
        params: EKFParams,
        intrinsics: CameraIntrinsics,
        target_center_height_m: float,
        cue_position_w: Vec3,
        target_radius_m: float = 2.4,
    ) -> None:
        positive("TargetEKF", "target_radius_m", target_radius_m)
        if not math.isfinite(target_center_height_m):
            raise ValueError(
                f"TargetEKF.target_center_height_m must be finite, got {target_center_height_m!r}"
            )
        params = params.resolved(None)  # unset noise without a scenario: 1 px
        self.params = params
        self.intrinsics = intrinsics
        self.target_center_height_m = float(target_center_height_m)
        cue = tuple(float(c) for c in cue_position_w)
        if len(cue) != 3 or not all(math.isfinite(c) for c in cue):
            raise ValueError(f"TargetEKF.cue_position_w must be a finite 3-vector, got {cue!r}")
        self.cue_position_w: Vec3 = (cue[0], cue[1], cue[2])
        self.target_radius_m = float(target_radius_m)
        d = params.dim
        self._nt = 2 * d  # target states; pose-error states (if any) follow
        # Camera-frame misalignment states (3) after the world pose states.
        self._nm = 3 if params.pose_misalignment_std_rad > 0.0 else 0
        m = 3 if params.measurement == "camera" else d
        self._m = m
        self._pose = params.pose_states
        self._k = ekf_kernel.compiled()  # the pose block's steps, the log's carry
        self._log_out = np.zeros((6, 6))
        # "navigator": the pose block is the navigator's own error states (their number
        # comes with the first detection's NavErrorModel); else 6 Gauss-Markov states.
        self._nav = self._pose and params.pose_model == "navigator"
        if self._pose:
            ph, pv = params.pose_horizontal_std_m, params.pose_vertical_std_m
            pt, py = params.pose_tilt_std_rad, params.pose_yaw_std_rad
            self._pose_var = np.array([ph, ph, pv, pt, pt, py]) ** 2
        # The live pose covariance of the latest detection (None: the fixed figures).
        self._pose_live: np.ndarray | None = None
        self._nav_t = math.nan  # time of the NavErrorModel the pose block is at
        self.n_nav_chain_breaks = 0  # detections whose model did not start at _nav_t
        if params.log_covariance:
            self.log_columns = {"target_est_cov": (6, 6)}
        self._plane_z = self.cue_position_w[2] + self.target_center_height_m
        self._R = np.zeros((m, m))
        self._Rflat = self._R.reshape(-1)
        if params.measurement == "camera":
            self._R[0, 0] = self._R[1, 1] = params.pixel_noise_px**2
            self._R[2, 2] = params.size_noise_px**2
        self._hx = np.zeros((m, 1))
        self._hxflat = self._hx.reshape(-1)
        self._z = np.zeros((m, 1))
        self._zflat = self._z.reshape(-1)
        self._gate = chi2_ppf(params.gate_probability, m)
        self._Ht_arr = np.zeros((m, 2 * d))
        self._Ht = self._Ht_arr.reshape(-1)
        self._gate1 = chi2_ppf(params.gate_probability, 1)
        self._searching_cov = np.diag(
            [params.cue_position_std_m**2] * d + [params.init_velocity_std**2] * d
        )
        self._alloc(6 if self._pose and not self._nav else 0)
        self.reset()

    def _alloc(self, nb: int) -> None:
        """Size the filter for ``nb`` pose-error states (plus the misalignment states)."""
        nt = self._nt
        n = nt + (nb + self._nm if self._pose else 0)
        self._n, self._nb = n, nb
        # First state of the camera position error, the pointing error, the misalignment.
        self._ic, self._ia, self._is = nt, nt + 3, nt + nb
        self._kf = _EKF(dim_x=n, dim_z=self._m)
        self._F = self._kf.F  # identity; the dt entries are written in place
        self._Q = np.zeros((n, n))
        self._kf.Q = self._Q
        self._dt_fq = math.nan
        self._H = np.zeros((self._m, n))
        self._Hflat = self._H.reshape(-1)
        self._H_age = math.nan
        self._Hr = np.zeros((1, n))

    # ---------------------------------------------------------------- state & accessors
    def reset(self) -> None:
        """Forget the track: status "searching", estimate = cue, statistics cleared."""
        self.status = SEARCHING
        self._t: float | None = None
        self._t_cue = math.nan  # when the filter started (the cue's time)
        self._t_accept = -math.inf
        self.last_nis = math.nan
        self.n_accepted = 0
        self.n_rejected = 0
        self.n_window_losses = 0  # tracks declared lost by lost_below_fraction
        self._window: deque[bool] = deque(maxlen=self.params.lost_window)
        self._nis_sum = 0.0
        self._est: TargetEstimate | None = None

    @property
    def t(self) -> float | None:
        """Filter time [s] (None before the first predict or update)."""
        return self._t

    @property
    def gate_threshold(self) -> float:
        """NIS above which an innovation is rejected."""
        return self._gate

    @property
    def mean_nis(self) -> float:
        """Mean NIS over the accepted updates (NaN if none)."""
        return self._nis_sum / self.n_accepted if self.n_accepted else math.nan

    def state_vector(self) -> np.ndarray:
        """Copy of the state [centre position, velocity] (n,), world ENU [m, m/s]."""
        return self._kf.x.ravel().copy()

    def covariance(self) -> np.ndarray:
        """Copy of the state covariance (n, n)."""
        return self._kf.P.copy()

    def nees(self, position_w: Vec3, velocity_w: Vec3) -> float:
        """NEES of the track against the true body origin ``position_w`` and ``velocity_w``."""
        d = self.params.dim
        truth = np.empty(self._nt)
        truth[:d] = (position_w[0], position_w[1], position_w[2] + self.target_center_height_m)[:d]
        truth[d:] = velocity_w[:d]
        nt = self._nt
        e = self._kf.x.ravel()[:nt] - truth[:nt]
        return float(e @ np.linalg.solve(self._kf.P[:nt, :nt], e))

    def estimate(self) -> TargetEstimate:
        """Current estimate (cached until the next predict/update)."""
        if self._est is None:
            t = math.nan if self._t is None else self._t
            h = self.target_center_height_m
            if self.status == SEARCHING:
                cov = self._searching_cov.copy()
                pos, vel = self.cue_position_w, (0.0, 0.0, 0.0)
            else:
                xs = self._kf.x.ravel().tolist()
                # A read-only view, not a copy: filterpy replaces P on every predict and
                # update (never writes it in place), so the view stays this instant's P.
                cov = self._kf.P.view() if not self._pose else self._kf.P[: self._nt, : self._nt]
                cov.flags.writeable = False
                if self.params.dim == 2:
                    pos = (xs[0], xs[1], self._plane_z - h)
                    vel = (xs[2], xs[3], 0.0)
                else:
                    pos = (xs[0], xs[1], xs[2] - h)
                    vel = (xs[3], xs[4], xs[5])
            sd = [math.sqrt(v) for v in cov.diagonal().tolist()]
            if self.params.dim == 2:  # known plane: z and vz are exact
                std = (sd[0], sd[1], 0.0, sd[2], sd[3], 0.0)
            else:
                std = (sd[0], sd[1], sd[2], sd[3], sd[4], sd[5])
            self._est = TargetEstimate(t, pos, vel, cov, std, self.status, self.last_nis)
        return self._est

    def log_row(self, t: float) -> tuple[float, ...]:
        """The target covariance carried to the log time ``t`` [s] (constant-velocity
        prediction), as a (6, 6) in the order x y z vx vy vz (2-D: z rows zero)."""
        d, nt = self.params.dim, self._nt
        out = self._log_out
        if self.status == SEARCHING or self._t is None:
            out.fill(0.0)
            out[_LOG_IX[d]] = self._searching_cov
        else:
            # F P F^T + Q of the white-noise-acceleration model (ekf_kernel.carry_cv)
            self._k.carry_cv(self._kf.P[:nt, :nt].copy(), d, max(t - self._t, 0.0),
                             self.params.accel_intensity, out)  # fmt: skip
        return tuple(out.ravel().tolist())

    # ---------------------------------------------------------------- predict
    def _set_fq(self, dt: float) -> None:
        if dt == self._dt_fq:
            return
        d, q = self.params.dim, self.params.accel_intensity
        q11, q12, q22 = q * dt**3 / 3.0, q * dt * dt / 2.0, q * dt
        for i in range(d):
            self._F[i, d + i] = dt
            self._Q[i, i] = q11
            self._Q[i, d + i] = self._Q[d + i, i] = q12
            self._Q[d + i, d + i] = q22
        if self._pose and not self._nav:  # navigator mode: F = I, Q = 0 (see _follow_nav)
            b = self._nt
            p = self.params
            live = self._pose_live
            for j in range(6):
                tau = p.pose_position_time_constant_s if j < 3 else p.pose_attitude_time_constant_s
                phi = math.exp(-dt / tau)
                self._F[b + j, b + j] = phi
                if live is None:
                    self._Q[b + j, b + j] = self._pose_var[j] * (1.0 - phi * phi)
            if live is not None:
                # Stationary covariance = the live one: Q = (1 - phi^2) Sigma per block (the
                # two blocks share no phi, so they stay apart; see CameraPose.pose_covariance).
                for k, tau in ((0, p.pose_position_time_constant_s),
                               (3, p.pose_attitude_time_constant_s)):  # fmt: skip
                    phi = math.exp(-dt / tau)
                    blk = live[k : k + 3, k : k + 3]
                    self._Q[b + k : b + k + 3, b + k : b + k + 3] = (1.0 - phi * phi) * blk
        self._dt_fq = dt

    def _propagate(self, dt: float) -> None:
        self._set_fq(dt)
        self._kf.predict()

    def predict(self, t: float) -> None:
        """Propagate to time ``t`` [s]: eq. (10) state equation, F and Q of the white-noise-
        acceleration model for dt (pure prediction through misses); updates the track status.

        Raises ``ValueError`` if ``t`` is more than 1 ns before the filter time.
        """
        if self._t is None:
            self._est = None
            self._t = self._t_cue = t
            return
        dt = t - self._t
        if dt < -1e-9:
            raise ValueError(f"TargetEKF.predict: t = {t!r} is before the filter time {self._t!r}")
        if dt <= 0.0:
            return  # nothing moves: the cached estimate stays valid
        self._est = None
        if self.status != SEARCHING:
            self._propagate(dt)
        self._t = t
        if self.status == TRACKING or self.status == COASTING:
            since = t - self._t_accept
            if since > self.params.lost_after_s:
                self.status = LOST
            elif since > self.params.coast_after_s:
                self.status = COASTING

    # ---------------------------------------------------------------- update
    def update(self, detection: Detection) -> bool:
        """Fuse one detection (eq. 10 observation equation); returns True if accepted.

        The first detection (or the first after "lost") initialises the track by
        back-projection (2-D: onto the centre plane; 3-D: range from the box size), covariance
        from the pixel noise, velocity 0 +- init_velocity_std. Afterwards the innovation is
        chi-square gated (NIS > gate_threshold: rejected, state untouched).
        """
        self._est = None
        if self._t is None:
            self._t = self._t_cue = detection.t_capture
        elif detection.t_capture > self._t:
            self.predict(detection.t_capture)
        age = self._t - detection.t_capture
        self._follow_detection_pose(detection)
        if self.status == SEARCHING or self.status == LOST:
            return self._initialise(detection, age)
        if self.params.measurement == "camera":
            ok = self._camera_model(detection, age)
        else:
            ok = self._ground_model(detection, age)
        if not ok:
            self.n_rejected += 1
            self._take(False)
            return False
        nis = self._kf.gated_update(self._z, self._H, self._hx, self._R, self._gate)
        self.last_nis = nis
        if nis > self._gate:
            self.n_rejected += 1
            self._take(False)
            return False
        self._take(True)
        self.n_accepted += 1
        self._nis_sum += nis
        self._t_accept = self._t
        self.status = TRACKING
        if detection.range_m == detection.range_m:  # a rangefinder return (not NaN)
            self._range_update(detection, age)
        if self.params.ground_height_std_m > 0.0 and self.params.dim == 3:
            self._ground_update()
        return True

    def _take(self, accepted: bool) -> None:
        """Count a held track's detection; declare it lost when it took fewer than
        ``lost_below_fraction`` of its last ``lost_window`` (a track whose state has left
        its target gates out the target's own boxes, and a rare accept keeps it coasting:
        paper-3d-real without magnetometer errors, seed 0, took 123 of 1421 in 60 s)."""
        f = self.params.lost_below_fraction
        if f <= 0.0:
            return
        w = self._window
        w.append(accepted)
        # Judged on a rejection only: on an accept the update goes on to mark the track held.
        if not accepted and len(w) == w.maxlen and sum(w) < f * w.maxlen:
            self.status = LOST
            self.n_window_losses += 1
            w.clear()

    def _follow_detection_pose(self, detection: Detection) -> None:
        """The pose block follows the detection's reported pose error: the navigator's
        error model (``pose_model = "navigator"``) or its live pose covariance."""
        if self._nav:
            if detection.nav_error is None:
                raise ValueError(
                    "TargetEKF: ekf.pose_model = 'navigator' needs detections carrying the "
                    "navigator's error model (Detection.nav_error; navigation.source = "
                    "'estimate'), got one without"
                )
            self._follow_nav(detection.nav_error)
        elif self._pose and detection.pose_cov is not None:
            self._follow_pose_cov(np.reshape(detection.pose_cov, (6, 6)))

    def _follow_pose_cov(self, C: np.ndarray) -> None:
        """Take the detection's live pose covariance ``C`` (6 x 6): the pose states follow
        the navigator's error from the previous detection's covariance s1 to this one's
        s2 (per axis). When the navigator converges (s2 < s1) its new error is the old one
        minus its correction, which is uncorrelated with the new error: b2 = (s2 / s1) b1
        + w, var w = s2 (1 - s2 / s1); when it grows, b2 = b1 + w, var w = s2 - s1. Without
        this a fast-converging navigator (the first seconds) moved the target estimate
        faster than the Gauss-Markov states allow, and the filter took it as velocity."""
        C = C * self.params.pose_cov_scale
        C[:3, 3:] = C[3:, :3] = 0.0
        prev = self._pose_live
        self._pose_live = C
        self._dt_fq = math.nan  # the Gauss-Markov Q follows the live covariance
        if prev is None or self.status == SEARCHING or self.status == LOST:
            return
        s1, s2 = np.diag(prev), np.diag(C)
        a = np.where(s2 < s1, s2 / np.maximum(s1, 1e-300), 1.0)
        q = np.maximum(s2 - a * a * s1, 0.0)
        b = self._nt
        kf = self._kf
        T = np.ones(self._n)
        T[b : b + 6] = a  # the misalignment states (if any) are not the navigator's
        kf.P = kf.P * np.outer(T, T)
        kf.P[b : b + 6, b : b + 6] += np.diag(q)
        kf.x[b : b + 6, 0] *= a

    def _follow_nav(self, ne) -> None:
        """Move the navigator-error block to the detection's :class:`NavErrorModel` ``ne``:
        b2 = A b1 - w (b = estimate - truth = -e, the same covariance and transition), so
        x_b <- A x_b, P <- T P T^T + cov(w) with T = diag(I, A, I) and cov(w) = C2 - A C1
        A^T (C1: the previous detection's covariance). The first detection of a chain, or
        one whose model does not start where the block is (``ne.t_prev`` != the previous
        model's t: a detection missed), falls back to the per-axis follow of
        :meth:`_follow_pose_cov` (counted in ``n_nav_chain_breaks``)."""
        nb = ne.n
        C = np.reshape(ne.covariance, (nb, nb)) * self.params.pose_cov_scale
        prev = self._pose_live
        chained = prev is not None and prev.shape[0] == nb and ne.t_prev == self._nav_t
        self._pose_live = C
        self._nav_t = ne.t
        self._nav_index = (ne.position_index, ne.attitude_index)
        if prev is None or self.status == SEARCHING or self.status == LOST:
            return  # _initialise starts the block from C
        kf = self._kf
        b = self._nt
        if not chained:
            self.n_nav_chain_breaks += 1
            s1, s2 = np.diag(prev), np.diag(C)
            a = np.where(s2 < s1, s2 / np.maximum(s1, 1e-300), 1.0)
            T = np.ones(self._n)
            T[b : b + nb] = a
            kf.P = kf.P * np.outer(T, T)
            kf.P[b : b + nb, b : b + nb] += np.diag(np.maximum(s2 - a * a * s1, 0.0))
            kf.x[b : b + nb, 0] *= a
            return
        # P <- T P T^T + cov(w), x_b <- A x_b (ekf_kernel.follow_nav, compiled)
        P = np.empty((self._n, self._n))
        self._k.follow_nav(kf.P, kf.x, np.reshape(ne.transition, (nb, nb)), C, prev, b, P)
        kf.P = P

    def _scalar_update(self, H: np.ndarray, y: float, r: float) -> bool:
        """Joseph-form scalar update, gated at the 1-dof gate; True if accepted."""
        kf = self._kf
        P = kf.P
        PHt = P @ H.T
        s = float((H @ PHt)[0, 0]) + r
        if y * y / s > self._gate1:
            return False
        K = PHt / s
        kf.x = kf.x + K * y
        IKH = np.eye(self._n) - K @ H
        kf.P = IKH @ P @ IKH.T + (K * r) @ K.T
        return True

    def _range_update(self, det: Detection, age: float) -> None:
        """Laser range h = |p(capture) - c_true|, c_true = c_reported - b_c."""
        xs = self._kf.x.ravel()
        d = self.params.dim
        p = np.empty(3)
        if d == 3:
            p[:] = xs[0:3] - xs[3:6] * age
        else:
            p[:2] = xs[0:2] - xs[2:4] * age
            p[2] = self._plane_z
        dv = p - np.array(det.cam_pos_w)
        if self._pose:
            dv += xs[self._ic : self._ic + 3]
        rho = float(np.linalg.norm(dv))
        H = self._Hr
        H.fill(0.0)
        u = dv / rho
        H[0, :d] = u[:d]
        H[0, d : 2 * d] = -age * u[:d]
        if self._pose:
            H[0, self._ic : self._ic + 3] = u
        self._scalar_update(H, det.range_m - rho, self.params.range_noise_m**2)

    def _ground_update(self) -> None:
        """Pseudo-measurement: the target centre is at ground height + centre height (3-D)."""
        H = self._Hr
        H.fill(0.0)
        H[0, 2] = 1.0
        z = self.params.ground_height_m + self.target_center_height_m
        self._scalar_update(H, z - float(self._kf.x[2, 0]), self.params.ground_height_std_m**2)

    def initialise(self, detection: Detection, velocity_w, velocity_cov) -> bool:
        """Start a track (status "searching" or "lost" only) from ``detection`` with a
        measured velocity prior instead of 0 +- init_velocity_std: ``velocity_w`` [m/s,
        world ENU, dim components] and its (dim, dim) covariance [m^2/s^2] (e.g. the
        straight-line fit of a confirmed candidate chain, fused with the 0 +- std prior).
        Returns True if the track started (False: a ray that misses, or a track exists)."""
        if self.status != SEARCHING and self.status != LOST:
            return False
        self._est = None
        if self._t is None:
            self._t = detection.t_capture
        elif detection.t_capture > self._t:
            self.predict(detection.t_capture)
        age = self._t - detection.t_capture
        self._follow_detection_pose(detection)
        d = self.params.dim
        v = np.asarray(velocity_w, float).reshape(d)
        Pv = np.asarray(velocity_cov, float).reshape(d, d)
        return self._initialise(detection, age, (v, Pv))

    def _initialise(self, det: Detection, age: float, velocity=None) -> bool:
        self._window.clear()  # a new track: its own detections from here
        meas = self._pseudo_position(det)
        if meas is None:
            return False
        pos, r_pos = meas
        d = self.params.dim
        if self._nav and self._pose_live.shape[0] != self._nb:
            self._alloc(self._pose_live.shape[0])
            self._ic = self._nt + self._nav_index[0]
            self._ia = self._nt + self._nav_index[1]
        x = np.zeros((self._n, 1))
        x[:d, 0] = pos
        p = np.zeros((self._n, self._n))
        p[:d, :d] = np.reshape(r_pos, (d, d))
        if velocity is None:
            p[d : 2 * d, d : 2 * d] = np.eye(d) * self.params.init_velocity_std**2
        else:
            x[d : 2 * d, 0] = velocity[0]
            p[d : 2 * d, d : 2 * d] = velocity[1]
        if self._pose:
            # The back-projection inherits the pose error b: p_true = p_init + J b.
            b, nb = self._nt, self._nb
            J6 = self._pose_jacobian(det, np.asarray(pos))
            Pb = np.zeros((nb + self._nm, nb + self._nm))
            Pb[:nb, :nb] = np.diag(self._pose_var) if self._pose_live is None else self._pose_live
            J = np.zeros((d, nb + self._nm))
            J[:, self._ic - b : self._ic - b + 3] = J6[:, :3]
            J[:, self._ia - b : self._ia - b + 3] = J6[:, 3:]
            if self._nm:
                # World effect of the camera-frame misalignment s: R_wc s (d back-proj / d s
                # = d back-proj / d b_phi R_wc).
                J[:, nb:] = J6[:, 3:6] @ np.reshape(det.R_wc, (3, 3))
                var = self.params.pose_cov_scale * self.params.pose_misalignment_std_rad**2
                Pb[nb:, nb:] = np.eye(3) * var
            p[b:, b:] = Pb
            p[:d, :d] += J @ Pb @ J.T
            p[:d, b:] = J @ Pb
            p[b:, :d] = p[:d, b:].T
        self._kf.x = x
        self._kf.P = p
        if self.params.init_fuse_cue and self.status == SEARCHING:
            self._start_from_cue(det)  # False (cue behind the camera): the box start stands
        if age > 0.0:  # the detection is `age` old: initialise at capture, predict to now
            self._propagate(age)
        self.status = TRACKING
        self._t_accept = self._t
        self.last_nis = math.nan
        return True

    def _start_from_cue(self, det: Detection) -> bool:
        """Start from the hand-off cue as the prior and fuse the first box into it as an
        ordinary (u, v, size) update, linearised at the cue; True if done (the filter then
        holds that start at the capture time), False (filter untouched: the back-projection
        start stands) if the cue is behind the camera.

        Prior: centre N(cue, (cue_position_std_m^2 + (init_velocity_std dt)^2) I), dt [s]
        since the filter started; velocity 0 +- init_velocity_std; the pose-error block as
        the back-projection start has it, uncorrelated with the cue. Why not the
        back-projection fused with the cue: the back-projection's covariance and its
        lever arm on the pose errors (J) are linearised at the box's range 2 f r_b / s,
        13 % (1-sigma) off at 8 px; a box drawn 2.7 sigma small (5.3 px) put the point
        675 m too far, the fused position's correlation with the attitude errors then came
        out 1.5x too large and the next frame's update drove the 6-dof NEES from 5 to 37
        (paper-3d-real seed 35). The cue is 10 m off at 1.4 km: the Jacobian is 0.7 % off.
        """
        d, p = self.params.dim, self._kf.P
        c = self.cue_position_w
        dt = max(det.t_capture - self._t_cue, 0.0)
        rc = self.params.cue_position_std_m**2 + (self.params.init_velocity_std * dt) ** 2
        x0 = np.zeros((self._n, 1))
        x0[:d, 0] = (c[0], c[1], c[2] + self.target_center_height_m)[:d]
        p0 = np.zeros((self._n, self._n))
        p0[:d, :d] = np.eye(d) * rc
        p0[d:, d:] = p[d:, d:]
        p0[d : 2 * d, :] = 0.0
        p0[:, d : 2 * d] = 0.0
        p0[d : 2 * d, d : 2 * d] = np.eye(d) * self.params.init_velocity_std**2
        x_bp, p_bp = self._kf.x, p
        self._kf.x, self._kf.P = x0, p0
        if not self._camera_model(det, 0.0):
            self._kf.x, self._kf.P = x_bp, p_bp
            return False
        # No gate: the first box is the track's start, as the back-projection start is.
        self._kf.gated_update(self._z, self._H, self._hx, self._R, math.inf)
        return True

    def _pose_jacobian(self, det: Detection, pos0: np.ndarray) -> np.ndarray:
        """d(back-projection)/d(pose error b) (dim x 6), by central differences: the true
        pose is c = c_reported - b_c, R = Exp(-b_phi) R_reported."""
        d = self.params.dim
        J = np.zeros((d, 6))
        c0 = np.array(det.cam_pos_w)
        R0 = np.array(det.R_wc).reshape(3, 3)
        for j in range(6):
            cols = []
            for sgn in (1.0, -1.0):
                eps = sgn * (1e-3 if j < 3 else 1e-5)
                c, R = c0.copy(), R0
                if j < 3:
                    c[j] -= eps
                else:
                    w = np.zeros(3)
                    w[j - 3] = -eps
                    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
                    R = (np.eye(3) + K + 0.5 * K @ K) @ R0
                dd = Detection(det.t_capture, det.u_px, det.v_px, det.size_px,
                               tuple(c.tolist()), tuple(R.ravel().tolist()))  # fmt: skip
                m = self._pseudo_position(dd)
                cols.append(np.asarray(m[0]) if m is not None else pos0)
            J[:, j] = (cols[0] - cols[1]) / (2.0 * (1e-3 if j < 3 else 1e-5))
        return J

    def _camera_model(self, det: Detection, age: float) -> bool:
        """Fill z, h(x), H for the (u, v, size) model; False if the prediction is behind."""
        xs = self._kf.x.ravel().tolist()
        three = self.params.dim == 3
        if three:
            px, py, pz = xs[0] - xs[3] * age, xs[1] - xs[4] * age, xs[2] - xs[5] * age
        else:
            px, py, pz = xs[0] - xs[2] * age, xs[1] - xs[3] * age, self._plane_z
        R = det.R_wc
        c = det.cam_pos_w
        dx, dy, dz = px - c[0], py - c[1], pz - c[2]
        if self._pose:
            # The point as the reported camera sees it: d + b_c + b_phi x d.
            ic, ia, i_s = self._ic, self._ia, self._is
            bc0, bc1, bc2 = xs[ic : ic + 3]
            f0, f1, f2 = xs[ia : ia + 3]
            if self._nm:
                # Total world pointing error b_phi + R_wc s (s: camera frame, constant).
                s0, s1, s2 = xs[i_s : i_s + 3]
                f0 += R[0] * s0 + R[1] * s1 + R[2] * s2
                f1 += R[3] * s0 + R[4] * s1 + R[5] * s2
                f2 += R[6] * s0 + R[7] * s1 + R[8] * s2
            rx, ry, rz = dx, dy, dz  # d without the biases (lever of b_phi)
            dx = rx + bc0 + f1 * rz - f2 * ry
            dy = ry + bc1 + f2 * rx - f0 * rz
            dz = rz + bc2 + f0 * ry - f1 * rx
        w = -(R[2] * dx + R[5] * dy + R[8] * dz)  # depth along the optical axis
        if w <= 1e-6:
            return False
        intr = self.intrinsics
        f = intr.f_px
        a = R[0] * dx + R[3] * dy + R[6] * dz
        b = R[1] * dx + R[4] * dy + R[7] * dz
        fw = f / w
        aw, bw = a / w, b / w
        rho2 = dx * dx + dy * dy + dz * dz
        s = 2.0 * f * self.target_radius_m / math.sqrt(rho2)
        ks = -s / rho2
        # d u / d p = f/w (x_c + a/w z_c); d v / d p = -f/w (y_c + b/w z_c); d s / d p = -s p/rho^2
        ux, uy, uz = fw * (R[0] + aw * R[2]), fw * (R[3] + aw * R[5]), fw * (R[6] + aw * R[8])
        vx, vy, vz = -fw * (R[1] + bw * R[2]), -fw * (R[4] + bw * R[5]), -fw * (R[7] + bw * R[8])
        sx, sy, sz = ks * dx, ks * dy, ks * dz
        g = -age  # d p(capture) / d v
        Hf = self._Hflat if not self._pose else self._Ht
        if three:
            Hf[:] = (
                ux, uy, uz, g * ux, g * uy, g * uz,
                vx, vy, vz, g * vx, g * vy, g * vz,
                sx, sy, sz, g * sx, g * sy, g * sz,
            )  # fmt: skip
        else:
            Hf[:] = (
                ux, uy, g * ux, g * uy,
                vx, vy, g * vx, g * vy,
                sx, sy, g * sx, g * sy,
            )  # fmt: skip
        self._hxflat[:] = (intr.cx + fw * a, intr.cy - fw * b, s)
        self._zflat[:] = (det.u_px, det.v_px, det.size_px)
        if self._pose:
            # The seen point d' = d + b_c + phi x d (phi = b_phi + R_wc s): dh/db_c = Hp =
            # dh/dd' (at d'); dh/dp = Hp (I + [phi]x); dh/db_phi = Hp (-[d]x), d = p - c (no
            # bias); dh/ds = dh/db_phi R_wc.
            self._k.pose_jacobian((ux, uy, uz, vx, vy, vz, sx, sy, sz), f0, f1, f2, rx, ry, rz,
                                  tuple(R), self.params.dim, g, ic, ia,
                                  i_s if self._nm else -1, self._H)  # fmt: skip
        var = det.pointing_var_rad2
        if var > 0.0 or self._pose:
            extra = f * f * var
            self._R[0, 0] = self._R[1, 1] = self.params.pixel_noise_px**2 + extra
        return True

    def _ground_model(self, det: Detection, age: float) -> bool:
        """Fill z, h(x), H, R for the back-projected position model."""
        meas = self._pseudo_position(det)
        if meas is None:
            return False
        pos, r_pos = meas
        d = self.params.dim
        xs = self._kf.x.ravel().tolist()
        if age != self._H_age:  # H = [I, -age I] only changes with the latency
            self._H.fill(0.0)
            for i in range(d):
                self._H[i, i] = 1.0
                self._H[i, d + i] = -age
            self._H_age = age
        self._hxflat[:] = [xs[i] - xs[d + i] * age for i in range(d)]
        self._zflat[:] = pos
        self._Rflat[:] = r_pos
        return True

    def _pseudo_position(
        self, det: Detection
    ) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        """Back-projected centre (dim components), its covariance (row-major flat, dim x dim).

        2-D: ray / centre-plane intersection p = c + lam d, lam = (z0 - c_z) / d_z;
        dp/du = lam (d_u - d d_u,z / d_z) with d_u = x_c / f, d_v = -y_c / f.
        3-D: p = c + rho n, rho = 2 f r_b / s, n = d / |d|; dp/ds = -rho/s n,
        dp/du = rho (I - n n^T) d_u / |d|. Returns None if the ray misses (2-D) or the box size
        is not positive (3-D).
        """
        intr = self.intrinsics
        f = intr.f_px
        R = det.R_wc
        c = det.cam_pos_w
        dvec = intr.ray_w(det.u_px, det.v_px, R)
        du = (R[0] / f, R[3] / f, R[6] / f)
        dv = (-R[1] / f, -R[4] / f, -R[7] / f)
        su2 = self.params.pixel_noise_px**2 + f * f * det.pointing_var_rad2
        if self.params.dim == 2:
            lam = ray_plane_distance(c[2], dvec[2], self._plane_z)
            if lam is None:
                return None
            ku, kv = du[2] / dvec[2], dv[2] / dvec[2]
            gu0, gu1 = lam * (du[0] - dvec[0] * ku), lam * (du[1] - dvec[1] * ku)
            gv0, gv1 = lam * (dv[0] - dvec[0] * kv), lam * (dv[1] - dvec[1] * kv)
            c01 = su2 * (gu0 * gu1 + gv0 * gv1)
            cov = (su2 * (gu0 * gu0 + gv0 * gv0), c01, c01, su2 * (gu1 * gu1 + gv1 * gv1))
            return (c[0] + lam * dvec[0], c[1] + lam * dvec[1]), cov
        s = det.size_px
        if s <= 0.0:
            return None
        rho = 2.0 * f * self.target_radius_m / s
        nd = math.sqrt(dvec[0] * dvec[0] + dvec[1] * dvec[1] + dvec[2] * dvec[2])
        n = (dvec[0] / nd, dvec[1] / nd, dvec[2] / nd)
        k = rho / nd
        ndu = n[0] * du[0] + n[1] * du[1] + n[2] * du[2]
        ndv = n[0] * dv[0] + n[1] * dv[1] + n[2] * dv[2]
        gu = [k * (du[i] - n[i] * ndu) for i in range(3)]
        gv = [k * (dv[i] - n[i] * ndv) for i in range(3)]
        gs = [-rho / s * n[i] for i in range(3)]
        ss2 = self.params.size_noise_px**2
        cov = tuple(
            su2 * (gu[i] * gu[j] + gv[i] * gv[j]) + ss2 * gs[i] * gs[j]
            for i in range(3)
            for j in range(3)
        )
        return (c[0] + rho * n[0], c[1] + rho * n[1], c[2] + rho * n[2]), cov
