"""Issue #12: sensor error models against their spec, the own-state estimator's
consistency, the realistic closed loop, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from standoff_mj.app import cli
from standoff_mj.config import scenario as sc
from standoff_mj.estimation.ekf import chi2_ppf
from standoff_mj.estimation.nav import InsGnssNavigator, NavParams, attitude_error
from standoff_mj.sensing.gnss import Gnss, GnssSpec
from standoff_mj.sensing.noise import GM_STD_PER_B, ErrorProcess, ErrorSpec, allan_deviation
from standoff_mj.sensing.profiles import REALISTIC
from standoff_mj.world.physics import Simulation


def _avar_model(spec: ErrorSpec, tau: np.ndarray) -> np.ndarray:
    """Analytic Allan variance of white + Gauss-Markov + random walk (IEEE 952)."""
    T, s = spec.bias_correlation_time_s, spec.gm_std
    x = tau / T
    gm = 2.0 * s * s / x * (1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * x))
    return spec.noise_density**2 / tau + gm + spec.bias_random_walk**2 * tau / 3.0


@pytest.mark.parametrize("which", ["gyro", "accel"])
def test_imu_noise_density_and_bias_instability_from_allan(which):
    # 30 h of a static 10 Hz record of the realistic figures: the Allan deviation of the
    # record recovers N (at tau = 1 s, where white noise is 99.9 % of the variance) and,
    # after the white part is taken off, the bias-instability floor 0.664 B at 1.89 T.
    spec = getattr(REALISTIC, which)
    # Same N and T, B raised so its floor stands clear of N / sqrt(tau) at tau = 1.89 T
    # (the realistic B lies below the white noise there: it cannot be seen in any record).
    spec_b = type(spec)(spec.noise_density, 40.0 * spec.noise_density / math.sqrt(1.89 * 300.0),
                        300.0, 0.0, 0.0)  # fmt: skip
    dt = 0.1
    for s in (spec, spec_b):
        x = ErrorProcess(s, dt, np.random.default_rng(7), axes=1).record(1_080_000)[:, 0]
        taus = np.array([1.0, 1.89 * s.bias_correlation_time_s])
        ad = allan_deviation(x, dt, taus)
        # tau = 1 s: 1e6 clusters -> ~0.1 % relative std of the estimate; 2 % covers it.
        n_hat = ad[0] * math.sqrt(taus[0])
        assert n_hat == pytest.approx(s.noise_density, rel=0.02)
        # tau = 567 s: ~190 independent clusters -> ~7 % std of the Allan deviation;
        # 25 % is 3.5 sigma.
        model = np.sqrt(_avar_model(s, taus))
        assert ad[1] == pytest.approx(model[1], rel=0.25)
    # The bias instability itself, from the record with a visible floor.
    x = ErrorProcess(spec_b, dt, np.random.default_rng(8), axes=1).record(1_080_000)[:, 0]
    tau = np.array([1.89 * 300.0])
    avar = allan_deviation(x, dt, tau) ** 2 - spec_b.noise_density**2 / tau
    b_hat = math.sqrt(avar[0]) / 0.6171 / GM_STD_PER_B  # AD peak 0.617 sigma_GM
    assert b_hat == pytest.approx(spec_b.bias_instability, rel=0.25)


def test_turn_on_bias_is_drawn_per_seed_and_constant():
    spec = ErrorSpec(turn_on_bias=0.01)
    b = np.array([ErrorProcess(spec, 0.01, np.random.default_rng(i)).turn_on for i in range(400)])
    # std of 1200 draws: 2 % relative std; 8 % is 4 sigma.
    assert b.std() == pytest.approx(0.01, rel=0.08)
    rec = ErrorProcess(spec, 0.01, np.random.default_rng(1)).record(100)
    assert np.ptp(rec, axis=0) == pytest.approx(0.0, abs=1e-15)


def test_gnss_noise_bias_and_latency(sim):
    spec = GnssSpec(rate_hz=5.0, latency_s=0.1, horizontal_noise_m=0.3, vertical_noise_m=0.5,
                    horizontal_bias_m=0.8, vertical_bias_m=1.5, bias_correlation_time_s=20.0,
                    velocity_noise_m_s=0.05)  # fmt: skip
    sim.reset((0.0, 0.0, 50.0))
    g = Gnss(sim.model, sim.data, spec, np.random.default_rng(3))
    fixes = []
    for k in range(50_000):  # polled every 0.1 s (a whole number of epochs per poll pair)
        t = k * 0.1
        f = g.poll(t)
        if f is not None:
            assert f.t_fix == pytest.approx(t - spec.latency_s, abs=1e-9)
            fixes.append(f.position_w)
        if len(fixes) >= 20000:
            break
    e = np.array(fixes) - np.array(sim.data.sensordata[sim.model.sensor("imu_pos").adr[0] :][:3])
    # Total std = sqrt(noise^2 + bias^2); 20 000 fixes over 4000 s = 200 bias correlation
    # times -> ~5 % std of the estimate; 20 % is 4 sigma.
    assert e[:, 0].std() == pytest.approx(math.hypot(0.3, 0.8), rel=0.2)
    assert e[:, 2].std() == pytest.approx(math.hypot(0.5, 1.5), rel=0.2)
    # Fix-to-fix differences see the white noise (and a little bias drift).
    assert np.diff(e[:, 0]).std() / math.sqrt(2) == pytest.approx(0.3, rel=0.1)


def _static_nees(seeds, duration, scale=1.0):
    """Mean 9-dof NEES (p, v, theta) over seeds at 2 Hz on a hovering (static) vehicle."""
    S = REALISTIC
    out = []
    for seed in seeds:
        sim = Simulation()
        sim.reset((0.0, 0.0, 100.0), 0.3)
        nav = InsGnssNavigator(sim.model, sim.data, gyro=S.gyro, accel=S.accel, mag=S.mag,
                               baro=S.baro, gnss=S.gnss, params=NavParams(noise_scale=scale),
                               rng=np.random.default_rng(seed), physics_dt=sim.dt)  # fmt: skip
        nav.reset(sim.state())
        row = []
        for k in range(int(duration * 250)):
            sim.step(4)
            nav.update(sim.data.time)
            if k % 125 == 0:
                st, e = sim.state(), nav.estimate()
                dth = attitude_error(np.array(st.quat_wb), np.array(e.quat_wb))
                x = np.concatenate([np.subtract(st.position_w, e.position_w),
                                    np.subtract(st.velocity_w, e.velocity_w), dth])  # fmt: skip
                row.append(x @ np.linalg.solve(nav.P[:9, :9], x))
        out.append(row)
    return np.array(out)


def test_navigator_static_is_consistent_and_fails_with_wrong_noise():
    seeds = range(4)
    nees = _static_nees(seeds, 40.0)
    # Ensemble mean over 4 seeds and 80 epochs of a 9-dof NEES: chi2(9 * 4 * 80) / (4 * 80),
    # but the epochs are correlated (bias states): bound the time-average by the band of
    # the 4-seed ensemble at one epoch, chi2(36)/4 at 95 %.
    lo, hi = 21.34 / 4, 54.44 / 4
    assert lo <= nees.mean() <= hi
    # A filter that believes its sensors 5x better than they are is overconfident.
    assert _static_nees(seeds, 20.0, scale=0.2).mean() > 3 * hi


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-2d-static-real", "paper-2d-moving-real"])
def test_realistic_closed_loop_2d(short_run, name):
    r = short_run(name, duration=None)
    s = r.scenario
    assert r.status == "ok"
    R = s.guidance.radius
    assert r.metrics.standoff_rms <= 0.02 * R  # issue #12: <= 2 % R over the final 60 s
    L = r.log
    ok = (L.track_status >= 1) & (L.t >= 20.0)
    e = (L.target_est_pos - L.target_pos)[ok][:, :2]
    C = L.target_est_cov[ok][:, :2, :2]
    nees = np.einsum("ni,nij,nj->n", e, np.linalg.inv(C), e)
    # Reported honestly: metres, not centimetres (pose errors dominate).
    assert 0.5 < math.sqrt((e**2).sum(1).mean()) < 10.0
    # The filter is not overconfident: its 2-dof position NEES stays under the 99.7 % gate
    # for 97 % of the time (one seed: the pose errors are one draw; the ensemble check is
    # tests/test_sensors_mc.py).
    assert np.mean(nees < chi2_ppf(0.997, 2)) >= 0.97


@pytest.mark.slow
def test_realistic_closed_loop_3d(short_run):
    r = short_run("paper-3d-real", duration=None)
    s = r.scenario
    # Issue #12: converged, standoff RMS <= 2 % R and height RMS <= 4 m over the final 60 s.
    assert r.status == "ok"
    assert r.metrics.standoff_rms <= 0.02 * s.guidance.radius
    assert r.metrics.height_rms <= 4.0


def test_realistic_presets_round_trip_and_ideal_default(scenario):
    for name in ("paper-2d-static-real", "paper-2d-moving-real", "paper-3d-real"):
        s = scenario(name)
        assert s.sensors.profile == "realistic" and s.navigation.source == "estimate"
        assert sc.parse_toml(sc.to_toml(s)) == s
    assert scenario("paper-3d").sensors.profile == "ideal"
    s = sc.apply_overrides(scenario("paper-3d"), ['sensors.profile="realistic"'])
    assert s.sensors == REALISTIC
    s = sc.apply_overrides(s, ["sensors.gyro.noise_density=1e-4"])
    assert s.sensors.gyro.noise_density == 1e-4 and s.sensors.accel == REALISTIC.accel


BAD = [
    (["--set", "sensors.gyro.noise_density=-1e-4"], "sensors.gyro.noise_density"),
    (["--set", "sensors.gnss.rate_hz=3.3"], "sensors.gnss.rate_hz"),
    (["--set", 'sensors.profile="consumer"'], "sensors.profile"),
    (["--set", 'navigation.source="gps"'], "navigation.source"),
]


@pytest.mark.parametrize(("extra", "key"), BAD, ids=[k for _, k in BAD])
def test_bad_sensor_input_exits_2_naming_the_key(tmp_path, capsys, extra, key):
    out = tmp_path / "out"
    assert cli.main(["run", "paper-2d-moving-real", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert key in err
    assert not out.exists()
