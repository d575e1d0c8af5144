"""A Dryden turbulence field in space: one frozen field that every vehicle samples where it is.

The time series of :class:`standoff_mj.world.wind.DrydenGenerator` is the turbulence on one
path flown at one fixed airspeed. :class:`DrydenField` is the turbulence itself, a random
velocity field u(x, t) [m/s, world ENU], so that

* two vehicles see turbulence correlated by their separation: along the separation
  f(r) = exp(-r / L), across it g(r) = (1 - r / (2 L)) exp(-r / L) (Dryden's correlations);
* each vehicle's turbulence passes it at its own airspeed: the field is carried by the mean
  wind W (Taylor's frozen turbulence), so a vehicle at x(t) samples it at x(t) - W t and
  crosses it at dx/dt - W.

Along any horizontal line the one-dimensional spectra are MIL-HDBK-1797's low-altitude
Dryden forms (:func:`standoff_mj.world.wind.dryden_psd`) in the path's own axes, as the
handbook defines them: the component along the path has Phi_u, the horizontal one across
it Phi_v, the vertical one Phi_w.

Construction (Kraichnan 1970, random Fourier modes): an isotropic, divergence-free field

    u(x) = sigma sqrt(3 / (2 N)) sum_n [ (a_n x k^_n) cos(k_n . x + w_n t)
                                       + (b_n x k^_n) sin(k_n . x + w_n t) ]

with a_n, b_n ~ N(0, I), directions k^_n uniform on the sphere and wavenumbers |k_n| from
Dryden's energy spectrum E(k) = (8 / pi) sigma^2 L (L k)^4 / (1 + (L k)^2)^3, whose
longitudinal and transverse spectra are Phi_u (length L) and Phi_v (length L / 2): its
covariance at any separation is that of the isotropic field with E, for any N (in the
ensemble). The wavenumbers are stratified: theta = atan(L k) has density sin^4 theta, and
mode n takes the quantile (n + U_n) / N of it, U_n uniform. Wavelengths under
``MIN_WAVELENGTH_M`` are not drawn (eddies smaller than the airframe average out over it;
they hold 0.1 % of the variance at L = 260 m, given to the longer ones so that the
variance stays sigma^2).

The handbook's low-altitude turbulence is not isotropic (sigma_w < sigma_u, L_w < L_u), so
two such fields are drawn: the horizontal components are the x, y components of one with
(L_u, sigma_u) (the handbook's L_u = 2 L_v holds for it), the vertical component the z
component of another with (2 L_w, sigma_w).

``sweeping`` (on by default) lets each mode's phase drift at w_n = sigma k_n c_n, c_n ~
N(0, 1): the small eddies carried about by the large ones (Tennekes 1975), so that
turbulence still changes for a vehicle that hovers in still air; at an airspeed V it shifts
the along-path spectrum by a fraction of order (sigma / V)^2.
"""

from __future__ import annotations

import math

import numpy as np

from standoff_mj.jit import kernel_set

__all__ = ["MIN_WAVELENGTH_M", "IsotropicModes", "DrydenField", "field_velocity", "compiled"]

MIN_WAVELENGTH_M = 1.0  # [m] the shortest eddy drawn (the airframe's ~0.5 m span averages it)


def _theta_cdf(theta: np.ndarray) -> np.ndarray:
    """Integral of sin^4 over [0, theta], over its integral 3 pi / 16 on [0, pi / 2]."""
    return (3.0 * theta / 8.0 - np.sin(2.0 * theta) / 4.0 + np.sin(4.0 * theta) / 32.0) / (
        3.0 * math.pi / 16.0
    )


def dryden_wavenumbers(
    n: int, length_m: float, rng: np.random.Generator, k_max: float = math.inf
) -> np.ndarray:
    """``n`` stratified wavenumbers [rad/m] of Dryden's energy spectrum with length ``length_m``
    (module docstring), at most ``k_max``: theta = atan(L k) at the quantiles (i + U_i) / n
    of its density sin^4 on [0, atan(L k_max)], found by bisection."""
    top = math.atan(length_m * k_max) if math.isfinite(k_max) else 0.5 * math.pi
    q = (np.arange(n) + rng.random(n)) / n * float(_theta_cdf(np.array(top)))
    lo, hi = np.zeros(n), np.full(n, top)
    for _ in range(60):  # 2^-60 of pi / 2: below a double's resolution of theta
        mid = 0.5 * (lo + hi)
        below = _theta_cdf(mid) < q
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return np.tan(0.5 * (lo + hi)) / length_m


