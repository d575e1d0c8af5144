"""The vehicle's own-state estimator: a loosely coupled GNSS/INS error-state EKF in the
style of PX4's EKF2, at the level of detail the standoff scenarios need.

Nominal state (propagated by strapdown integration of every IMU sample, at ``rate_hz``):
position p [m] and velocity v [m/s] world ENU, attitude q_wb (wxyz), gyro bias b_g
[rad/s], accelerometer bias b_a [m/s^2], magnetometer bias b_m [T] (body FLU), GNSS
position bias b_n [m] (world), barometer drift b_h [m] and barometer offset b_o [m].

Error state (23): dx = [dp, dv, dtheta, db_g, db_a, db_m, db_n, db_h, db_o], true minus
estimate; dtheta is a world-frame rotation, R_true = Exp(dtheta) R_est. Continuous
error dynamics (f = f_m - b_a, R = R_est)::

    dp' = dv              dv' = -[R f]x dtheta - R db_a - R n_a
    dtheta' = -R db_g - R n_g
    db_g', db_a', db_m' = random walks (PSD K^2 + 2 sigma_GM^2 / T)
    db_n' = -db_n / T_n + w   db_h' = -db_h / T_h + w   (first-order Gauss-Markov)
    db_o' = 0   (the barometer's turn-on offset: a random constant, not a Gauss-Markov
                 state, which would forget it and end overconfident in height)

The covariance is propagated at ``covariance_hz`` (first-order transition matrix over the
accumulated interval, trapezoidal Q) like EKF2's delayed filter, the mean at every IMU
sample like its output predictor. Fusions (Joseph form): 3-axis magnetometer
(h = R^T m_w + b_m, the field from the model's ``option/magnetic``), barometric height
(h = p_z + b_h + b_o), GNSS position (h = p + b_n) and velocity, each GNSS fix against the
state at its epoch (kept in a short history, the error assumed unchanged over the
latency). After each fusion the error is injected into the nominal state and reset.

The filter's arithmetic (strapdown, covariance, fusions) runs compiled, one call per IMU
sample (:func:`standoff_mj.estimation.nav_kernel.step`); the sensors, with their random
streams, stay Python and hand it their samples.
"""

from __future__ import annotations

import math

import numpy as np

from standoff_mj.estimation import nav_kernel as nk
from standoff_mj.estimation.nav_kernel import N_STATES, normalise, rotvec_quat
from standoff_mj.estimation.nav_params import NavParams  # noqa: F401  (re-exported)
from standoff_mj.frames import Quat, Vec3, quat_mul, quat_to_mat
from standoff_mj.sensing.barometer import Barometer
from standoff_mj.sensing.gnss import Gnss, GnssSpec
from standoff_mj.sensing.imu import Imu
from standoff_mj.sensing.magnetometer import Magnetometer, ThrustCurrent
from standoff_mj.sensing.noise import ErrorSpec
from standoff_mj.signals import NavErrorModel, VehicleState
from standoff_mj.validate import steps_per_period

__all__ = ["NavParams", "InsGnssNavigator", "attitude_error"]

P, V, TH, BG, BA, BM, BN, BH, BO = nk.P, nk.V, nk.TH, nk.BG, nk.BA, nk.BM, nk.BN, nk.BH, nk.BO
_X = nk.STATE.slots  # {slot: (offset, size)} of the nominal state vector


