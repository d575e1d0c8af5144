"""Wind: steady wind with shear, Dryden turbulence (MIL-HDBK-1797 low altitude), 1-cosine gusts.

All velocities world ENU [m/s]. :class:`WindField` is a world block: at its rate it sets
each vehicle's wind (vehicle 0's is MuJoCo's ``option/wind``: the fluid model's body drag
acts on velocity relative to it, and :mod:`standoff_mj.world.rotors` reads it for the rotor
drag; a fleet's further vehicles get theirs through :class:`standoff_mj.world.air.FleetAir`)
to

    wind_i(t) = shear(z_i) * steady + turbulence(t, x_i) + gust(t)

with x_i, z_i vehicle i's position and height.

* **shear** (``log``): the steady wind is given at ``reference_height`` and scales with
  ln(z / z0) / ln(z_ref / z0) (MIL-HDBK-1797's logarithmic profile; z0 = 0.15 ft for
  terminal flight phases). ``none``: the same wind at every height.
* **Dryden turbulence** in wind axes (u along the steady wind's horizontal direction, or
  world x in still air; v horizontal to its left; w up), MIL-HDBK-1797 low-altitude form
  at a fixed ``altitude`` h [ft below, clipped to 10..1000 ft]: L_u = 2 L_v =
  h / (0.177 + 0.000823 h)^1.2, 2 L_w = h; sigma_w = 0.1 W20 and sigma_u = sigma_v =
  sigma_w / (0.177 + 0.000823 h)^0.4, with W20 (the wind at 20 ft) 15 / 30 / 45 kt for
  light / moderate / severe. Spectra (one-sided, spatial frequency Omega [rad/m]):
  Phi_u = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2),
  Phi_v,w = sigma^2 (2 L / pi) (1 + 12 (L Omega)^2) / (1 + 4 (L Omega)^2)^2, turned into
  time with Taylor's frozen turbulence at ``airspeed`` V (omega = V Omega). Each component
  is the exact discretisation of its shaping filter (the sampled continuous process:
  A_d = expm(A dt), Q_d = P - A_d P A_d^T with P the stationary covariance), started
  from the stationary distribution, so its variance is sigma^2 from the first sample.
  The whole series is drawn when the block is built, from a ``numpy.random.Generator``.
* **turbulence_model**: ``series`` (above: one series in time at ``turbulence_airspeed``,
  the same for every vehicle of a fleet) or ``field``
  (:class:`standoff_mj.world.dryden_field.DrydenField`: one frozen field with the same
  scales and intensities, carried by the mean wind at ``turbulence_altitude`` and sampled
  at each vehicle's position; its turbulence passes each vehicle at that vehicle's own
  airspeed, and two vehicles' turbulence is correlated by their separation).
* **gust**: the full 1-cosine shape g(t) = A (1 - cos(2 pi (t - t0) / d)) / 2 on
  [t0, t0 + d], repeated every ``period`` [s] (inf: once).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from standoff_mj.world.dryden_field import DrydenField
from standoff_mj.world.wind_params import (  # noqa: F401  (re-exported)
    SEVERITIES,
    WindParams,
    log_shear_factor,
)

__all__ = [
    "SEVERITIES",
    "DrydenScales",
    "dryden_low_altitude",
    "dryden_psd",
    "DrydenGenerator",
    "one_minus_cosine",
    "log_shear_factor",
    "WindParams",
    "WindField",
]

FT = 0.3048  # m per ft
KT = 0.514444  # m/s per knot


@dataclass(frozen=True)
class DrydenScales:
    """Length scales L_u, L_v, L_w [m] (MIL-HDBK-1797 form: lateral and vertical spectra
    use 2 L) and intensities sigma_u, sigma_v, sigma_w [m/s]."""

    length_m: tuple[float, float, float]
    sigma: tuple[float, float, float]


def dryden_low_altitude(altitude_m: float, severity: str) -> DrydenScales:
    """MIL-HDBK-1797 low-altitude scales and intensities at ``altitude_m`` [m above ground]
    for ``severity`` (light / moderate / severe). The handbook's form holds for
    10-1000 ft; the altitude is clipped to that range."""
    if severity not in SEVERITIES:
        raise ValueError(f"severity must be one of {', '.join(SEVERITIES)}, got {severity!r}")
    if not (math.isfinite(altitude_m) and altitude_m >= 0):
        raise ValueError(f"altitude must be >= 0 m, got {altitude_m!r}")
    h = min(1000.0, max(10.0, altitude_m / FT))
    c = 0.177 + 0.000823 * h
    lu = h / c**1.2 * FT
    sw = 0.1 * SEVERITIES[severity] * KT
    su = sw / c**0.4
    return DrydenScales((lu, lu / 2.0, h * FT / 2.0), (su, su, sw))


def dryden_psd(freq_hz, length_m: float, sigma: float, airspeed: float, lateral: bool):
    """One-sided temporal PSD [(m/s)^2/Hz] of a Dryden component at ``freq_hz``
    (longitudinal if not ``lateral``; lateral/vertical form otherwise)."""
    f = np.asarray(freq_hz, dtype=float)
    x = length_m * 2.0 * math.pi * f / airspeed  # L Omega
    base = sigma**2 * 2.0 * length_m / (math.pi * airspeed) * 2.0 * math.pi  # per Hz
    if lateral:
        return base * (1.0 + 12.0 * x * x) / (1.0 + 4.0 * x * x) ** 2
    return base / (1.0 + x * x)


def _shaping_filter(length_m: float, airspeed: float, lateral: bool):
    """Continuous state space (A, B, C) of a Dryden shaping filter, unscaled."""
    tau = length_m / airspeed
    if not lateral:
        return np.array([[-1.0 / tau]]), np.array([[1.0]]), np.array([[1.0]])
    # H(s) = (1 + 2 sqrt(3) tau s) / (1 + 2 tau s)^2, controllable canonical form.
    a = 2.0 * tau
    b = 2.0 * math.sqrt(3.0) * tau
    A = np.array([[0.0, 1.0], [-1.0 / a**2, -2.0 / a]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, b]]) / a**2
    return A, B, C


class DrydenGenerator:
    """Samples of one Dryden component at period ``dt`` [s]: ``sample(n, rng)`` -> (n,) [m/s].

    Exact discretisation of the shaping filter scaled to variance sigma^2 (module docstring).
    """

    def __init__(self, length_m: float, sigma: float, airspeed: float, dt: float, lateral: bool):
        for name, v in (("length", length_m), ("airspeed", airspeed), ("dt", dt)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"DrydenGenerator: {name} must be > 0, got {v!r}")
        A, B, C = _shaping_filter(length_m, airspeed, lateral)
        P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
        C = C * (sigma / math.sqrt(float((C @ P @ C.T)[0, 0]))) if sigma > 0 else C * 0.0
        Ad = scipy.linalg.expm(A * dt)
        Qd = P - Ad @ P @ Ad.T
        Qd = 0.5 * (Qd + Qd.T)
        self.A, self.C, self.P = Ad, C, P
        self.G = np.linalg.cholesky(Qd + 1e-300 * np.eye(len(Qd)))
        self.Lp = np.linalg.cholesky(P)
        self.sigma, self.dt = float(sigma), float(dt)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` consecutive samples, the first from the stationary distribution."""
        import scipy.signal  # here: ~3 s to import, and config.scenario imports this module

        k = self.A.shape[0]
        x0 = self.Lp @ rng.standard_normal(k)
        noise = rng.standard_normal((k, n))
        # x_{j+1} = A x_j + G e_j, y_j = C x_j, as linear filters (scipy's lfilter in C).
        y = np.zeros(n)
        for i in range(k):
            num, den = scipy.signal.ss2tf(self.A, self.G, self.C, np.zeros((1, k)), input=i)
            y += scipy.signal.lfilter(num[0], den, noise[i])
        # The free response C A^j x0: the same recursion started from y_{-1}, y_{-2}.
        ainv = np.linalg.inv(self.A)
        past = [float((self.C @ np.linalg.matrix_power(ainv, m + 1) @ x0)[0]) for m in range(k)]
        _, den = scipy.signal.ss2tf(self.A, self.G, self.C, np.zeros((1, k)), input=0)
        zi = scipy.signal.lfiltic([1.0], den, past)
        y += scipy.signal.lfilter([1.0], den, np.zeros(n), zi=zi)[0]
        return y


