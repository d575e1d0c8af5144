"""Rotor-speed model (models/quadrotor_rotors.xml, world/rotors.py) against rotor physics."""

import math

import mujoco
import numpy as np
import pytest

from standoff_mj.world.physics import Simulation
from standoff_mj.world.rotors import RotorSpeedModel, thrust_ratio


def _fly(sim, rm, thrusts, n_ticks, per=4, record=None):
    for _ in range(n_ticks):
        sim.set_rotor_thrusts(thrusts)
        rm.update()
        for _ in range(per):
            sim.step(1)
            if record is not None:
                record.append(sim.data.act[:4].copy())


def test_hover_speed_and_power_from_the_thrust_coefficient(rsim):
    c = rsim.rotors
    rm = RotorSpeedModel(rsim, 250.0, thrust_map="static")  # static: the map is sqrt(T / kT)
    rm.reset()
    t_h = rsim.mass * rsim.gravity / 4.0
    _fly(rsim, rm, (t_h,) * 4, 250)
    w_h = math.sqrt(t_h / c.thrust_coefficient)  # T = kT w^2
    np.testing.assert_allclose(rsim.data.act[:4], w_h, rtol=1e-9)  # a held command: exact
    # 1 s of hover holds altitude: the keyframe's 566.113 rad/s is printed to 6 digits.
    assert abs(rsim.state().position_w[2] - 50.0) < 1e-5
    # Shaft power = reaction torque x speed = km kT w^3 (gear km on the actuator force).
    torque = np.abs(rsim.data.actuator_force[:4] * rsim.model.actuator_gear[:4, 5])
    p = torque * rsim.data.act[:4]
    np.testing.assert_allclose(p, c.km * c.thrust_coefficient * w_h**3, rtol=1e-9)
    # Momentum theory: ideal induced power T^1.5 / sqrt(2 rho A); figure of merit of a real
    # 10-inch propeller lies in 0.4-0.8.
    rho = float(rsim.model.opt.density)
    p_ideal = t_h**1.5 / math.sqrt(2.0 * rho * math.pi * c.radius**2)
    assert 0.4 < p_ideal / p[0] < 0.8


@pytest.mark.parametrize(("thrust", "which"), [(8.0, "tau_up"), (2.0, "tau_down")])
def test_spin_time_constants_from_a_step(rsim, thrust, which):
    c = rsim.rotors
    rm = RotorSpeedModel(rsim, 250.0, thrust_map="static")
    rm.reset()
    w0 = float(rsim.data.act[0])
    wc = math.sqrt(thrust / c.thrust_coefficient)
    rec = []
    _fly(rsim, rm, (thrust,) * 4, 10, record=rec)
    w = np.array(rec)[:, 0]
    k = np.arange(1, len(w) + 1) * rsim.dt
    # log of the remaining fraction is linear in time with slope -1/tau (filterexact).
    slope = np.polyfit(k, np.log((w - wc) / (w0 - wc)), 1)[0]
    np.testing.assert_allclose(-1.0 / slope, getattr(c, which), rtol=1e-9)


def test_thrust_is_kt_w_squared_through_a_transient(rsim):
    # The gain is kT times the interval's mean speed: the thrust impulse differs from
    # kT sum(w^2) dt only by the variance of w within an interval (4 ms of a 12.5 ms lag).
    c = rsim.rotors
    rm = RotorSpeedModel(rsim, 250.0, thrust_map="static")
    rm.reset()
    imp_mj = imp_true = 0.0
    for _ in range(10):
        rsim.set_rotor_thrusts((9.0,) * 4)
        rm.update()
        for _ in range(4):
            rsim.step(1)
            imp_mj += rsim.data.actuator_force[0] * rsim.dt
            imp_true += c.thrust_coefficient * rsim.data.act[0] ** 2 * rsim.dt
    assert abs(imp_mj - imp_true) / imp_true < 2e-3


