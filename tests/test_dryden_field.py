"""The Dryden field (world/dryden_field.py): Dryden's correlations by separation, the
handbook's spectra along a path, advection by the mean wind, determinism.

Every figure here is an ensemble average over independent realizations, each a random set
of modes; the bounds are 4 standard errors of that average (estimated from the spread of
the realizations themselves) plus what the truncation of wavelengths under 1 m moves
(0.1 % of the variance, see MIN_WAVELENGTH_M)."""

import math

import numpy as np
import pytest
import scipy.signal

from standoff_mj.config import scenario as sc
from standoff_mj.world.dryden_field import DrydenField, dryden_wavenumbers
from standoff_mj.world.wind import dryden_low_altitude, dryden_psd

L = 263.0  # [m]: L_u of the light scales at 100 m


def _mean_and_bound(x: np.ndarray) -> tuple[float, float]:
    """Mean of per-realization figures and 4 standard errors of it (+ 0.002 for the tail)."""
    return float(np.mean(x)), 4.0 * float(np.std(x, ddof=1)) / math.sqrt(len(x)) + 0.002


def test_wavenumbers_follow_drydens_energy_spectrum():
    # theta = atan(L k) has density sin^4 on [0, pi/2]: E[sin^2 theta] = (5/16)/(3/8) = 5/6
    # (the moments of sin^4 and sin^6 over the quarter period). Stratified quantiles make
    # the sample mean exact to O(1/n^2); the 1 m cut (k_max L = 1652) takes the top 6e-4 rad
    # of theta, ~1e-3 of the mass where sin^2 ~ 1, and moves the mean by ~2e-4.
    k = dryden_wavenumbers(4096, L, np.random.default_rng(0), 2.0 * math.pi)
    s2 = np.mean(np.sin(np.arctan(L * k)) ** 2)
    assert abs(s2 - 5.0 / 6.0) < 2e-3, s2
    assert k.max() <= 2.0 * math.pi and k.min() > 0.0


def test_correlations_by_separation_are_drydens():
    # The field the runs sample (DrydenField, its compiled kernel): its horizontal
    # components are an isotropic field with Dryden's E(k) at L_u, so along the separation
    # f(r) = exp(-r/L_u), across it g(r) = (1 - r/(2 L_u)) exp(-r/L_u); at r = 0 both are
    # the variance.
    scales = dryden_low_altitude(100.0, "light")
    lu, su = scales.length_m[0], scales.sigma[0]
    r = np.array([0.0, 50.0, 130.0, 260.0, 520.0])
    lon, tra = [], []
    for m in range(120):
        f = DrydenField(scales, (0.0, 0.0, 0.0), np.random.default_rng(m), sweeping=False)
        x = np.random.default_rng(10_000 + m).uniform(-1e4, 1e4, (16, 3))
        u0 = f.at(x, 0.0)
        lo, tr = [], []
        for d in r:
            ur = f.at(x + (d, 0.0, 0.0), 0.0)
            lo.append(np.mean(u0[:, 0] * ur[:, 0]))
            tr.append(np.mean(u0[:, 1] * ur[:, 1]))
        lon.append(lo)
        tra.append(tr)
    lon, tra = np.array(lon) / su**2, np.array(tra) / su**2
    for j, d in enumerate(r):
        for got, ref in ((lon[:, j], math.exp(-d / lu)),
                         (tra[:, j], (1.0 - d / (2.0 * lu)) * math.exp(-d / lu))):  # fmt: skip
            mean, bound = _mean_and_bound(got)
            assert abs(mean - ref) < bound, (d, mean, ref, bound)


def test_a_path_at_airspeed_sees_the_handbooks_spectra():
    # A vehicle crossing the frozen field at V along x: the component along the path has
    # Phi_u, the horizontal one across it Phi_v, the vertical Phi_w (MIL-HDBK-1797 forms,
    # world.wind.dryden_psd), each with its own length and intensity. Sampled at 2 Hz:
    # what folds into the top band from above 1 Hz is ~1 % of it.
    scales = dryden_low_altitude(100.0, "light")
    v, fs, n = 15.0, 2.0, 8192  # [m/s], [Hz], samples: 68 min, 16 L_u of path
    t = np.arange(n) / fs
    path = np.column_stack([v * t, np.zeros(n), np.full(n, 100.0)])
    edges = np.array([0.003, 0.01, 0.03, 0.1, 0.3])  # [Hz] bands around the corners
    bands = list(zip(edges[:-1], edges[1:], strict=True))
    ratios = []  # (realization, axis, band)
    for m in range(120):  # 4 standard errors of 0.07-0.18 per band
        f = DrydenField(scales, (0.0, 0.0, 0.0), np.random.default_rng(m), sweeping=False)
        fr, pxx = scipy.signal.welch(f.at(path, 0.0).T, fs, nperseg=2048)
        row = []
        for axis in range(3):
            ref = dryden_psd(fr, scales.length_m[axis], scales.sigma[axis], v, axis > 0)
            row.append([np.sum(pxx[axis][(fr >= a) & (fr < b)]) / np.sum(ref[(fr >= a) & (fr < b)])
                        for a, b in bands])  # fmt: skip
        ratios.append(row)
    ratios = np.array(ratios)
    for axis in range(3):
        for j in range(len(bands)):
            mean, bound = _mean_and_bound(ratios[:, axis, j])
            # + 0.03: Welch's window and the 2 Hz sampling, measured on the exact Dryden
            # series (world.wind.DrydenGenerator, 400 x 68 min, the same Welch and bands):
            # band ratios 0.993-1.010 below 0.1 Hz, 1.024-1.026 in the top band.
            assert abs(mean - 1.0) < bound + 0.03, ("uvw"[axis], bands[j], mean, bound)