def one_minus_cosine(t, start: float, duration: float, period: float = math.inf):
    """The 1-cosine gust shape in [0, 1]: (1 - cos(2 pi (t - start) / duration)) / 2 on
    [start, start + duration], repeated every ``period`` [s]; 0 elsewhere."""
    tt = np.asarray(t, dtype=float) - start
    if math.isfinite(period):
        tt = np.where(tt >= 0, np.mod(tt, period), tt)
    inside = (tt >= 0) & (tt <= duration)
    return np.where(inside, 0.5 * (1.0 - np.cos(2.0 * math.pi * tt / duration)), 0.0)


class WindField:
    """World block: the wind of every vehicle at ``rate_hz`` (module docstring).

    sim: the :class:`standoff_mj.world.physics.Simulation` of vehicle 0; duration [s] of the
    run (the turbulence series is drawn for it); rng: the block's own
    ``numpy.random.Generator``; vehicles: every vehicle's Simulation, vehicle 0 first
    (default: ``sim`` alone); air: a fleet's :class:`standoff_mj.world.air.FleetAir`, which
    gets each further vehicle's wind (needed for two or more vehicles).

    Each vehicle's wind is its own: the shear at its own height, and with
    ``turbulence_model = "field"`` the :class:`standoff_mj.world.dryden_field.DrydenField`
    at its own position (``"series"``: one turbulence series for all). Vehicle 0's wind goes
    to ``option/wind`` (MuJoCo's fluid model, the rotor block); a further vehicle's goes to
    ``air.offset_w`` as its difference from vehicle 0's.

    Log columns ``wind`` [m/s, world ENU]: the wind at vehicle 0; in a fleet also
    ``fleet_wind`` (N, 3): every vehicle's.
    """

    def __init__(
        self,
        params: WindParams,
        sim,
        duration: float,
        rng: np.random.Generator,
        vehicles: Sequence | None = None,
        air=None,
    ):
        p = self.params = params
        self.sim = sim
        self.vehicles = tuple(vehicles) if vehicles is not None else (sim,)
        if not self.vehicles or self.vehicles[0] is not sim:
            raise ValueError("WindField: vehicles must start with sim (vehicle 0)")
        n_veh = len(self.vehicles)
        if (n_veh > 1) != (air is not None) or (air is not None and len(air.sims) != n_veh):
            need = "a FleetAir of as many" if n_veh > 1 else "no FleetAir"
            raise ValueError(f"WindField: {n_veh} vehicle(s) need {need}")
        self.air = air
        self.rate_hz = float(p.update_hz)
        dt = 1.0 / self.rate_hz
        sx, sy = p.velocity[0], p.velocity[1]
        sh = math.hypot(sx, sy)
        cu, su = (sx / sh, sy / sh) if sh > 0 else (1.0, 0.0)
        n = int(math.ceil(duration * self.rate_hz)) + 2
        self.turbulence_w = np.zeros((n, 3))
        self.scales = None
        self.field: DrydenField | None = None
        if p.turbulence != "none":
            sc = self.scales = dryden_low_altitude(p.turbulence_altitude, p.turbulence)
            if p.turbulence_model == "field":
                carry = self.mean_at(p.turbulence_altitude)
                self.field = DrydenField(sc, carry, rng, p.turbulence_modes)
            else:
                comp = [
                    DrydenGenerator(sc.length_m[i], sc.sigma[i], p.turbulence_airspeed, dt, i > 0)
                    .sample(n, rng)
                    for i in range(3)
                ]  # fmt: skip
                u, v, w = comp
                self.turbulence_w[:, 0] = cu * u - su * v
                self.turbulence_w[:, 1] = su * u + cu * v
                self.turbulence_w[:, 2] = w
        self._wind = sim.model.opt.wind
        self._qpos = sim.data.qpos
        self._adr = [v._qadr for v in self.vehicles]
        if n_veh > 1:
            self.log_columns = {"wind": (3,), "fleet_wind": (n_veh, 3)}
        self.reset()

    log_columns = {"wind": (3,)}

    def reset(self) -> None:
        """Back to the wind at t = 0 (the series is the run's: not redrawn)."""
        q = self._qpos
        self.vehicle_wind = [self.mean_at(float(q[a + 2])) for a in self._adr]
        self.wind_w = self.vehicle_wind[0]

    def mean_at(self, z: float) -> tuple[float, float, float]:
        """The steady wind with shear at height ``z`` [m] (no turbulence, no gust)."""
        p = self.params
        s = p.velocity
        if p.shear == "log":
            f = log_shear_factor(z, p.shear_reference_height, p.roughness_length)
            return (s[0] * f, s[1] * f, s[2])
        return (s[0], s[1], s[2])

    def gust(self, t: float) -> tuple[float, float, float]:
        """The gust at time ``t`` [s], world ENU [m/s]."""
        p = self.params
        g = float(one_minus_cosine(t, p.gust_start, p.gust_duration, p.gust_period))
        a = p.gust_amplitude
        return (a[0] * g, a[1] * g, a[2] * g)

    def update(self, t: float) -> None:
        q = self._qpos
        gx, gy, gz = self.gust(t) if any(self.params.gust_amplitude) else (0.0, 0.0, 0.0)
        if self.field is not None:
            vel = self.field.velocity
            turb = [vel(float(q[a]), float(q[a + 1]), float(q[a + 2]), t) for a in self._adr]
        else:
            k = min(int(round(t * self.rate_hz)), len(self.turbulence_w) - 1)
            turb = [self.turbulence_w[k].tolist()] * len(self._adr)
        winds = []
        for a, (tx, ty, tz) in zip(self._adr, turb, strict=True):
            mx, my, mz = self.mean_at(float(q[a + 2]))
            winds.append((mx + gx + tx, my + gy + ty, mz + gz + tz))
        wind = winds[0]
        self._wind[:] = wind  # one numpy call
        self.wind_w = wind
        self.vehicle_wind = winds
        if self.air is not None:
            off = self.air.offset_w
            for i in range(1, len(winds)):
                w = winds[i]
                off[i] = (w[0] - wind[0], w[1] - wind[1], w[2] - wind[2])

    def log_row(self, t: float) -> tuple:
        if self.air is None:
            return self.wind_w
        return (*self.wind_w, *(x for w in self.vehicle_wind for x in w))