def test_rotor_drag_and_inflow_at_a_given_airspeed(rsim):
    c = rsim.rotors
    rm = RotorSpeedModel(rsim, 250.0, thrust_map="static")
    rsim.set_wind((-10.0, 0.0, 0.0))  # 10 m/s airspeed along +x, level
    rm.reset()
    rsim.set_rotor_thrusts((rsim.mass * rsim.gravity / 4,) * 4)
    rm.update()
    w_h = rm.speed[0]  # the interval's mean speed (= act to 3e-7: keyframe digits)
    f = rsim.data.xfrc_applied[rsim.body_id]
    # F = -4 kd w v in the rotor plane: PX4 x500 0.244 N/(m/s) at hover speed.
    np.testing.assert_allclose(f[0], -4 * c.drag_coefficient * w_h * 10.0, rtol=1e-12)
    assert abs(4 * c.drag_coefficient * w_h - 0.244) < 0.001
    assert abs(f[1]) < 1e-12
    # Edgewise flow: translational lift, BEMT + Glauert: +24 % at 10 m/s and hover speed
    # (RotorPy's Hummingbird, k_h v^2 at its hover: +28 %).
    expect = sum(c.thrust(om, 0.0, 10.0) - c.thrust_coefficient * om**2 for om in rm.speed)
    np.testing.assert_allclose(f[2], expect, rtol=1e-9)
    assert 0.2 < f[2] / (rsim.mass * rsim.gravity) < 0.3
    # Climb at 5 m/s in still air: the thrust falls to blade-element + momentum theory's at
    # that inflow (every rotor alike: the per-rotor expansion is exact), plus the plate drag.
    rsim.set_wind((0.0, 0.0, 0.0))
    rsim.data.qvel[:6] = (0.0, 0.0, 5.0, 0.0, 0.0, 0.0)
    rm.update()
    expect = sum(c.thrust(om, 5.0) - c.thrust_coefficient * om**2 for om in rm.speed)
    expect -= c.plate_drag * 25.0
    np.testing.assert_allclose(f[2], expect, rtol=1e-9)
    # 5 m/s at hover speed is J = 0.22: 24 % of the thrust lost (3.9 %/(m/s) at hover, the
    # linearised slope; RotorPy's Hummingbird has 8.9 %/(m/s) for its lighter blade loading).
    assert 0.74 < c.thrust(w_h, 5.0) / c.thrust(w_h, 0.0) < 0.79


def _ratio(c, mu, lc, li=0.0):
    return thrust_ratio(0.5 * c.blade_lift, c.blade_pitch, c.static_ct, mu, lc, li)


def test_thrust_ratio_matches_the_propellers_wind_tunnel_data(rsim):
    # UIUC Propeller Database, APC 10x4.7 SF (the MJCF's source): C_T 0.1185 static, 0.0698
    # at J = 0.378 and 0.0176 at J = 0.599 (6513 rpm). Axial flow: lc = J / pi. Uniform-inflow
    # BEMT with one lift slope (sigma a fitted to these two points) leaves residuals of 0.047
    # and 0.024 of static thrust: model-form error, bounded at 0.05.
    c = rsim.rotors
    for j, ct in ((0.378, 0.0698), (0.599, 0.0176)):
        assert abs(_ratio(c, 0.0, j / math.pi)[0] - ct / 0.1185) < 0.05
    # Static: exactly kT omega^2 (the pitch is solved from kT).
    assert _ratio(c, 0.0, 0.0)[0] == pytest.approx(1.0, abs=1e-12)


def test_thrust_ratio_is_momentum_consistent_and_its_derivatives_exact(rsim):
    c = rsim.rotors
    for mu, lc in ((0.0, 0.05), (0.1, 0.0), (0.12, 0.09), (0.2, -0.02)):
        f, f_mu, f_lc, li, ct = _ratio(c, mu, lc)
        # Glauert: C_T = 2 li sqrt(mu^2 + (lc + li)^2) at the solution (Newton to 1e-13).
        assert ct == pytest.approx(2 * li * math.hypot(mu, lc + li), rel=1e-9)
        # Implicit derivatives against central differences (error O(h^2) ~ 1e-10).
        h = 1e-5
        # (f is even in mu: f_mu = 0 at mu = 0, which the central difference also gives.)
        d_mu = (_ratio(c, mu + h, lc)[0] - _ratio(c, abs(mu - h), lc)[0]) / (
            mu + h - abs(mu - h) if mu > 0 else 1.0
        )
        d_lc = (_ratio(c, mu, lc + h)[0] - _ratio(c, mu, lc - h)[0]) / (2 * h)
        assert f_mu == pytest.approx(d_mu, abs=1e-5) and f_lc == pytest.approx(d_lc, rel=1e-6)
    # Edgewise flow lowers the induced velocity: more thrust (translational lift), as the
    # wind tunnel shows for inflow angles near the disc plane.
    assert _ratio(c, 0.1, 0.0)[0] > 1.05


