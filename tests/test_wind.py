"""Wind (world/wind.py): Dryden spectra and variance, MIL-HDBK-1797 scales, gusts, shear."""

import math

import numpy as np
import pytest
import scipy.signal

from standoff_mj.config import scenario as sc
from standoff_mj.world.wind import (
    DrydenGenerator,
    WindField,
    dryden_low_altitude,
    dryden_psd,
    log_shear_factor,
    one_minus_cosine,
)

V, DT = 20.0, 0.01


def test_mil_hdbk_1797_scales():
    # At 1000 ft the low-altitude form meets the medium-altitude one: L_u = 1000 ft,
    # sigma_u = sigma_w (0.177 + 0.000823 * 1000 = 1).
    s = dryden_low_altitude(1000 * 0.3048, "moderate")
    np.testing.assert_allclose(s.length_m, (304.8, 152.4, 152.4), rtol=1e-12)
    np.testing.assert_allclose(s.sigma, (0.1 * 30 * 0.514444,) * 3, rtol=1e-12)
    with pytest.raises(ValueError, match="severity"):
        dryden_low_altitude(100.0, "extreme")


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["u", "v", "w"])
def test_dryden_psd_and_variance(axis):
    sc_ = dryden_low_altitude(10.0, "moderate")  # short scales: the corner is in band
    L, sig = sc_.length_m[axis], sc_.sigma[axis]
    lateral = axis > 0
    n, nseg = 1_000_000, 2048
    y = DrydenGenerator(L, sig, V, DT, lateral).sample(n, np.random.default_rng(7))
    # Variance: the sampled process's is sigma^2 exactly; the estimator's relative std is
    # sqrt(2 sum rho^2 / n), rho the autocorrelation (computed from the series itself).
    yc = y - y.mean()
    spec = np.fft.rfft(yc, 2 * n)
    acf = np.fft.irfft(spec * np.conj(spec))[:n]
    acf = acf / acf[0]
    m = np.argmax(acf < 0.01) * 4
    rel = math.sqrt(2.0 * (1.0 + 2.0 * np.sum(acf[1:m] ** 2)) / n)
    assert abs(y.var() / sig**2 - 1.0) < 4.0 * rel
    # PSD: Welch, Hann, no overlap: each bin ~ chi^2 with 2K dof (K segments); bands of
    # bins averaged, at most half of them independent (Hann's main lobe). Reference: the
    # analytic PSD aliased by the sampling (the sum over images k / dt).
    f, p = scipy.signal.welch(y, fs=1 / DT, nperseg=nseg, noverlap=0, detrend=False)
    k_seg = n // nseg
    ref = sum(dryden_psd(np.abs(f + k / DT), L, sig, V, lateral) for k in range(-300, 301))
    edges = [0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 49.0]
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        band = (f >= lo) & (f < hi)
        ratio = float(np.mean(p[band] / ref[band]))
        sigma_band = 1.0 / math.sqrt(k_seg * max(1, band.sum() // 2))
        assert abs(ratio - 1.0) < 4.0 * sigma_band + 0.01, (lo, hi, ratio)  # 1 %: window


def test_same_seed_same_series():
    g = DrydenGenerator(50.0, 2.0, V, DT, True)
    a = g.sample(1000, np.random.default_rng(3))
    b = g.sample(1000, np.random.default_rng(3))
    assert np.array_equal(a, b)


def test_one_minus_cosine_gust_shape():
    t = np.array([0.9, 1.0, 1.5, 2.0, 3.0, 3.1, 5.0, 6.0])
    g = one_minus_cosine(t, start=1.0, duration=2.0, period=4.0)
    np.testing.assert_allclose(g, [0, 0, 0.5, 1.0, 0.0, 0.0, 0.0, 1.0], atol=1e-15)


def test_log_shear():
    assert log_shear_factor(6.096, 6.096, 0.0457) == 1.0
    f100 = log_shear_factor(100.0, 6.096, 0.0457)
    assert f100 == pytest.approx(math.log(100 / 0.0457) / math.log(6.096 / 0.0457))
    assert log_shear_factor(0.01, 6.096, 0.0457) == 0.0


@pytest.mark.parametrize(
    ("item", "key"),
    [
        ("rotors.tau_up=-0.01", "rotors.tau_up"),
        ("rotors.tau_down=0", "rotors.tau_down"),
        ('wind.turbulence="extreme"', "wind.turbulence"),
        ("wind.turbulence_altitude=-5", "wind.turbulence_altitude"),
        ('rotors.model="jet"', "rotors.model"),
    ],
)
def test_bad_wind_and_rotor_keys_name_the_key(scenario, item, key):
    base = scenario("paper-2d-moving")
    if item.startswith("rotors.tau"):
        base = scenario("paper-2d-moving", 'rotors.model="speed"')
    with pytest.raises(sc.ScenarioError, match=key.replace(".", r"\.")):
        sc.apply_overrides(base, [item])


def test_new_keys_round_trip(scenario):
    s = scenario("paper-2d-moving-turbulent")
    assert sc.parse_toml(sc.to_toml(s)) == s
    s2 = sc.apply_overrides(s, ["rotors.tau_up=0.02"])
    assert sc.parse_toml(sc.to_toml(s2)) == s2 and s2.rotors.tau_up == 0.02


def test_rollout_gives_the_wind_to_the_controller(scenario):
    # Issue 13: the airspeed drag feed-forward gets the wind at the vehicle (steady: at the
    # start; varying: each WindField update) without the caller wiring it.
    from standoff_mj.sim.rollout import build_rollout

    ov = ["duration=0.5", "control.velocity.drag_airspeed=true",
          'wind_observer.source="truth"']  # fmt: skip
    ro = build_rollout(scenario("crosswind", *ov))
    ro.start()
    assert ro.controller.velocity.wind_estimate_w == tuple(ro.scenario.wind.velocity)
    ro = build_rollout(scenario("paper-2d-moving-turbulent", *ov))
    ro.start()
    ro.advance(100)
    wind = next(wb for wb in ro.world if isinstance(wb, WindField))
    assert ro.controller.velocity.wind_estimate_w == wind.wind_w != (0.0, 0.0, 0.0)


def test_wind_section_is_the_blocks_params(scenario):
    # One field list: the scenario's [wind] section is a WindParams, and the WindField block
    # gets that section itself (no copy whose fields could drift from the keys).
    import dataclasses

    from standoff_mj.sim.rollout import build_rollout
    from standoff_mj.world.wind import WindParams

    assert [f.name for f in dataclasses.fields(sc.WindSpec)] == [
        f.name for f in dataclasses.fields(WindParams)
    ]
    s = scenario(
        "paper-2d-moving", "duration=0.5", "wind.gust_amplitude=[0, 3, 0]", "wind.gust_start=0.1"
    )
    wind = next(wb for wb in build_rollout(s).world if isinstance(wb, WindField))
    assert wind.params is s.wind and isinstance(s.wind, WindParams)
    assert wind.gust(0.1 + 0.5 * s.wind.gust_duration) == pytest.approx((0.0, 3.0, 0.0))
