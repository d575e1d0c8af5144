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

__all__ = ["MIN_WAVELENGTH_M", "IsotropicModes", "DrydenField"]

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

    ``velocity(x, t)``: x (M, 3) points [m], t [s] -> (M, 3) [m/s].
    Attributes: ``k`` (N, 3) wave vectors [rad/m], ``p``, ``q`` (N, 3) the cos and sin
    amplitudes [m/s], ``omega`` (N,) phase rates [rad/s].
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

    def velocity(self, x: np.ndarray, t: float) -> np.ndarray:
        ph = x @ self.k.T + self.omega * t
        return np.cos(ph) @ self.p + np.sin(ph) @ self.q


class DrydenField:
    """MIL-HDBK-1797 low-altitude turbulence as a field carried by the mean wind.

    scales: :class:`standoff_mj.world.wind.DrydenScales` (L_u, L_v, L_w [m]; sigma_u, sigma_v,
    sigma_w [m/s]); advection_w [m/s, world ENU]: the mean wind that carries the field
    (horizontal; its vertical part is ignored); rng: the field's own generator.

    ``at(x_w, t)``: x_w (M, 3) points [m, world ENU] at time t [s] -> (M, 3) turbulence
    [m/s, world ENU]; the field is sampled at x_w - W t.
    """

    def __init__(
        self,
        scales,
        advection_w,
        rng: np.random.Generator,
        n_modes: int = 128,
        sweeping: bool = True,
    ) -> None:
        lu, _, lw = scales.length_m
        su, _, sw = scales.sigma
        self.horizontal = h = IsotropicModes(lu, su, rng, n_modes, sweeping)
        self.vertical = v = IsotropicModes(2.0 * lw, sw, rng, n_modes, sweeping)
        self.advection_w = np.array([advection_w[0], advection_w[1], 0.0], dtype=float)
        self.scales = scales
        # Both fields as one set of modes: the horizontal ones feed x, y, the vertical z
        # (one cos, one sin, one product per sample).
        self._k = np.vstack([h.k, v.k]).T.copy()  # (3, 2N)
        self._omega = np.concatenate([h.omega, v.omega])
        zeros = np.zeros((n_modes, 1))
        self._p = np.vstack([np.hstack([h.p[:, :2], zeros]), np.hstack([zeros, zeros, v.p[:, 2:]])])
        self._q = np.vstack([np.hstack([h.q[:, :2], zeros]), np.hstack([zeros, zeros, v.q[:, 2:]])])

    def at(self, x_w: np.ndarray, t: float) -> np.ndarray:
        x = np.asarray(x_w, dtype=float) - self.advection_w * t
        ph = x @ self._k + self._omega * t
        return np.cos(ph) @ self._p + np.sin(ph) @ self._q