def test_per_rotor_expansion_against_the_exact_thrust(rsim):
    # 20 m/s, 40 deg nose-down (12.9 m/s through the discs), body rates, rotor speeds spread
    # by +-s: the block expands the thrust ratio about the mean speed to first order, so the
    # total thrust is within a second-order term of the exact per-rotor BEMT (measured
    # 0.6 s^2 + 1.2e-4: the rates' in-plane airspeed is not carried per rotor).
    c = rsim.rotors
    th = math.radians(40.0)
    for spread in (0.0, 0.05, 0.1):
        rsim.reset((0.0, 0.0, 100.0), 0.0, (20.0, 0.0, 0.0))
        rsim.data.qpos[3:7] = (math.cos(th / 2), 0.0, math.sin(th / 2), 0.0)
        rsim.data.qvel[3:6] = (0.3, -0.2, 0.1)
        mujoco.mj_forward(rsim.model, rsim.data)
        w = np.array([800 * (1 + spread), 800 * (1 - spread), 800.0, 800.0])
        rsim.data.act[:4] = w
        rm = RotorSpeedModel(rsim, 250.0, thrust_map="static")
        rsim.set_rotor_thrusts(tuple(c.thrust_coefficient * w**2))
        rm.update()
        r = rsim.data.xmat[rsim.body_id].reshape(3, 3)
        fz = (r.T @ rsim.data.xfrc_applied[rsim.body_id, :3])[2]
        v = r.T @ rsim.data.qvel[:3]
        om = np.array(rm.speed)
        model = fz + c.plate_drag * np.linalg.norm(v) * v[2] + np.sum(c.thrust_coefficient * om**2)
        exact = 0.0
        for i, rp in enumerate(c.positions_b):
            vl = v + np.cross(rsim.data.qvel[3:6], rp)
            exact += c.thrust(om[i], vl[2], math.hypot(vl[0], vl[1]))
        assert abs(model / exact - 1.0) < spread**2 + 2e-4


def test_blade_element_module_runs_without_mujoco_and_is_the_models(rsim):
    # benchmarks/rotorpy_crosscheck.py loads blade_element.py by path into RotorPy's venv
    # (no MuJoCo, no numpy needed): in a fresh interpreter it must import neither and give
    # the values the rotor block uses, to the last bit (the same code).
    import subprocess
    import sys

    from standoff_mj.world import blade_element

    c = rsim.rotors
    args = (0.5 * c.blade_lift, c.blade_pitch, c.static_ct, 0.12, 0.09)
    code = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('be', {blade_element.__file__!r})\n"
        "be = importlib.util.module_from_spec(spec); spec.loader.exec_module(be)\n"
        "assert 'mujoco' not in sys.modules and 'numpy' not in sys.modules\n"
        f"print(repr(be.thrust_ratio(*{args!r})))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert eval(out.stdout) == thrust_ratio(*args)  # noqa: S307 (our own repr of floats)