def test_the_mean_wind_carries_the_frozen_field():
    # Taylor: drifting with the mean wind, a point sees the same air; standing still, the
    # field passes it at the wind speed. Sweeping off: the frozen limit.
    scales = dryden_low_altitude(100.0, "light")
    w = (4.0, -3.0, 0.7)  # the vertical part does not carry the field
    f = DrydenField(scales, w, np.random.default_rng(3), sweeping=False)
    x0 = np.array([[10.0, 20.0, 100.0], [-300.0, 50.0, 80.0]])
    for t in (0.0, 13.0, 250.0):
        drift = f.at(x0 + np.array([w[0], w[1], 0.0]) * t, t)
        # Phases k.x of ~1e3 rad: a few ulps of them.
        np.testing.assert_allclose(drift, f.at(x0, 0.0), rtol=0, atol=1e-11)
    # Sweeping on: still air, a hovering point still sees the turbulence change.
    g = DrydenField(scales, (0.0, 0.0, 0.0), np.random.default_rng(3))
    series = np.array([g.at(x0[:1], t)[0] for t in np.arange(0.0, 600.0, 5.0)])
    assert np.all(series.std(axis=0) > 0.05), series.std(axis=0)


def test_components_have_their_intensities_and_are_independent():
    scales = dryden_low_altitude(100.0, "light")
    su, _, sw = scales.sigma
    var, cross = [], []
    for m in range(200):
        f = DrydenField(scales, (0.0, 0.0, 0.0), np.random.default_rng(m))
        x = np.random.default_rng(5_000 + m).uniform(-2e4, 2e4, (32, 3))
        u = f.at(x, 0.0)
        var.append(np.mean(u**2, axis=0) / np.array([su, su, sw]) ** 2)
        cross.append(np.mean(u[:, 0] * u[:, 2]) / (su * sw))
    var = np.array(var)
    for j in range(3):
        mean, bound = _mean_and_bound(var[:, j])
        assert abs(mean - 1.0) < bound, (j, mean, bound)
    mean, bound = _mean_and_bound(np.array(cross))
    assert abs(mean) < bound, (mean, bound)


def test_same_seed_same_field():
    scales = dryden_low_altitude(100.0, "light")
    x = np.array([[1.0, 2.0, 3.0]])
    a = DrydenField(scales, (2, 0, 0), np.random.default_rng(9)).at(x, 4.0)
    b = DrydenField(scales, (2, 0, 0), np.random.default_rng(9)).at(x, 4.0)
    c = DrydenField(scales, (2, 0, 0), np.random.default_rng(10)).at(x, 4.0)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


@pytest.mark.parametrize(
    "item, key",
    [
        ('wind.turbulence_model="frozen"', "wind.turbulence_model"),
        ("wind.turbulence_modes=8", "wind.turbulence_modes"),
        ("wind.turbulence_modes=100.5", "wind.turbulence_modes"),
    ],
)
def test_bad_field_keys_name_the_key(item, key):
    with pytest.raises(sc.ScenarioError, match=key.replace(".", r"\.")):
        sc.apply_overrides(sc.load("paper-2d-moving"), [item])


def test_field_kernel_compiled_equals_interpreted():
    # The same plain-Python source compiled and interpreted: the same bits, at points near
    # and far (phases from 0 to ~1e4 rad), with and without sweeping.
    scales = dryden_low_altitude(100.0, "light")
    rng = np.random.default_rng(4)
    for sweeping in (True, False):
        a = DrydenField(scales, (3.0, -1.0, 0.0), np.random.default_rng(8), sweeping=sweeping)
        b = DrydenField(scales, (3.0, -1.0, 0.0), np.random.default_rng(8), sweeping=sweeping,
                        compiled=False)  # fmt: skip
        for _ in range(300):
            x, y, z = rng.uniform(-5e3, 5e3, 3)
            t = float(rng.uniform(0.0, 2e3))
            assert a.velocity(x, y, z, t) == b.velocity(x, y, z, t)
