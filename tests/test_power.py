"""The power train (rotors.thrust_map = "esc": control/throttle.py, world/power.py, the rotor
kernel's ESC branch) against its own physics: the motor's ODE and time constants, the
energy balance in hover, the battery's equivalent circuit, PX4's thrust-to-throttle map."""

import math

import mujoco
import numpy as np
import pytest

from standoff_mj.control.throttle import battery_scale, throttle_for_thrust, thrust_curve
from standoff_mj.world import rotor_kernel as rk
from standoff_mj.world.physics import load_model, scene_path
from standoff_mj.world.power import (
    PowerConstants,
    cell_ocv,
    fit_thrust_curve,
    motor_net_torque,
    motor_steady_speed,
)
from standoff_mj.world.rotors import RotorSpeedModel


def _esc(sim, stiff_pack: bool = False, **kw) -> RotorSpeedModel:
    rm = RotorSpeedModel(sim, 250.0, thrust_map="esc", **kw)
    rm.reset()
    if stiff_pack:  # an ideal source: no resistance, no polarisation, no drain (a bench supply)
        k, st = rm._k, rm._st
        k[rk.K_R0] = k[rk.K_R1] = k[rk.K_RC_E] = 0.0
        k[rk.K_QAS] = 1e30
        st[rk.S_V1] = 0.0
        st[rk.S_VB] = rm.power.open_circuit_voltage(st[rk.S_SOC])
    return rm


def _fly(sim, rm, thrusts, ticks, record=None):
    for _ in range(ticks):
        sim.set_rotor_thrusts(thrusts)
        rm.update()
        for _ in range(4):
            sim.step(1)
            if record is not None:
                record.append(float(sim.data.act[0]))


def _rk4(f, w0, dt, n, sub=200):
    w, out = w0, []
    h = dt / sub
    for _ in range(n):
        for _ in range(sub):
            a = f(w)
            b = f(w + 0.5 * h * a)
            c = f(w + 0.5 * h * b)
            d = f(w + h * c)
            w += h / 6.0 * (a + 2 * b + 2 * c + d)
        out.append(w)
    return np.array(out)


@pytest.mark.parametrize("thrust", [9.0, 2.0])
def test_motor_step_response_follows_its_ode(rsim, thrust):
    """A thrust step (up from hover to 9 N, down to 2 N) on a stiff pack: the rotor's speed
    per physics step against RK4 of J w' = K_t (i - i_0) - k_Q w^2, i = (u V - K_e w) / R,
    at the step's throttle. Bound 0.5 % of the step: the per-interval linearisation's error
    (first order in the 4 ms interval, measured 0.29 % up, 0.21 % down); a secant-only
    filter (the first version) was 1.9 % off."""
    rm = _esc(rsim, stiff_pack=True)
    th = rsim.mass * rsim.gravity / 4.0
    _fly(rsim, rm, (th,) * 4, 250)  # settle in hover
    w0 = float(rsim.data.act[0])
    rec: list[float] = []
    _fly(rsim, rm, (thrust,) * 4, 1, record=rec)
    u, vb = float(rm.kernel_state[rk.S_U]), float(rm.kernel_state[rk.S_VB])
    _fly(rsim, rm, (thrust,) * 4, 49, record=rec)
    pw, k = rm.power, rm.kernel_constants
    args = (pw.torque_constant, pw.resistance, pw.noload_current, pw.current_limit, k[rk.K_KQ])
    ref = _rk4(lambda w: motor_net_torque(u * vb, w, *args) / k[rk.K_JR], w0, rsim.dt, len(rec))
    step = ref[-1] - w0
    assert abs(step) > 100.0  # a large step, not the linear regime
    assert np.abs(np.array(rec) - ref).max() < 0.005 * abs(step)
    # Steady state: the filter's fixed point is the ODE's (1e-9: round-off only).
    _fly(rsim, rm, (thrust,) * 4, 250)
    np.testing.assert_allclose(rsim.data.act[0], motor_steady_speed(u * vb, *args), rtol=1e-9)