def test_crosscheck_gives_rotorpy_our_thrust_and_moments(rsim):
    # The RotorPy side of the "same thrust (BEMT)" variant adds kT w^2 (f_i - 1) at rotor i to
    # a wrench whose thrust is kT w^2: the total must be our exact per-rotor thrust
    # (RotorConstants.thrust at rotor i's own axial airspeed, the centre of mass's in-plane
    # one) and its moment r_i x T_i z. A stand-in for RotorPy's Multirotor gives the kT w^2
    # part (RotorPy itself is not installed here). Sums of four products: 1e-12 relative.
    from benchmarks.rotorpy_crosscheck import _bemt_multirotor

    c = rsim.rotors
    geom = np.array(c.positions_b)

    class StaticThrust:
        k_eta, rotor_geometry, rotor_radius = c.thrust_coefficient, geom, c.radius

        def compute_body_wrench(self, body_rates, rotor_speeds, v_b):
            t = np.stack([0 * rotor_speeds, 0 * rotor_speeds, self.k_eta * rotor_speeds**2], 1)
            return t.sum(0), np.cross(self.rotor_geometry, t).sum(0)

    bemt = {"s": 0.5 * c.blade_lift, "theta": c.blade_pitch, "ct0": c.static_ct,
            "va_min": -10.0}  # fmt: skip
    veh = _bemt_multirotor(StaticThrust, bemt)()
    rates, w = np.array([0.4, -0.3, 0.2]), np.array([820.0, 760.0, 800.0, 790.0])
    v_b = np.array([15.0, -2.0, 12.0])
    f_b, m_b = veh.compute_body_wrench(rates, w, v_b)
    va = v_b[2] + np.cross(rates, geom)[:, 2]
    t = np.array([c.thrust(w[i], va[i], math.hypot(v_b[0], v_b[1])) for i in range(4)])
    np.testing.assert_allclose(f_b, (0.0, 0.0, t.sum()), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(m_b, (geom[:, 1] @ t, -(geom[:, 0] @ t), 0.0), rtol=1e-12)


def test_reaction_torque_of_rotor_acceleration(rsim):
    c = rsim.rotors
    rm = RotorSpeedModel(rsim, 250.0, thrust_map="static")
    rm.reset()
    # Spin up the CW pair only (+z reaction): body yaw torque +J_r dw/dt over the interval.
    t_h = rsim.mass * rsim.gravity / 4
    w0 = rsim.data.act[:4].copy()
    cmd = (t_h, t_h, 8.0, 8.0)
    rsim.set_rotor_thrusts(cmd)
    rm.update()
    wc = np.sqrt(np.array(cmd) / c.thrust_coefficient)
    tau = np.where(wc > w0, c.tau_up, c.tau_down)
    dw = (wc - w0) * (1.0 - np.exp(-rm.h / tau))  # the CCW pair's dw: keyframe digits only
    tz = rsim.data.xfrc_applied[rsim.body_id, 5]
    np.testing.assert_allclose(tz, np.sum(np.array(c.spin) * c.inertia * dw / rm.h), rtol=1e-9)
    assert tz > 0.5  # 2 x 2.65e-5 kg m^2 x ~1.2e4 rad/s^2: about 0.67 N m of yaw kick


def test_force_model_presets_are_untouched(model):
    # The default scene still has thrust actuators with the 30 ms lag: no rotor constants.
    s = Simulation(model)
    assert s.rotors is None and s.motor_tau == pytest.approx(0.03)
    assert int(model.actuator_dyntype[0]) == int(mujoco.mjtDyn.mjDYN_FILTEREXACT)


def test_vortex_ring_warning(rsim):
    rm = RotorSpeedModel(rsim, 250.0)
    rm.reset()
    assert rm.warning is None
    rsim.data.qvel[:3] = (0.0, 0.0, -0.6 * rm.v_h)  # straight down, past 0.5 v_h
    rsim.set_rotor_thrusts((4.9,) * 4)
    rm.update()
    assert rm.vortex_ring and rm.vortex_ring_time == pytest.approx(rm.h)
    assert "vortex-ring" in rm.warning


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("rotors.tau_up=-0.01", "rotors.tau_up"),
        ('wind.turbulence="extreme"', "wind.turbulence"),
        ("wind.turbulence_altitude=-5", "wind.turbulence_altitude"),
        ('rotors.thrust_map="pwm"', "rotors.thrust_map"),
        ("rotors.battery_soc=0.5", "rotors.battery_soc"),  # without the power train
        ("rotors.thrust_model_factor=0.3", "rotors.thrust_model_factor"),
    ],
)
def test_bad_rotor_and_wind_input_exits_2_naming_the_key(tmp_path, capsys, override, key):
    from standoff_mj.app import cli

    out = tmp_path / "out"
    args = ["run", "paper-2d-moving", "--set", 'rotors.model="speed"', "--set", override]
    assert cli.main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize(
    ("sets", "key"),
    [
        (['rotors.thrust_map="esc"'], "needs rotors.model"),  # on the force-lag model
        (['rotors.model="speed"', 'rotors.thrust_map="esc"', "rotors.battery_soc=1.5"], "1.5"),
        (['rotors.model="speed"', 'rotors.thrust_map="esc"', "rotors.battery_soc=0.0"], "0.0"),
        (
            ['rotors.model="speed"', 'rotors.thrust_map="esc"', "rotors.thrust_model_factor=2"],
            "rotors.thrust_model_factor",
        ),
    ],
)
def test_bad_power_train_input_exits_2_naming_it(tmp_path, capsys, sets, key):
    from standoff_mj.app import cli

    out = tmp_path / "out"
    args = ["run", "paper-2d-moving"] + [x for v in sets for x in ("--set", v)]
    assert cli.main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert key in err and "rotors." in err and "Traceback" not in err
    assert not out.exists()


