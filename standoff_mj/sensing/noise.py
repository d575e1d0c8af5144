"""The error model of an inertial-class sensor axis: white noise, bias instability, bias
random walk and turn-on bias (IEEE Std 952 terms), drawn from a numpy Generator.

Per sample k at period ``dt`` [s] the error on each axis is

    e_k = b0 + g_k + r_k + N / sqrt(dt) * n_k

* ``b0`` ~ N(0, turn_on_bias^2): drawn once (the residual after calibration, per power-up);
* ``g_k``: first-order Gauss-Markov bias, std ``1.076 * bias_instability`` and correlation
  time ``bias_correlation_time_s``. Its Allan deviation peaks at 0.617 sigma = 0.664 B at
  tau = 1.89 T, which is the IEEE flicker floor ``0.664 B`` of a bias instability B: the
  Gauss-Markov process stands in for flicker noise around that tau, as in most INS models;
* ``r_k``: random walk of the bias, PSD ``bias_random_walk^2`` (Allan ``K sqrt(tau / 3)``);
* ``n_k``: unit white noise; ``N = noise_density`` gives the Allan ``N / sqrt(tau)``.

The unit is the sensor's (rad/s, m/s^2, T, m); densities are per sqrt(Hz). Samples are
drawn in blocks (one Generator call per block), so a seed always gives the same record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from standoff_mj.jit import kernel_set
from standoff_mj.params import key
from standoff_mj.validate import non_negative, positive

__all__ = ["ErrorSpec", "ImuErrorSpec", "ErrorProcess", "GM_STD_PER_B", "allan_deviation"]

# Gauss-Markov std per unit bias instability B: its Allan peak 0.6171 sigma equals 0.6643 B.
GM_STD_PER_B = 0.6643 / 0.6171
_BLOCK = 256


def gauss_markov(z: np.ndarray, drive: float, phi: float, state: np.ndarray,
                 out: np.ndarray) -> None:  # fmt: skip
    """First-order Gauss-Markov samples ``out[k] = drive z[k] + phi out[k - 1]``, per axis
    (``z``, ``out``: (n, axes)), as scipy's ``lfilter([drive], [1, -phi], z, axis=0,
    zi=state)`` computes them, bit for bit: ``y = z drive + s; s = y phi`` with ``s``
    starting at ``state`` (axes,), which holds the filter's final state after the call.
    Here instead of lfilter: importing scipy.signal took 0.7 s of the first realistic run."""
    for a in range(z.shape[1]):
        s = state[a]
        for k in range(z.shape[0]):
            y = z[k, a] * drive + s
            out[k, a] = y
            s = y * phi
        state[a] = s


@kernel_set
def compiled(numba) -> dict:
    """:func:`gauss_markov` compiled by numba (once per process; :mod:`standoff_mj.jit`)."""
    f, c = numba.float64, numba.float64[:, ::1]
    return {gauss_markov: numba.void(c, f, f, numba.float64[::1], c)}


@dataclass(frozen=True, slots=True)
class ErrorSpec:
    """Error figures of one sensor (the same on each axis).

    noise_density: white noise N [unit/sqrt(Hz)] >= 0. bias_instability: B [unit] >= 0
    (Allan floor 0.664 B). bias_correlation_time_s: T of the Gauss-Markov bias [s] > 0.
    bias_random_walk: K [unit/s/sqrt(Hz)] >= 0. turn_on_bias: 1-sigma constant bias [unit]
    >= 0. All zero: an ideal sensor.
    """

    # The keys' units and meanings name the sensor: each subclass fills these in.
    KEY_VARS: ClassVar[dict[str, str]] = {"unit": "unit", "sensor": "sensor"}

    noise_density: float = field(
        default=0.0, metadata=key("{unit}/sqrt(Hz)", "{sensor} white noise density")
    )
    bias_instability: float = field(
        default=0.0, metadata=key("{unit}", "{sensor} bias instability B (Allan floor 0.664 B)")
    )
    bias_correlation_time_s: float = field(
        default=100.0, metadata=key("s", "{sensor} bias correlation time (Gauss-Markov)")
    )
    bias_random_walk: float = field(
        default=0.0, metadata=key("{unit}/s/sqrt(Hz)", "{sensor} bias random walk")
    )
    turn_on_bias: float = field(
        default=0.0, metadata=key("{unit}", "{sensor} 1-sigma turn-on bias (per seed)")
    )

    def __post_init__(self) -> None:
        own = type(self).__name__
        for name in ("noise_density", "bias_instability", "bias_random_walk", "turn_on_bias"):
            non_negative(own, name, getattr(self, name))
        positive(own, "bias_correlation_time_s", self.bias_correlation_time_s)

    @property
    def ideal(self) -> bool:
        """True when every error is zero."""
        return not (
            self.noise_density or self.bias_instability or self.bias_random_walk
            or self.turn_on_bias
        )  # fmt: skip

    def white_std(self, dt: float) -> float:
        """Per-sample white-noise std at period ``dt`` [s]: N / sqrt(dt) [unit]."""
        return self.noise_density / math.sqrt(dt)

    @property
    def gm_std(self) -> float:
        """Steady-state std of the Gauss-Markov bias [unit]."""
        return GM_STD_PER_B * self.bias_instability

    def bias_std(self, t: float) -> float:
        """1-sigma of the whole bias at time ``t`` [s] after power-up [unit]."""
        return math.sqrt(self.turn_on_bias**2 + self.gm_std**2 + self.bias_random_walk**2 * t)


@dataclass(frozen=True, slots=True)
class ImuErrorSpec(ErrorSpec):
    """:class:`ErrorSpec` plus three inertial errors the navigator does not model (issue #25;
    all zero: none, and the sensor is the :class:`ErrorSpec` one bit for bit).

    scale_factor_ppm: 1-sigma per-axis scale-factor error [ppm] >= 0, drawn once per seed.
    misalignment_rad: 1-sigma of each of the six off-diagonal axis couplings [rad] >= 0,
    drawn once per seed (non-orthogonal sensing axes and the board's mounting).
    The reading is ``(I + diag(s) + M) x_true + e`` with ``e`` the :class:`ErrorSpec` error.
    thermal_drift: 1-sigma per axis of the warm-up bias change [unit] >= 0, drawn once; the
    bias follows ``d (1 - exp(-t / thermal_time_constant_s))`` (a deterministic warm-up,
    the die heating after power-up; its rate at power-up is ``d / tau``).
    thermal_time_constant_s: that warm-up's time constant [s] > 0.
    """

    scale_factor_ppm: float = field(
        default=0.0,
        metadata=key("ppm", "{sensor} scale-factor error per axis, 1-sigma, fixed per seed"),
    )
    misalignment_rad: float = field(
        default=0.0,
        metadata=key(
            "rad", "{sensor} axis misalignment per off-diagonal term, 1-sigma, fixed per seed"
        ),
    )
    thermal_drift: float = field(
        default=0.0,
        metadata=key("{unit}", "{sensor} warm-up bias change per axis, 1-sigma, fixed per seed"),
    )
    thermal_time_constant_s: float = field(
        default=600.0, metadata=key("s", "{sensor} warm-up bias drift time constant")
    )

    def __post_init__(self) -> None:
        ErrorSpec.__post_init__(self)  # (slots: no zero-argument super())
        own = type(self).__name__
        for name in ("scale_factor_ppm", "misalignment_rad", "thermal_drift"):
            non_negative(own, name, getattr(self, name))
        positive(own, "thermal_time_constant_s", self.thermal_time_constant_s)

    @property
    def unmodelled(self) -> bool:
        """True when any of the errors the navigator does not model is on."""
        return bool(self.scale_factor_ppm or self.misalignment_rad or self.thermal_drift)

    @property
    def ideal(self) -> bool:
        """True when every error is zero."""
        return ErrorSpec.ideal.fget(self) and not self.unmodelled

    def draw(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One seed's fixed errors: the 3 x 3 axis matrix ``I + diag(s) + M`` [-] and the
        warm-up bias change ``d`` (3,) [unit]; 12 normal draws from ``rng``, in that order
        (scale factors, misalignments xy xz yx yz zx zy, drifts)."""
        z = rng.standard_normal(12)
        c = np.eye(3) + np.diag(z[:3] * self.scale_factor_ppm * 1e-6)
        off = [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]
        for k, (i, j) in enumerate(off):
            c[i, j] = z[3 + k] * self.misalignment_rad
        return c, z[9:12] * self.thermal_drift


class ErrorProcess:
    """Samples of :class:`ErrorSpec` on ``axes`` axes at period ``dt`` [s].

    ``next()`` returns the error of the next sample (tuple of ``axes`` floats);
    ``record(n)`` returns ``n`` consecutive samples at once ((n, axes) array, the same
    stream as ``next``). The turn-on bias and the Gauss-Markov start (its stationary
    distribution) are drawn at construction.
    """

    def __init__(self, spec: ErrorSpec, dt: float, rng: np.random.Generator, axes: int = 3):
        positive("ErrorProcess", "dt", dt)
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"ErrorProcess.rng must be a numpy.random.Generator, got {rng!r}")
        self.spec, self.dt, self.axes, self._rng = spec, float(dt), int(axes), rng
        self.turn_on = rng.standard_normal(axes) * spec.turn_on_bias
        self._phi = math.exp(-dt / spec.bias_correlation_time_s)
        self._gm_drive = spec.gm_std * math.sqrt(1.0 - self._phi**2)
        self._gm = rng.standard_normal(axes) * spec.gm_std
        self._rw = np.zeros(axes)
        self._rw_step = spec.bias_random_walk * math.sqrt(dt)
        self._white = spec.white_std(dt)
        self._buf: list = []
        self._i = _BLOCK
        self.bias = self.turn_on.copy()  # the bias of the latest sample [unit]

    def record(self, n: int) -> np.ndarray:
        """``n`` consecutive error samples, (n, axes)."""
        z = self._rng.standard_normal((3, n, self.axes))
        gm = np.empty((n, self.axes))
        zi = self._phi * self._gm
        compiled().gauss_markov(z[0], self._gm_drive, self._phi, zi, gm)
        self._gm = zi / self._phi if self._phi > 0 else gm[-1]
        rw = self._rw + np.cumsum(self._rw_step * z[1], axis=0)
        self._rw = rw[-1].copy()
        bias = self.turn_on + gm + rw
        self.bias = bias[-1].copy()
        self._last_bias = bias
        return bias + self._white * z[2]

    def next(self) -> tuple[float, ...]:
        """The error of the next sample (``axes`` floats)."""
        if self._i >= _BLOCK:
            self._buf = self.record(_BLOCK).tolist()
            self._biases = self._last_bias.tolist()
            self._i = 0
        i = self._i
        self._i = i + 1
        self.bias = self._biases[i]
        return self._buf[i]


def allan_deviation(x: np.ndarray, dt: float, taus: np.ndarray) -> np.ndarray:
    """Overlapping Allan deviation of the rate record ``x`` (n,) sampled at ``dt`` [s] at the
    averaging times ``taus`` [s] (rounded to whole samples)."""
    theta = np.concatenate([[0.0], np.cumsum(x)]) * dt
    n = len(x)
    out = np.empty(len(taus))
    for i, tau in enumerate(taus):
        m = max(1, int(round(tau / dt)))
        d = theta[2 * m :] - 2.0 * theta[m : n + 1 - m] + theta[: n + 1 - 2 * m]
        out[i] = math.sqrt(np.mean(d * d) / (2.0 * (m * dt) ** 2))
    return out