def test_small_step_time_constant_is_the_motors_analytic_one(rsim):
    """A 1 % thrust step about hover: the fitted time constant of the speed is the
    linearised motor's, tau = J / (K_t K_e / R + 2 k_Q w) (electrical damping plus the
    propeller's), within 1 % (the step's own non-linearity, ~0.5 % of w over the step).
    The electrical time constant L / R is not modelled (~0.2 ms, under 1/20 of the 4 ms
    interval; world/power.py)."""
    rm = _esc(rsim, stiff_pack=True)
    th = rsim.mass * rsim.gravity / 4.0
    _fly(rsim, rm, (th,) * 4, 250)
    w0 = float(rsim.data.act[0])
    rec: list[float] = []
    _fly(rsim, rm, (1.01 * th,) * 4, 60, record=rec)
    w = np.array(rec)
    _fly(rsim, rm, (1.01 * th,) * 4, 500)
    w_ss = float(rsim.data.act[0])
    pw, k = rm.power, rm.kernel_constants
    kt = pw.torque_constant
    tau = k[rk.K_JR] / (kt * kt / pw.resistance + 2.0 * k[rk.K_KQ] * 0.5 * (w0 + w_ss))
    t = np.arange(1, len(w) + 1) * rsim.dt
    frac = (w_ss - w) / (w_ss - w0)
    keep = frac > 0.05
    slope = np.polyfit(t[keep], np.log(frac[keep]), 1)[0]
    assert w[-1] > w0
    np.testing.assert_allclose(-1.0 / slope, tau, rtol=0.01)
    assert 0.015 < tau < 0.03  # the X500 class: PX4's gz x500 uses 0.0125 up, 0.025 down


def test_hover_energy_balance_and_current(rsim):
    """Settled in hover: the motor's torque balances the propeller's (i = k_Q w^2 / K_t +
    i_0), the electrical power splits exactly into shaft, friction and copper losses, and the
    pack delivers u i per motor plus the avionics. Figures of the set (the MJCF's header):
    ~8 A per motor, ~14.5 A from the pack, motor efficiency 75-90 % (a 2216-class motor in
    its efficient range), hover endurance on 80 % of the pack 15-20 min (the X500 V2's)."""
    rm = _esc(rsim)
    th = rsim.mass * rsim.gravity / 4.0
    _fly(rsim, rm, (th,) * 4, 2500)  # 10 s: the rotors and the RC pair's fast part settle
    pw, k, st = rm.power, rm.kernel_constants, rm.kernel_state
    kt, kq, r = pw.torque_constant, k[rk.K_KQ], pw.resistance
    w = float(st[rk.S_W])  # the interval's mean speed: the current is taken there
    i = float(st[rk.S_I])
    # Quasi-steady torque balance: 1e-4, the pack drains so the speed still moves (~3e-5
    # of it per interval measured, the rotor's J w' then carries that part of the torque).
    np.testing.assert_allclose(i, kq * w * w / kt + pw.noload_current, rtol=1e-4)
    # (the voltage after the interval: the one the ESC used is older by one interval's drain)
    u, vb = float(st[rk.S_U]), float(st[rk.S_VB])
    p_el = u * vb * i
    p_shaft, p_fric, p_cu = kq * w**3, kt * pw.noload_current * w, r * i * i
    np.testing.assert_allclose(p_el, p_shaft + p_fric + p_cu, rtol=1e-4)
    assert 7.0 < i < 9.0
    ib = float(st[rk.S_IB])
    np.testing.assert_allclose(ib, 4 * u * i + pw.aux_current, rtol=1e-9)
    assert 13.0 < ib < 16.0
    assert 0.75 < p_shaft / p_el < 0.90
    endurance_min = 0.8 * pw.capacity_ah / ib * 60.0
    assert 15.0 < endurance_min < 20.0