def test_compiled_kernel_gives_the_interpreted_bits(rsim, rotor_kernel_twins):
    """world/rotor_kernel.py: numba's build of interval_update and the same source run by
    the interpreter agree to the last bit (no fast-math, no FMA contraction, libm's pow and
    sqrt on both sides), on random states that reach every branch: forward flight, climb
    past zero blade lift, descent past the 0.5 v_h clamp, the vortex-ring flag, commands
    at 0 and beyond the speed range, both thrust maps, cold and warm inflow starts."""
    from standoff_mj.world import rotor_kernel as rk

    rng = np.random.default_rng(7)
    c = rsim.rotors
    hits = {"zero_lift": 0, "clamped": 0, "vortex": 0, "flying": 0}
    for thrust_map in ("inflow", "static"):
        rm = RotorSpeedModel(rsim, 250.0, thrust_map=thrust_map)
        for _ in range(400):
            q = rng.normal(size=4)
            xmat = np.zeros(9)
            mujoco.mju_quat2Mat(xmat, q / np.linalg.norm(q))
            qvel = np.concatenate([rng.uniform(-25, 25, 2), rng.uniform(-12, 25, 1),
                                   rng.uniform(-3, 3, 3)])  # fmt: skip
            wind = rng.uniform(-8, 8, 3) * (rng.random() < 0.5)
            act = rng.uniform(c.speed_idle, c.speed_max, 4)
            ctrl = rng.uniform(-50, 1.1 * c.speed_max, 4)
            ctrl[rng.random(4) < 0.2] = 0.0
            st = np.zeros(rk.S_SIZE)
            st[rk.S_LI] = rng.uniform(0.0, 0.08) * (rng.random() < 0.7)
            ins = (ctrl, act, xmat, qvel, wind, np.zeros(4), np.zeros(4), np.zeros(6))
            a = rotor_kernel_twins(rm, ins, st)
            st_out = a[-1]
            hits["zero_lift"] += st_out[rk.S_F] == 0.0
            hits["clamped"] += (xmat.reshape(3, 3).T @ (qvel[:3] - wind))[2] < -0.5 * rm.v_h
            hits["vortex"] += st_out[rk.S_VR] == 1.0
            hits["flying"] += st_out[rk.S_F] > 0.0
    assert all(n > 0 for n in hits.values()), hits  # every branch was reached


def _inflow_before_23(s, th, mu, lc, li):
    """blade_element._inflow as it was before issue #23 (a frozen reference)."""
    a0 = s * th * (1.0 / 3.0 + 0.5 * mu * mu)
    hs = 0.5 * s
    if a0 - hs * lc <= 0.0:
        return 0.0, 0.0
    if li <= 0.0:
        li = math.sqrt(0.5 * a0)
    for _ in range(30):
        lam = lc + li
        sq = math.sqrt(mu * mu + lam * lam)
        step = (2.0 * li * sq - a0 + hs * lam) / (2.0 * sq + 2.0 * li * lam / sq + hs)
        li -= step
        if li <= 0.0:
            li = 1e-9
        if abs(step) < 1e-13:
            break
    return li, a0 - hs * (lc + li)