def attitude_error(q_true: np.ndarray, q_est: np.ndarray) -> np.ndarray:
    """World-frame attitude error dtheta [rad] with R_true = Exp(dtheta) R_est; (..., 4)
    wxyz arrays in, (..., 3) out."""
    qt = np.asarray(q_true, float)
    qe = np.asarray(q_est, float)
    # q_err = q_true * conj(q_est)
    w1, x1, y1, z1 = np.moveaxis(qt, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(qe * np.array([1.0, -1.0, -1.0, -1.0]), -1, 0)
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    v = np.stack([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                  w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                  w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)  # fmt: skip
    sgn = np.where(w < 0, -1.0, 1.0)[..., None]
    v = v * sgn
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ang = 2.0 * np.arctan2(n, np.abs(w)[..., None])
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(n > 1e-12, ang / n, 2.0)
    return v * k


def _bias_q(spec: ErrorSpec) -> float:
    """Random-walk PSD standing for the bias drift: K^2 + 2 sigma_GM^2 / T."""
    return spec.bias_random_walk**2 + 2.0 * spec.gm_std**2 / spec.bias_correlation_time_s


class InsGnssNavigator:
    """:class:`standoff_mj.interfaces.Navigator`: IMU, GNSS, magnetometer and barometer on
    MuJoCo ``model``/``data``, fused by the error-state EKF of the module docstring.

    gyro, accel [rad/s, m/s^2], mag [T], baro [m]: :class:`ErrorSpec` of the sensors (the
    same figures the filter assumes, times ``params.noise_scale``). gnss: :class:`GnssSpec`.
    rng: its own Generator; the sensors' streams and the initial error are spawned from it.
    physics_dt: the physics step [s]; every sensor period must be a whole multiple of it
    and of 1/rate_hz (``ValueError`` naming the scenario key otherwise). prefix: the
    vehicle's name prefix in a fleet world (``"uav1/"``: its sensors ``uav1/imu_*``).
    """

    def __init__(self, model, data, *, gyro: ErrorSpec, accel: ErrorSpec, mag: ErrorSpec,
                 baro: ErrorSpec, gnss: GnssSpec, params: NavParams, rng: np.random.Generator,
                 physics_dt: float, prefix: str = "") -> None:  # fmt: skip
        self.params = p = params
        n_imu = steps_per_period("navigation.rate_hz", p.rate_hz, physics_dt)
        for key, rate in (("navigation.covariance_hz", p.covariance_hz),
                          ("navigation.mag_hz", p.mag_hz), ("navigation.baro_hz", p.baro_hz),
                          ("sensors.gnss.rate_hz", gnss.rate_hz)):  # fmt: skip
            n = steps_per_period(key, rate, physics_dt)
            if n % n_imu:
                raise ValueError(
                    f"{key} = {rate} Hz: its period is not a whole multiple of the IMU "
                    f"period 1/navigation.rate_hz = {1.0 / p.rate_hz:.6g} s"
                )
        lat = gnss.latency_s / (n_imu * physics_dt)
        if abs(lat - round(lat)) > 1e-9 * max(1.0, lat):
            raise ValueError(
                f"sensors.gnss.latency_s = {gnss.latency_s!r}: must be a whole multiple of the "
                f"IMU period {n_imu * physics_dt:.6g} s"
            )
        self.rate_hz = p.rate_hz
        self._dt = n_imu * physics_dt
        self._every_cov = round(p.rate_hz / p.covariance_hz)
        self._every_mag = round(p.rate_hz / p.mag_hz)
        self._every_baro = round(p.rate_hz / p.baro_hz)
        r_imu, r_mag, r_baro, r_gnss, r_init = rng.spawn(5)
        self.imu = Imu(model, data, gyro, accel, p.rate_hz, r_imu, prefix=prefix)
        self.mag = Magnetometer(model, data, mag, p.mag_hz, r_mag, prefix=prefix)
        self.baro = Barometer(model, data, baro, p.baro_hz, r_baro, prefix=prefix)
        self.gnss = Gnss(model, data, gnss, r_gnss, prefix=prefix)
        self._rng_init = r_init
        self._g = (0.0, 0.0, -float(-model.opt.gravity[2]))
        self._m_w = np.array(self.mag.field_w)
        k = p.noise_scale
        dt_cov = 1.0 / p.covariance_hz
        # Continuous PSDs the filter assumes.
        self._qg, self._qa = (k * gyro.noise_density) ** 2, (k * accel.noise_density) ** 2
        self._qbg, self._qba, self._qbm = (k * k * _bias_q(s) for s in (gyro, accel, mag))
        self._phi_n = math.exp(-dt_cov / gnss.bias_correlation_time_s)
        self._sbn = k * np.array(gnss.position_bias)
        self._phi_h = math.exp(-dt_cov / baro.bias_correlation_time_s)
        self._sbh = k * baro.gm_std
        self._qbh_rw = (k * baro.bias_random_walk) ** 2
        self._r_mag = (k * mag.white_std(1.0 / p.mag_hz)) ** 2
        self._r_baro = (k * baro.white_std(1.0 / p.baro_hz)) ** 2
        self._r_gnss = np.diag(
            [(k * s) ** 2 for s in gnss.position_noise] + [(k * gnss.velocity_noise_m_s) ** 2] * 3
        )
        # Floors keep R well conditioned for an error-free sensor (1 cm, 1 mm/s, 1 nT):
        # fusing a zero-noise measurement would make P singular.
        self._r_mag = max(self._r_mag, 1e-18)
        self._r_baro = max(self._r_baro, 1e-4)
        self._r_gnss = np.maximum(self._r_gnss, np.diag([1e-4] * 3 + [1e-6] * 3))
        self._p0 = np.zeros((N_STATES, N_STATES))
        d = self._p0
        sp = np.array(gnss.position_noise) * k
        for i in range(3):
            d[P + i, P + i] = sp[i] ** 2 + self._sbn[i] ** 2
            d[P + i, BN + i] = d[BN + i, P + i] = -(self._sbn[i] ** 2)
            d[BN + i, BN + i] = self._sbn[i] ** 2 + 1e-8
            d[V + i, V + i] = p.init_velocity_std_m_s**2
            d[BG + i, BG + i] = k * k * gyro.bias_std(0.0) ** 2 + 1e-16
            d[BA + i, BA + i] = k * k * accel.bias_std(0.0) ** 2 + 1e-16
            d[BM + i, BM + i] = k * k * mag.bias_std(0.0) ** 2 + 1e-20
        d[TH, TH] = d[TH + 1, TH + 1] = p.init_tilt_std_rad**2
        d[TH + 2, TH + 2] = p.init_yaw_std_rad**2
        # Barometer: the Gauss-Markov drift (its stationary std) and the turn-on offset apart.
        d[BH, BH] = k * k * baro.gm_std**2 + 1e-12
        d[BO, BO] = k * k * baro.turn_on_bias**2 + 1e-12
        self._prm = nk.PRM.pack(
            dt=self._dt, g=self._g, qg=self._qg, qa=self._qa, qbg=self._qbg, qba=self._qba,
            qbm=self._qbm, phi_n=self._phi_n, sbn=self._sbn, phi_h=self._phi_h, sbh=self._sbh,
            qbh_rw=self._qbh_rw, r_mag=self._r_mag, m_w=self._m_w, r_baro=self._r_baro,
            r_gnss=np.diag(self._r_gnss),
        )  # fmt: skip
        # The states at the last IMU samples, for a fix at its epoch (module docstring).
        self._hist = np.zeros((int(round(gnss.latency_s / self._dt)) + 2, 7))
        self._X = nk.STATE.zeros()
        self._step = nk.compiled().step
        self._no_fix = (0.0,) * 7
        self._est: VehicleState | None = None

    # ------------------------------------------------------------------ state
    # The nominal state lives in one vector for the compiled step (nav_kernel.STATE); the
    # properties read it through read-only views (a copy is the caller's to take).
    def _slot(self, name: str) -> np.ndarray:
        i, n = _X[name]
        return self._X[i : i + n]

    def _view(self, name: str) -> np.ndarray:
        v = self._slot(name)
        v.flags.writeable = False
        return v

    p = property(lambda self: self._view("p"), doc="Position [m], world ENU (read-only view).")
    v = property(lambda self: self._view("v"), doc="Velocity [m/s], world ENU (read-only view).")
    bg = property(lambda self: self._view("bg"), doc="Gyro bias [rad/s], body FLU (read-only).")
    ba = property(lambda self: self._view("ba"), doc="Accel bias [m/s^2], body FLU (read-only).")
    bm = property(lambda self: self._view("bm"), doc="Magnetometer bias [T], body FLU (read-only).")
    bn = property(lambda self: self._view("bn"), doc="GNSS position bias [m], world (read-only).")
    bh = property(lambda self: float(self._X[_X["bh"][0]]), doc="Barometer drift [m].")
    bo = property(lambda self: float(self._X[_X["bo"][0]]), doc="Barometer offset [m].")

    @property
    def q(self) -> Quat:
        """Attitude q_wb (wxyz)."""
        return tuple(self._slot("q").tolist())

    # ------------------------------------------------------------------ contract
    def reset(self, initial: VehicleState) -> None:
        """Start from ``initial`` (the true state at t = 0) plus an initial error drawn from
        the initial covariance: position from a GNSS fix (its bias and noise), velocity and
        attitude with the configured 1-sigma, biases zero."""
        r = self._rng_init
        sbn = self._sbn
        sp = np.sqrt(np.maximum(np.diag(self._p0)[P : P + 3] - sbn**2, 0.0))
        # The true GNSS bias is the receiver's; the first fix carries it plus noise.
        p0 = np.array(initial.position_w) + self.gnss.bias + sp * r.standard_normal(3)
        v0 = np.array(initial.velocity_w) + self.params.init_velocity_std_m_s * r.standard_normal(3)
        dth = np.sqrt(np.diag(self._p0)[TH : TH + 3]) * r.standard_normal(3)
        # R_est = Exp(-dtheta) R_true
        q = quat_mul(rotvec_quat(tuple((-dth).tolist())), initial.quat_wb)
        X = self._X
        X[:] = 0.0  # biases zero, no corrections, an empty history
        self._slot("p")[:] = p0
        self._slot("v")[:] = v0
        self._slot("q")[:] = normalise(q)
        self._slot("f")[:] = (0.0, 0.0, -self._g[2])
        self._slot("w")[:] = initial.rate_b
        self._hist[:] = 0.0
        self.P = self._p0.copy()
        self.gnss.reset()
        self._k = 0
        self._f_b = (0.0, 0.0, -self._g[2])
        self._t = initial.t
        self._est = None
        self.n_gnss = 0
        self.last_gnss_nis = math.nan
        self.n_mag = 0
        self.last_mag_nis = math.nan  # the last magnetometer fusion's NIS (3 dof)
        # Error transition since the last error-model mark (take_error_model).
        self._A = np.eye(N_STATES)
        self._mark_t = math.nan

    def estimate(self) -> VehicleState:
        """The navigation solution (VehicleState; rate = gyro minus its estimated bias)."""
        if self._est is None:
            x = self._X[:10].tolist()  # p, v, q (STATE's first slots)
            w = self._slot("w").tolist()  # the bias-corrected rate of the latest sample
            self._est = VehicleState(self._t, tuple(x[0:3]), tuple(x[3:6]), tuple(x[6:10]),
                                     (w[0], w[1], w[2]))  # fmt: skip
        return self._est

    def attitude_views(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Live views of the estimate's (quat_wb wxyz, rate_b [rad/s] FLU), what
        :meth:`estimate` returns, for a compiled inner loop bound to them (read them, do not
        write them; they follow every :meth:`update` and :meth:`reset`). ``None`` in a
        subclass that overrides :meth:`estimate` (a binding would bypass it)."""
        if type(self).estimate is not InsGnssNavigator.estimate:
            return None
        return self._slot("q"), self._slot("w")

    @property
    def specific_force_b(self) -> Vec3:
        """The latest IMU sample's specific force minus the estimated accelerometer bias
        [m/s^2, body FLU] (what the strapdown integrated; a drag observer's input)."""
        return self._f_b

    def covariance(self) -> np.ndarray:
        """Copy of the 23 x 23 error-state covariance (order of the module docstring)."""
        return self.P.copy()

    def take_error_model(self) -> NavErrorModel:
        """The filter's linear error model since the previous call, and a new mark.

        The error e = truth - estimate evolves between two calls as e(t) = A e(t_prev) + w,
        A = product of the covariance steps' Phi and the fusions' (I - K H), w (the process
        and measurement noise of the interval) independent of e(t_prev); cov(e(t)) = P.
        A consumer that carries e as states of its own (the target EKF's camera-pose
        states) can so follow the navigator's error exactly instead of guessing its
        correlation time. Call once per consumer step: the mark moves to now.
        """
        cov = self.P.copy()  # the filter goes on writing P in place; A is replaced below
        cov.flags.writeable = False
        A = self._A
        A.flags.writeable = False
        m = NavErrorModel(self._t, self._mark_t, N_STATES, cov, A, P, TH)
        self._A = np.eye(N_STATES)
        self._mark_t = self._t
        return m

    # ------------------------------------------------------------------ loop
    def update(self, t: float) -> None:
        """One IMU sample at ``t`` [s]: strapdown; covariance and fusions when due
        (:func:`~standoff_mj.estimation.nav_kernel.step`, compiled)."""
        self._est = None
        w_m, f_m = self.imu.read()
        k = self._k
        self._k = k + 1
        do_mag = k % self._every_mag == 0
        do_baro = k % self._every_baro == 0
        m_b = self.mag.read() if do_mag else (0.0, 0.0, 0.0)
        z = self.baro.read() if do_baro else 0.0
        fix = self.gnss.poll(t)
        fx = self._no_fix if fix is None else (fix.t_fix, *fix.position_w, *fix.velocity_w)
        out = self._step(self._X, self.P, self._A, self._hist, self._prm, t, w_m, f_m, k == 0,
                         k % self._every_cov == 0, do_mag, m_b, do_baro, z, fix is not None,
                         fx)  # fmt: skip
        self._f_b, self._t = out[3:6], t
        if do_mag:
            self.last_mag_nis = out[6]
            self.n_mag += 1
        if fix is not None:
            self.last_gnss_nis = out[7]  # the fix's normalised innovation (6 dof)
            self.n_gnss += 1

    # ------------------------------------------------------------------ log
    log_columns = {"nav_pos": (3,), "nav_vel": (3,), "nav_quat": (4,), "nav_cov": (9, 9)}

    def carried(self, t: float) -> tuple[tuple, tuple, tuple]:
        """Estimated (position [m], velocity [m/s], both world ENU; attitude wxyz) carried to
        ``t`` [s] with the latest rate and specific force (the output predictor's step).

        The log samples a tick before the navigator's task of that tick runs, so the latest
        update is up to one IMU period old. Without this step the logged attitude lags the
        truth by ~4 ms, 0.9 mrad at the cascade's 0.23 rad/s body rates, which read as an
        overconfident navigator (tilt NEES 4-5 per axis in flight).
        """
        h = t - self._t
        if h <= 0.0:
            e = self.estimate()
            return e.position_w, e.velocity_w, e.quat_wb
        w, f = self._slot("w").tolist(), self._f_b
        q = normalise(quat_mul(self.q, rotvec_quat((w[0] * h, w[1] * h, w[2] * h))))
        R = quat_to_mat(q)
        g = self._g
        a = [R[3 * i] * f[0] + R[3 * i + 1] * f[1] + R[3 * i + 2] * f[2] + g[i] for i in range(3)]
        x = self._X[:6].tolist()  # p, v
        p = tuple(x[i] + x[3 + i] * h + 0.5 * a[i] * h * h for i in range(3))
        v = tuple(x[3 + i] + a[i] * h for i in range(3))
        return p, v, tuple(q)

    def log_row(self, t: float) -> tuple:
        """:meth:`carried` at the log time ``t`` [s] and the (p, v, theta) covariance block."""
        p, v, q = self.carried(t)
        return (*p, *v, *q, *self.P[:9, :9].ravel().tolist())


def navigator_from_scenario(scenario, sim, rng: np.random.Generator) -> InsGnssNavigator:
    """The navigator of ``scenario`` (``[sensors]`` figures, ``[navigation]`` settings) on
    the :class:`~standoff_mj.world.physics.Simulation` ``sim``: on the sensors of its
    vehicle (in a fleet world, vehicle ``uav1/quadrotor`` reads ``uav1/imu_*``)."""
    s, n = scenario.sensors, scenario.navigation
    params = NavParams(**{f: getattr(n, f) for f in NavParams.__dataclass_fields__})
    # The vehicle's name prefix: its body's name up to the last "/" ("" for vehicle 0).
    head, sep, _ = sim.vehicle_body.rpartition("/")
    nav = InsGnssNavigator(sim.model, sim.data, gyro=s.gyro, accel=s.accel, mag=s.mag,
                           baro=s.baro, gnss=s.gnss, params=params, rng=rng,
                           physics_dt=sim.dt, prefix=head + sep)  # fmt: skip
    if getattr(s.mag, "interference_t_per_a", 0.0):
        # The motor current from the thrust commands; a power train's own currents replace
        # it where the rollout builds one (sim/build.py).
        nav.mag.current_source = ThrustCurrent(sim, s.mag.hover_current_a)
    return nav