def test_battery_sag_is_its_equivalent_circuit(rsim):
    """Constant-current discharge of the kernel's pack against the closed form of its
    circuit: V(t) = N_s OCV(soc_0 - I t / 3600 Q) - I R_1 (1 - exp(-t / R_1 C_1)) - I R_0,
    over 600 s at 25 A (exact RC update: 1e-9 relative)."""
    rm = _esc(rsim)
    pw = rm.power
    k, st = rm.kernel_constants, np.zeros(rk.S_SIZE)
    st[rk.S_SOC] = 0.9
    ib, h = 25.0, rm.h
    n = int(600.0 / h)
    vs = np.empty(n)
    for j in range(n):
        rk.battery_update(ib, k, st)
        vs[j] = st[rk.S_VB]
    t = np.arange(1, n + 1) * h
    soc = 0.9 - ib * t / (3600.0 * pw.capacity_ah)
    ocv = np.array([cell_ocv(x, np.asarray(pw.ocv)) for x in soc])
    ref = pw.cells * ocv - ib * pw.r1 * (1 - np.exp(-t / (pw.r1 * pw.c1))) - ib * pw.r0
    np.testing.assert_allclose(vs, ref, rtol=1e-9)
    # The sag itself: the series drop at once, the polarisation over ~30 s, then the chart.
    assert vs[0] < pw.cells * cell_ocv(0.9, np.asarray(pw.ocv)) - ib * pw.r0 + 1e-9
    np.testing.assert_allclose(st[rk.S_SOC], soc[-1], rtol=1e-9)  # 150 000 steps' round-off


def test_pack_runs_dry_then_delivers_nothing(rsim):
    """Drawn to 0 % the pack's voltage collapses to 0 (no flight on an empty chart) and the
    rotors coast: no current, the speed at the ESC's idle floor."""
    rm = _esc(rsim, battery_soc=0.001)
    th = rsim.mass * rsim.gravity / 4.0
    _fly(rsim, rm, (th,) * 4, 1000)  # 0.001 of 5.2 A h lasts ~1.3 s at 14.5 A
    b = rm.battery
    assert b["soc"] == 0.0 and b["voltage"] == 0.0
    np.testing.assert_array_equal(rm.kernel_state[rk.S_I : rk.S_I + 4], 0.0)


@pytest.mark.parametrize("fac", [0.0, 0.3, 0.884, 1.0])
def test_throttle_map_is_px4s_thrust_curve_inverse(fac):
    """PX4's THR_MDL_FAC curve t = (1 - f) u + f u^2 and its mixer's inverse, checked both
    ways on a grid (1e-12), with the ends pinned and a clip outside [0, 1]."""
    for t in np.linspace(0.0, 1.0, 101):
        u = throttle_for_thrust(t, fac)
        assert 0.0 <= u <= 1.0
        assert abs(thrust_curve(u, fac) - t) < 1e-12
    assert throttle_for_thrust(-0.2, fac) == 0.0 and throttle_for_thrust(1.5, fac) == 1.0
    if fac > 0:
        b = 1 - fac  # PX4's formula, written out
        t = 0.37
        assert throttle_for_thrust(t, fac) == (-b + math.sqrt(b * b + 4 * fac * t)) / (2 * fac)


def test_battery_scale_is_px4s():
    """Battery::computeScale: V_charged / V clamped to [1, 1.3], V clamped to [empty,
    charged] per cell (PX4's defaults 3.6 V, 4.05 V)."""
    assert battery_scale(4.2, 3.6, 4.05) == 1.0
    assert battery_scale(3.7, 3.6, 4.05) == pytest.approx(4.05 / 3.7, rel=1e-15)
    assert battery_scale(3.0, 3.6, 4.05) == pytest.approx(4.05 / 3.6, rel=1e-15)
    assert battery_scale(3.0, 3.0, 4.2) == 1.3