class IsotropicModes:
    """One isotropic Dryden field of length ``length_m`` [m] and intensity ``sigma`` [m/s]
    per component, as ``n_modes`` random Fourier modes (module docstring).

    Attributes: ``k`` (N, 3) wave vectors [rad/m], ``p``, ``q`` (N, 3) the cos and sin
    amplitudes [m/s], ``omega`` (N,) phase rates [rad/s]; :func:`field_velocity` sums them.
    """

    def __init__(
        self,
        length_m: float,
        sigma: float,
        rng: np.random.Generator,
        n_modes: int = 128,
        sweeping: bool = True,
    ) -> None:
        for name, v in (("length_m", length_m), ("sigma", sigma)):
            if not (math.isfinite(v) and v >= 0) or (name == "length_m" and v == 0):
                raise ValueError(f"IsotropicModes: {name} must be > 0, got {v!r}")
        if not (isinstance(n_modes, int) and n_modes >= 1):
            raise ValueError(f"IsotropicModes: n_modes must be an int >= 1, got {n_modes!r}")
        n = n_modes
        kmag = dryden_wavenumbers(n, length_m, rng, 2.0 * math.pi / MIN_WAVELENGTH_M)
        d = rng.standard_normal((n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)  # uniform on the sphere
        c = sigma * math.sqrt(1.5 / n)
        self.k = kmag[:, None] * d
        self.p = c * np.cross(rng.standard_normal((n, 3)), d)
        self.q = c * np.cross(rng.standard_normal((n, 3)), d)
        self.omega = sigma * kmag * rng.standard_normal(n) if sweeping else np.zeros(n)
        self.length_m, self.sigma = float(length_m), float(sigma)


def field_velocity(
    x: float,
    y: float,
    z: float,
    t: float,
    kh: np.ndarray,
    oh: np.ndarray,
    ch: np.ndarray,
    kv: np.ndarray,
    ov: np.ndarray,
    cv: np.ndarray,
    out: np.ndarray,
) -> None:
    """The field's velocity at (x, y, z) [m, in the field's frame: world ENU minus the
    advection] and time t [s] into ``out`` (3,) [m/s]: the horizontal modes' x, y
    components and the vertical modes' z (:class:`DrydenField`). kh, kv (N, 3) wave vectors
    [rad/m]; oh, ov (N,) phase rates [rad/s]; ch (N, 4) the horizontal modes' cos and sin
    amplitudes (p_x, p_y, q_x, q_y) [m/s], cv (N, 2) the vertical ones' (p_z, q_z)."""
    ux = 0.0
    uy = 0.0
    for n in range(kh.shape[0]):
        ph = kh[n, 0] * x + kh[n, 1] * y + kh[n, 2] * z + oh[n] * t
        c = math.cos(ph)
        s = math.sin(ph)
        ux += c * ch[n, 0] + s * ch[n, 2]
        uy += c * ch[n, 1] + s * ch[n, 3]
    uz = 0.0
    for n in range(kv.shape[0]):
        ph = kv[n, 0] * x + kv[n, 1] * y + kv[n, 2] * z + ov[n] * t
        uz += math.cos(ph) * cv[n, 0] + math.sin(ph) * cv[n, 1]
    out[0] = ux
    out[1] = uy
    out[2] = uz


@kernel_set
def compiled(numba) -> dict:
    """:func:`field_velocity` compiled by numba, once per process, where a field is built
    (:mod:`standoff_mj.jit`)."""
    f, v, m = numba.float64, numba.float64[::1], numba.float64[:, ::1]
    return {field_velocity: numba.void(f, f, f, f, m, v, m, m, v, m, v)}


class DrydenField:
    """MIL-HDBK-1797 low-altitude turbulence as a field carried by the mean wind.

    scales: :class:`standoff_mj.world.wind.DrydenScales` (L_u, L_v, L_w [m]; sigma_u, sigma_v,
    sigma_w [m/s]); advection_w [m/s, world ENU]: the mean wind that carries the field
    (horizontal; its vertical part is ignored); rng: the field's own generator.

    ``at(x_w, t)``: x_w (M, 3) points [m, world ENU] at time t [s] -> (M, 3) turbulence
    [m/s, world ENU]; the field is sampled at x_w - W t (:func:`field_velocity`, compiled;
    ``compiled=False``: interpreted, the same bits).
    """

    def __init__(
        self,
        scales,
        advection_w,
        rng: np.random.Generator,
        n_modes: int = 128,
        sweeping: bool = True,
        compiled: bool = True,
    ) -> None:
        lu, _, lw = scales.length_m
        su, _, sw = scales.sigma
        self.horizontal = h = IsotropicModes(lu, su, rng, n_modes, sweeping)
        self.vertical = v = IsotropicModes(2.0 * lw, sw, rng, n_modes, sweeping)
        self.advection_w = np.array([advection_w[0], advection_w[1], 0.0], dtype=float)
        self.scales = scales
        # What each component reads: the horizontal modes' x, y and the vertical ones' z.
        self._args = (
            np.ascontiguousarray(h.k), np.ascontiguousarray(h.omega),
            np.ascontiguousarray(np.column_stack([h.p[:, 0], h.p[:, 1], h.q[:, 0], h.q[:, 1]])),
            np.ascontiguousarray(v.k), np.ascontiguousarray(v.omega),
            np.ascontiguousarray(np.column_stack([v.p[:, 2], v.q[:, 2]])),
        )  # fmt: skip
        self._fn = _compiled_field_velocity() if compiled else field_velocity
        self._out = np.zeros(3)

    def velocity(self, x: float, y: float, z: float, t: float) -> tuple[float, float, float]:
        """The turbulence [m/s, world ENU] at the point (x, y, z) [m, world ENU] at time t
        [s]."""
        a = self.advection_w
        self._fn(x - a[0] * t, y - a[1] * t, z, t, *self._args, self._out)
        o = self._out
        return (float(o[0]), float(o[1]), float(o[2]))

    def at(self, x_w, t: float) -> np.ndarray:
        p = np.asarray(x_w, dtype=float).reshape(-1, 3)
        return np.array([self.velocity(float(r[0]), float(r[1]), float(r[2]), t) for r in p])


def _compiled_field_velocity():
    return compiled().field_velocity