def test_rotor_kernel_and_blade_element_share_one_inflow_solve(rsim):
    """One BEMT inflow solve: the rotor kernel calls blade_element.inflow (compiled into its
    set, no Newton of its own), thrust_ratio gives the pre-#23 bits, and the kernel's inflow
    ratio matches thrust_ratio's from cold and from far-off warm starts."""
    from standoff_mj.world import blade_element as be
    from standoff_mj.world import rotor_kernel as rk

    assert rk.inflow is be.inflow
    assert rk.compiled().inflow.py_func.__code__ is be.inflow.__code__
    code = rk.interval_update.__code__
    assert "inflow" in code.co_names and "step" not in code.co_varnames
    jit = rk.compiled().interval_update
    c = rsim.rotors
    rm = RotorSpeedModel(rsim, 250.0)
    s, th = 0.5 * c.blade_lift, c.blade_pitch
    rng = np.random.default_rng(23)
    n_flying = 0
    for i in range(300):
        xmat = np.zeros(9)
        q = rng.normal(size=4)
        mujoco.mju_quat2Mat(xmat, q / np.linalg.norm(q))
        qvel = np.concatenate([rng.uniform(-25, 25, 2), rng.uniform(-12, 25, 1), np.zeros(3)])
        act = rng.uniform(c.speed_idle, c.speed_max, 4)
        li0 = 0.0 if i % 3 == 0 else rng.uniform(0.001, 0.2)  # cold, or far from the root
        b = xmat.reshape(3, 3).T @ qvel[:3]
        tip = act.mean() * c.radius
        mu, lc = math.hypot(b[0], b[1]) / tip, max(b[2], -0.5 * rm.v_h) / tip
        want = _ratio(c, mu, lc, li0)
        li_old, ct_old = _inflow_before_23(s, th, mu, lc, li0)
        assert want[3:] == ((li_old, ct_old) if ct_old > 0.0 else (0.0, 0.0))  # same bits
        for fn in (rk.interval_update, jit):
            st = np.zeros(rk.S_SIZE)
            st[rk.S_LI] = li0
            fn(np.full(4, 500.0), act.copy(), xmat, qvel, np.zeros(3), np.zeros(4),
               np.zeros(4), np.zeros(6), rm.kernel_constants, rm.kernel_rotors, st)  # fmt: skip
            # The kernel's mu^2 is (bx^2 + by^2) / tip^2, not hypot(.)^2: a few ulps apart,
            # so the roots differ by up to 1.4e-17 (measured; li ~ 0.02-0.09). 1e-15 allows
            # that and rejects a solve stopped at a 1e-6 step (the kernel's own before #23:
            # 4e-13 off here).
            assert abs(st[rk.S_LI] - want[3]) < 1e-15, (st[rk.S_LI], want[3])
        n_flying += want[0] > 0.0
    assert n_flying > 100, n_flying


def test_kernel_compiles_where_no_cache_can_be_written(monkeypatch):
    """With no writable cache location numba refuses ``cache=True`` ("no locator available",
    a RuntimeError at decoration); the kernel set then builds without the cache, and the
    build gives the interpreted bits."""
    import numba.core.caching as caching

    from standoff_mj.world import rotor_kernel as rk

    monkeypatch.setattr(caching.CacheImpl, "_locator_classes", [])
    with pytest.raises(RuntimeError, match="no locator"):  # the failure the fallback is for
        import numba

        numba.njit(cache=True)(lambda x: x)(1.0)
    jit = rk.compiled.build().interval_update  # not the set's kept build (made with the cache)
    assert not jit.stats.cache_hits and jit.stats.cache_path is None  # numba's NullCache
    k = np.zeros(rk.K_SIZE)
    k[rk.K_KT], k[rk.K_LO], k[rk.K_HI], k[rk.K_RADIUS] = 1e-5, 100.0, 900.0, 0.12
    k[rk.K_ST], k[rk.K_HS], k[rk.K_CT0], k[rk.K_VAX_MIN] = 0.05, 0.5, 0.01, -3.0
    k[rk.K_UP_TAU : rk.K_DN_MF + 1] = (0.0125, 0.7, 0.8, 0.025, 0.85, 0.9)
    rot = np.array([[0.2, -0.2, 0.0, 1.0], [-0.2, 0.2, 0.0, 1.0],
                    [0.2, 0.2, 0.0, -1.0], [-0.2, -0.2, 0.0, -1.0]])  # fmt: skip
    ins = (np.full(4, 500.0), np.full(4, 480.0), np.eye(3).ravel(),
           np.array([5.0, 0.0, 0.0, 0.1, 0.0, 0.0]), np.zeros(3), np.zeros(4), np.zeros(4),
           np.zeros(6))  # fmt: skip
    a = [x.copy() for x in ins] + [k, rot, np.zeros(rk.S_SIZE)]
    b = [x.copy() for x in ins] + [k, rot, np.zeros(rk.S_SIZE)]
    rk.interval_update(*a)
    jit(*b)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert a[-1][rk.S_F] > 0.0  # a state that flies: the comparison covers the whole path