def test_flight_controller_maps_thrust_as_px4_on_a_sagging_pack(rsim):
    """In the kernel: each rotor's throttle is PX4's inverse curve of (T / T_ref) x scale,
    with scale from the filtered, load-compensated cell voltage; as the pack drains, the
    same thrust takes more throttle (compensation), and the calibration (T_ref, f) is the
    thrust-stand fit of this chain: its static thrust within 2.5 % of the curve over
    throttles 0.3-0.7 (hover ~0.45; the ceiling is reached at ~0.74), measured 2.0 % at
    worst. Below 0.25 PX4's curve, with no offset, overstates the thrust (+10 % at 0.2, the
    motor's friction voltage): an error the flight controller has, as a real one does."""
    rm = _esc(rsim, battery_soc=0.5)
    th = rsim.mass * rsim.gravity / 4.0
    _fly(rsim, rm, (th,) * 4, 500)
    st, k = rm.kernel_state, rm.kernel_constants
    scale = float(st[rk.S_SCALE])
    vc = (st[rk.S_VF] + st[rk.S_IF] * rm.power.r_internal) / rm.power.cells
    assert scale == battery_scale(vc, rm.power.v_empty, rm.power.v_charged) and scale > 1.0
    u = throttle_for_thrust(th / k[rk.K_TREF] * scale, k[rk.K_FAC])  # before the update
    rsim.set_rotor_thrusts((th,) * 4)
    rm.update()
    assert float(st[rk.S_U]) == u
    # The fit: the chain's static thrust against the fitted curve.
    pw, c = rm.power, rsim.rotors
    t_ref, f = fit_thrust_curve(pw, c.thrust_coefficient, c.km, c.speed_max)
    v = pw.cells * pw.v_charged
    args = (pw.torque_constant, pw.resistance, pw.noload_current, pw.current_limit,
            c.km * c.thrust_coefficient)  # fmt: skip
    for uu in np.linspace(0.3, 0.7, 9):
        w = motor_steady_speed(uu * v, *args)
        t_true = c.thrust_coefficient * w * w
        assert abs(t_true - t_ref * thrust_curve(uu, f)) < 0.025 * t_true


def test_compiled_esc_kernel_gives_the_interpreted_bits(rsim, rotor_kernel_twins):
    """The ESC branch of world/rotor_kernel.py (and battery_update) compiled == interpreted to
    the last bit, on random states: throttles from idle to the ceiling, the current limit,
    regeneration, a dead pack, any state of charge."""
    rng = np.random.default_rng(11)
    c = rsim.rotors
    rm = _esc(rsim)
    hits = {"limit": 0, "dead": 0, "regen": 0, "ceiling": 0}
    for _ in range(400):
        q = rng.normal(size=4)
        xmat = np.zeros(9)
        mujoco.mju_quat2Mat(xmat, q / np.linalg.norm(q))
        qvel = np.concatenate([rng.uniform(-20, 20, 3), rng.uniform(-3, 3, 3)])
        wind = rng.uniform(-8, 8, 3) * (rng.random() < 0.5)
        act = rng.uniform(c.speed_idle, c.speed_max, 4)
        ctrl = rng.uniform(0, 1.1 * c.speed_max, 4)
        st = rm.kernel_state.copy()
        st[rk.S_SOC] = rng.uniform(0.0, 1.0) * (rng.random() > 0.05)
        st[rk.S_VB] = 0.0 if st[rk.S_SOC] == 0 else rng.uniform(12.0, 16.8)
        st[rk.S_SCALE] = rng.uniform(1.0, 1.3)
        ins = (ctrl, act, xmat, qvel, wind, np.zeros(4), np.zeros(4), np.zeros(6))
        a = rotor_kernel_twins(rm, ins, st)
        so = a[-1]
        cur = so[rk.S_I : rk.S_I + 4]
        hits["limit"] += bool(np.any(np.abs(cur) == rm.power.current_limit))
        hits["dead"] += st[rk.S_VB] == 0.0
        hits["regen"] += bool(np.any(cur < 0))
        hits["ceiling"] += bool(np.any(a[0] == c.speed_max))
    assert all(n > 0 for n in hits.values()), hits


def test_power_constants_are_read_from_the_mjcf(rmodel):
    """The MJCF is the source: KV, resistances, the pack; a model without them says which."""
    p = PowerConstants.from_model(rmodel)
    assert (p.kv, p.cells, p.capacity_ah, p.current_limit) == (920.0, 4.0, 5.2, 20.0)
    assert p.torque_constant == pytest.approx(60 / (2 * math.pi * 920), rel=1e-15)
    with pytest.raises(ValueError, match="motor_kv"):
        PowerConstants.from_model(load_model(scene_path("force_lag")))
