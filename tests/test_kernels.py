"""The compiled kernels (numba) give the interpreted kernels' bits, and the loop uses the
inner loop's compiled fast path exactly where it may (standoff_mj.jit)."""

import dataclasses
import gc
import importlib
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import standoff_mj
from standoff_mj import jit as jit_mod
from standoff_mj.config import scenario as sc
from standoff_mj.control import Cascade, ControlParams, RateGains
from standoff_mj.control import inner_kernel as ik
from standoff_mj.control.attitude import AttitudeGains
from standoff_mj.estimation import wind as wk
from standoff_mj.signals import VehicleConstants, VehicleState, VelocitySetpoint
from standoff_mj.sim.rollout import build_rollout
from standoff_mj.world.physics import Simulation

VEH = VehicleConstants(mass=2.0, gravity=9.81, thrust_max=50.0, drag_coefficient=0.025)
B = np.array([[1, 1, 1, 1], [-0.18, 0.18, 0.18, -0.18], [-0.18, 0.18, -0.18, 0.18],
              [-0.016, -0.016, 0.016, 0.016]])  # fmt: skip
J = (0.02, 0.02, 0.04)


def _unit(rng, n=4):
    q = rng.normal(size=n)
    return q / np.linalg.norm(q)


def test_inner_kernel_compiled_equals_interpreted():
    """inner_tick compiled and interpreted, bit for bit, on random states that reach every
    branch: attitude every tick and every 2nd, freeze on and off, D filtered and not, the
    quaternion error's sign flip, integrator clamps, both mixer saturation cases and the yaw
    headroom cut."""
    jit = ik.compiled()
    rng = np.random.default_rng(11)
    hits = dict.fromkeys(("flip", "clamp", "sat_rp", "spread", "sat_yaw", "held"), 0)
    for every, freeze, fc in ((1, True, 30.0), (2, True, math.inf), (1, False, 30.0)):
        g = RateGains(d_cutoff_hz=fc, freeze_on_saturation=freeze)
        prm = ik.make_params(AttitudeGains(), g, J, 0.004, np.linalg.inv(B), 12.5, every, freeze)
        for _ in range(600):
            st = np.zeros(ik.S_SIZE)
            st[ik.S_I : ik.S_I + 3] = rng.uniform(-25.0, 25.0, 3)
            st[ik.S_PREV : ik.S_PREV + 3] = rng.normal(0.0, 1.0, 3)
            st[ik.S_HAS_PREV] = float(rng.random() < 0.8)
            st[ik.S_D : ik.S_D + 3] = rng.normal(0.0, 50.0, 3)
            st[ik.S_SAT_RP], st[ik.S_SAT_YAW] = rng.random(2) < 0.3
            st[ik.S_K] = float(rng.integers(0, 5))
            st[ik.S_WSP : ik.S_WSP + 3] = rng.normal(0.0, 2.0, 3)
            st[ik.S_TSP] = st[ik.S_THRUST] = rng.uniform(0.0, 60.0)
            st[ik.S_QSP : ik.S_QSP + 4] = _unit(rng)
            st[ik.S_YAWFF] = rng.normal(0.0, 0.5)
            q, w = _unit(rng), rng.normal(0.0, 3.0, 3)
            a, b = st.copy(), st.copy()
            ik.inner_tick(*q, *w, prm, a)
            out = np.zeros(4)
            kt = 1.2e-5 if rng.random() < 0.5 else 0.0  # speed commands, or thrusts
            jit.inner_tick_views(q, w, prm, b, out, kt)
            assert np.array_equal(a, b), a - b
            f = a[ik.S_F : ik.S_F + 4]
            want = f if kt == 0.0 else [math.sqrt(v / kt) if v > 0.0 else 0.0 for v in f]
            assert np.array_equal(out, want)
            hits["flip"] += float(np.dot(q, st[ik.S_QSP : ik.S_QSP + 4]) < 0.0)
            hits["clamp"] += bool(np.any(np.abs(a[ik.S_I : ik.S_I + 3]) == 20.0))
            hits["sat_rp"] += bool(a[ik.S_SAT_RP])
            hits["sat_yaw"] += bool(a[ik.S_SAT_YAW])
            hits["held"] += bool(freeze and st[ik.S_SAT_RP])
            d = np.linalg.inv(B)[:, 1:3] @ rate_torque_xy(a, st, w, prm)
            hits["spread"] += bool(d.max() - d.min() > 12.5)
    assert min(hits.values()) > 20, hits


def rate_torque_xy(a, st, w, prm):
    """The roll/pitch torque of the tick that produced ``a`` from ``st`` (interpreted)."""
    s = st.copy()
    hold = prm[ik.C_FREEZE] != 0.0
    tq = ik.rate_torque(*w, *a[ik.S_WSP : ik.S_WSP + 3], hold and st[ik.S_SAT_RP] != 0.0,
                        hold and st[ik.S_SAT_YAW] != 0.0, prm, s)  # fmt: skip
    return np.array(tq[:2])


def test_cascade_fast_path_equals_update_inner():
    """bind_inner on live arrays and update_inner on tuples: the same thrusts and state, to
    the bit, through velocity-loop updates in between (attitude every 2nd tick here)."""
    p = dataclasses.replace(ControlParams(), velocity_hz=25.0, attitude_hz=125.0)
    a, b = Cascade(p, VEH, J, B, 12.5, 0.001), Cascade(p, VEH, J, B, 12.5, 0.001)
    qv, wv, out = np.zeros(4), np.zeros(3), np.zeros(4)
    fast = b.bind_inner(qv, wv, out)
    rng = np.random.default_rng(5)
    for i in range(400):
        q, w = _unit(rng), rng.normal(0.0, 0.5, 3)
        if i % 10 == 0:
            st = VehicleState(0.0, (0.0, 0.0, 10.0), (1.0, 0.0, 0.0), tuple(q), tuple(w))
            sp = VelocitySetpoint(tuple(rng.normal(0, 5, 3)), yaw=float(rng.uniform(-3, 3)))
            a.update_velocity(st, sp)
            b.update_velocity(st, sp)
        qv[:], wv[:] = q, w
        f = a.update_inner(tuple(q.tolist()), tuple(w.tolist()))
        fast()
        assert f == tuple(out.tolist()) == b.rotor_thrusts
        assert np.array_equal(a.kernel_state, b.kernel_state)


def test_the_loop_takes_the_fast_path_only_where_it_may():
    s = sc.apply_overrides(sc.load("paper-2d-static"), ["duration=0.1"])
    ro = build_rollout(s)
    ro.start()
    assert ro.chains[0].inner_fast is not None  # our cascade, thrust actuators

    class Counted(Cascade):  # overrides update_inner: the binding would bypass it
        calls = 0

        def update_inner(self, quat_wb, rate_b):
            Counted.calls += 1
            return super().update_inner(quat_wb, rate_b)

    sim = Simulation()
    ro = build_rollout(s, controller=Counted.for_simulation(ControlParams(), sim), sim=sim)
    ro.run()
    assert ro.chains[0].inner_fast is None and Counted.calls == 25  # 0.1 s at 250 Hz
    speed = build_rollout(sc.apply_overrides(s, ['rotors.model="speed"']))
    speed.start()
    fast = speed.chains[0].inner_fast  # speed commands through the thrust-to-speed map
    assert fast is not None and fast.kt == speed.sim.rotors.thrust_coefficient
    assert not speed.in_step  # the rotor-speed model is a world block: ticks stay tasks


def test_wind_kernel_compiled_equals_interpreted():
    """solve_wind compiled and interpreted, bit for bit, on random attitudes, velocities and
    drag forces (the Newton on |a_z| > 0 and the quadratic start on a_z = 0 both reached)."""
    jit = wk.compiled()
    rng = np.random.default_rng(3)
    for i in range(2000):
        q = _unit(rng) if i % 4 else np.array([1.0, 0.0, 0.0, 0.0])
        v = rng.normal(0.0, 8.0, 3) * (i % 4 != 1)
        u = rng.normal(0.0, 5.0, 2)
        fx, fy = rng.normal(0.0, 1.5, 2) * (i % 7 != 0)
        k_m, c_m = (0.0125, 0.05) if i % 3 else (0.0, 0.08)
        args = (*q, *v, *u, fx, fy, math.hypot(fx, fy), k_m, c_m)
        assert wk.solve_wind(*args) == jit.solve_wind(*args)


def test_velocity_kernel_compiled_equals_interpreted():
    """velocity_command (with frames' mat_to_quat and body_z_axis compiled into it) bit for
    bit on random states, setpoints and winds that saturate the thrust up and down, the tilt
    and the integrators, with and without the airspeed drag and the rotor drag."""
    from standoff_mj.control import velocity as vk

    jit = vk.compiled()
    rng = np.random.default_rng(2)
    hits = dict.fromkeys(("sat", "free", "clamp"), 0)
    for air, rotor_drag in ((True, 0.0), (False, 0.12)):
        veh = dataclasses.replace(VEH, rotor_drag=rotor_drag)
        g = dataclasses.replace(vk.VelocityGains(), drag_airspeed=air, descent_rate_max=3.0)
        c = vk.VelocityController(g, veh, 0.02)
        for i in range(1500):
            st = rng.uniform(-4.5, 4.5, vk.S_SIZE)
            v = rng.normal(0, 8, 3)
            sp = v + rng.normal(0, 1.0 if i % 3 else 15.0, 3)  # near the setpoint, or far
            args = (*v, *_unit(rng), *sp, *rng.normal(0, 1.0, 3), float(rng.uniform(-4, 4)))
            a, b = st.copy(), st.copy()
            ra = vk.velocity_command(*args, c.kernel_params, a)
            rb = jit.velocity_command(*args, c.kernel_params, b)
            assert ra == rb and np.array_equal(a, b)
            hits["sat" if ra[5] else "free"] += 1
            hits["clamp"] += bool(np.any(np.abs(a[:3]) == 4.0))
    assert min(hits.values()) > 50, hits


def test_guidance_kernel_compiled_equals_interpreted():
    """guidance_update (eq. 26/33, with fields' analytic feed-forward compiled into it) bit
    for bit in 2-D and 3-D, both feed-forwards, target estimates over the speed margin and
    the UAV right above the target (the yaw held)."""
    from standoff_mj.guidance import law as gk
    from standoff_mj.guidance.law import GuidanceLaw, GuidanceParams

    jit = gk.compiled()
    rng = np.random.default_rng(8)
    for dim in (2, 3):
        for ff in ("difference", "analytic"):
            law = GuidanceLaw(GuidanceParams(dimension=dim, feedforward=ff, direction=-1))
            for i in range(500):
                uav = rng.normal(0, 400, 3) if i % 10 else np.array([5.0, 3.0, 120.0])
                tgt = rng.normal(0, 50, 3) if i % 10 else np.array([5.2, 3.1, 0.0])
                vt = rng.normal(0, 10, 3)
                st = np.array([rng.uniform(-3, 3), rng.uniform(15, 25)])
                a, b = st.copy(), st.copy()
                args = (*uav, *tgt, *vt, law.kernel_params)
                assert gk.guidance_update(*args, a) == jit.guidance_update(*args, b)
                assert np.array_equal(a, b)


def test_compile_kernels_across_modules_carries_their_sources():
    """A kernel set that spans modules gets a hash of their sources in its cache names (numba
    keys its cache on the caller's file only): a callee's edit rebuilds it."""
    from standoff_mj.control import velocity as vk
    from standoff_mj.jit import _sources_tag

    k = vk.compiled()
    tag = _sources_tag({"standoff_mj.control.velocity", "standoff_mj.frames"})
    assert k.velocity_command.py_func.__qualname__ == "velocity_command__" + tag
    assert ik.compiled().inner_tick.py_func.__qualname__ == "inner_tick"  # one module: none


KERNEL_MODULES = (
    "standoff_mj.world.rotor_kernel",
    "standoff_mj.control.velocity",
    "standoff_mj.control.inner_kernel",
    "standoff_mj.estimation.ekf_kernel",
    "standoff_mj.estimation.kalman_kernel",
    "standoff_mj.estimation.nav_kernel",
    "standoff_mj.estimation.wind",
    "standoff_mj.guidance.law",
    "standoff_mj.world.air",
    "standoff_mj.world.dryden_field",
    "standoff_mj.sensing.noise",
    "standoff_mj.sensing.pose_kernel",
)


def test_every_kernel_module_declares_its_set_with_jit_kernel_set():
    """One mechanism: no module but jit.py calls compile_kernels or keeps a build cache of its
    own, and the twelve kernel modules' ``compiled`` are the package's only kernel sets."""
    root = Path(standoff_mj.__file__).parent
    for path in root.rglob("*.py"):
        if path.name != "jit.py":
            src = path.read_text()
            assert "compile_kernels" not in src and "_COMPILED" not in src, path
    for name in KERNEL_MODULES:
        assert isinstance(importlib.import_module(name).compiled, jit_mod.KernelSet), name
    ours = {k.__module__ for k in jit_mod.kernel_sets() if k.__module__.startswith("standoff_mj")}
    assert ours == set(KERNEL_MODULES)


def test_each_kernel_set_builds_once_per_process(monkeypatch):
    """After its first call a set returns the same namespace and never builds again (a second
    build here would raise)."""
    sets = [importlib.import_module(name).compiled for name in KERNEL_MODULES]
    first = [k() for k in sets]

    def no_second_build(signatures):
        raise AssertionError(f"{signatures.__module__} built twice")

    monkeypatch.setattr(jit_mod, "compile_kernels", no_second_build)
    for k, ns in zip(sets, first, strict=True):
        assert k.built and k() is ns


def test_concurrent_first_calls_share_one_build(monkeypatch):
    """Threads constructing blocks at once: one build, the same namespace for all."""
    builds = []

    def slow_build(signatures):
        builds.append(signatures)
        time.sleep(0.05)  # holds the build open while the other threads arrive
        return object()

    monkeypatch.setattr(jit_mod, "compile_kernels", slow_build)
    monkeypatch.setattr(jit_mod, "_SETS", [])  # keeps the toy out of the registry
    toy = jit_mod.KernelSet(lambda numba: {})
    got = []
    threads = [threading.Thread(target=lambda: got.append(toy())) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(builds) == 1 and len(got) == 8 and all(g is got[0] for g in got)


def _spd(rng, n):
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


def _predict(fn, F, x, P, Q):
    xo, Po = np.full(x.shape, np.nan), np.full(P.shape, np.nan)
    fn(F, x, P, Q, xo, Po)
    return xo, Po


def _update(fn, x, P, H, z, hx, R, gate):
    m, n = H.shape
    out = [np.full(s, np.nan) for s in ((m, m), (m, m), (m, 1), (n, m), x.shape, P.shape)]
    return (*fn(x, P, H, z, hx, R, gate, *out), *out)


@pytest.mark.parametrize("n, m", [(4, 3), (6, 3), (29, 3), (4, 1), (6, 2)])
def test_kalman_kernel_compiled_equals_interpreted_and_numpy(n, m):
    """predict and gated_update: compiled and interpreted bit for bit; against the numpy
    expressions (filterpy's equations) within rounding: loops and BLAS sum in different
    orders, ~1e-16 relative per operation over a few dozen terms, so 1e-12 relative leaves
    a wide margin while a wrong equation misses it by orders."""
    from standoff_mj.estimation import kalman_kernel as kk

    jit = kk.compiled()
    rng = np.random.default_rng(n * 10 + m)
    n_rejected = 0
    for _ in range(60):
        F = np.eye(n) + 0.04 * rng.normal(size=(n, n))
        x, P, Q = rng.normal(size=(n, 1)), _spd(rng, n) / n, 0.01 * _spd(rng, n)
        H, R = rng.normal(size=(m, n)), _spd(rng, m)
        z = rng.normal(size=(m, 1))
        hx = H @ x + rng.normal(size=(m, 1)) * rng.choice([0.1, 10.0])
        a, b = _predict(kk.predict, F, x, P, Q), _predict(jit.predict, F, x, P, Q)
        assert all(np.array_equal(u, v) for u, v in zip(a, b, strict=True))
        np.testing.assert_allclose(b[0], F @ x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b[1], F @ P @ F.T + Q, rtol=1e-12,
                                   atol=1e-12 * n * np.abs(b[1]).max())  # fmt: skip
        gate = 7.81
        ua = _update(kk.gated_update, x, P, H, z, hx, R, gate)
        ub = _update(jit.gated_update, x, P, H, z, hx, R, gate)
        assert ua[:2] == ub[:2]
        assert all(
            np.array_equal(u, v, equal_nan=True) for u, v in zip(ua[2:], ub[2:], strict=True)
        )
        nis, ok, S, SI, y, K, x1, P1 = ub
        S_ref = H @ P @ H.T + R
        SI_ref = np.linalg.inv(S_ref)
        # Rounding of an n-term sum scales with its terms, not its result (cancellation in
        # the off-diagonals): the absolute bound follows the largest entry.
        np.testing.assert_allclose(S, S_ref, rtol=1e-12, atol=1e-12 * n * np.abs(S_ref).max())
        np.testing.assert_allclose(SI, SI_ref, rtol=1e-10, atol=1e-12 * np.abs(SI_ref).max())
        yr = (z - hx).ravel()
        assert nis == pytest.approx(float(yr @ SI_ref @ yr), rel=1e-10)
        if not ok:
            n_rejected += 1
            assert nis > gate and np.isnan(x1).all() and np.isnan(P1).all()  # outputs untouched
            continue
        K_ref = P @ H.T @ SI_ref
        A = np.eye(n) - K_ref @ H
        np.testing.assert_allclose(x1, x + K_ref @ (z - hx), rtol=1e-10, atol=1e-10)
        P_ref = A @ P @ A.T + K_ref @ R @ K_ref.T
        np.testing.assert_allclose(P1, P_ref, rtol=1e-10, atol=1e-10 * np.abs(P_ref).max())
    assert 0 < n_rejected < 60  # both branches


def test_compiled_blocks_fix_their_parameters_at_construction():
    """The compiled steps read their parameter vectors: assigning gains afterwards would be
    silently ignored, so it raises; GuidanceLaw.params may be replaced (the search guidance
    widens its orbit so) and takes effect."""
    from standoff_mj.control import Mixer, RateController, VelocityController, VelocityGains
    from standoff_mj.guidance.law import GuidanceLaw, GuidanceParams

    for obj, name in ((VelocityController(VelocityGains(), VEH, 0.02), "gains"),
                      (RateController(RateGains(), J, 0.004), "gains"),
                      (Mixer(B, 12.5), "thrust_max"),
                      (Cascade(ControlParams(), VEH, J, B, 12.5, 0.001), "params")):  # fmt: skip
        with pytest.raises(AttributeError):
            setattr(obj, name, getattr(obj, name))
    law = GuidanceLaw(GuidanceParams(radius=200.0))
    law.params = GuidanceParams(radius=220.0)
    uav, tgt, vt = (300.0, 0.0, 100.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    assert law.update(uav, tgt, vt) == GuidanceLaw(GuidanceParams(radius=220.0)).update(
        uav, tgt, vt
    )


def _arrays(res):
    return {k: v for k, v in res.log.arrays.items()}


def _same_logs(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k


def test_in_step_inner_loop_gives_the_task_paths_bits():
    """paper-2d-moving with the inner loop inside mj_step (standoff_mj.sim.instep) and as a
    scheduler task (forced by a foreign control callback): the same log, bit for bit; and
    the callback is gone after the run."""
    import ctypes

    import mujoco

    gc.collect()  # rollouts of earlier tests left unfinished hold the callback until collected
    s = sc.apply_overrides(sc.load("paper-2d-moving"), ["duration=20"])
    ro = build_rollout(s)
    ro.start()
    assert ro.in_step  # the inner loops tick inside mj_step (instep.InStepPhysics)
    assert "inner" not in [t.name for t in ro._scheduler.tasks]
    ro.advance(ro.n_steps)
    fast = _arrays(ro.finish())
    assert mujoco.get_mjcb_control() is None
    foreign = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(lambda m, d: None)
    mujoco.set_mjcb_control(foreign)
    try:
        ro = build_rollout(s)
        ro.start()
        assert not ro.in_step and "inner" in [t.name for t in ro._scheduler.tasks]
        ro.advance(ro.n_steps)
        tasks = _arrays(ro.finish())
        assert mujoco.get_mjcb_control() is foreign  # left in place
    finally:
        mujoco.set_mjcb_control(None)
    _same_logs(fast, tasks)


def test_in_step_falls_back_when_its_callback_is_displaced_and_spares_other_data():
    """A foreign callback installed mid-run: the rollout ticks from Python from then on (the
    same bits as an undisturbed run) and leaves it in place; another MjData stepped while a
    rollout is open steps as with no rollout."""
    import ctypes

    import mujoco

    from standoff_mj.world.physics import load_model

    s = sc.apply_overrides(sc.load("paper-2d-static"), ["duration=10"])
    ref = _arrays(build_rollout(s).run())
    m = load_model()
    d0, d1 = mujoco.MjData(m), mujoco.MjData(m)
    for d in (d0, d1):
        mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
        d.ctrl[:] = (5.0, 4.0, 5.0, 4.0)
    mujoco.mj_step(m, d0, 300)
    ro = build_rollout(s)
    ro.start()
    ro.advance(4000)
    mujoco.mj_step(m, d1, 300)  # the rollout's callback is installed now
    assert np.array_equal(d0.qpos, d1.qpos) and np.array_equal(d0.ctrl, d1.ctrl)
    foreign = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(lambda m, d: None)
    mujoco.set_mjcb_control(foreign)
    try:
        ro.advance(ro.n_steps)
        got = _arrays(ro.finish())
        assert mujoco.get_mjcb_control() is foreign
    finally:
        mujoco.set_mjcb_control(None)
    _same_logs(ref, got)


def test_the_install_step_builds_every_kernel_set():
    """``python -m standoff_mj.jit`` (run by make's set-up) builds the kernel sets of
    KERNEL_MODULES; that list names every module that declares one (a module left out
    would compile in a fresh checkout's first run again: issue #29's cold start)."""
    from pathlib import Path

    import standoff_mj
    from standoff_mj import jit

    root = Path(standoff_mj.__file__).parent
    declaring = sorted(
        "standoff_mj." + ".".join(p.relative_to(root).with_suffix("").parts)
        for p in root.rglob("*.py")
        if "@kernel_set" in p.read_text() and p.name != "jit.py"
    )
    assert sorted(jit.KERNEL_MODULES) == declaring
    times = jit.build_all()
    assert set(times) == set(declaring)
    for name in declaring:  # every set of every module is built (kept by the process)
        import importlib

        mod = importlib.import_module(name)
        sets = [o for o in vars(mod).values() if isinstance(o, jit.KernelSet)]
        assert sets and all(s.built for s in sets), name


def test_the_navigator_chains_inner_loop_is_the_compiled_tick_with_the_python_paths_bits(
    monkeypatch,
):
    """With our navigator, the inner task is the compiled tick bound to the navigator's
    live estimate views (no VehicleState, no Python cascade per tick): paper-2d-moving-real
    over 3 s gives every log array's bits of the Python path (the views switched off), and
    a navigator that overrides ``estimate`` is not bypassed."""
    from standoff_mj.estimation.nav import InsGnssNavigator

    s = sc.apply_overrides(sc.load("paper-2d-moving-real"), ["duration=3"])
    ro = build_rollout(s)
    ro.start()
    chain = ro.chains[0]
    assert isinstance(chain._inner_nav_fast, ik.BoundTick)
    assert chain._inner_nav_fast.kt == ro.sim.rotor_ctrl_view()[1]
    fast = build_rollout(s).run().log.arrays
    monkeypatch.setattr(InsGnssNavigator, "attitude_views", lambda self: None)
    slow_ro = build_rollout(s)
    slow_ro.start()
    assert slow_ro.chains[0]._inner_nav_fast is None
    slow = build_rollout(s).run().log.arrays
    assert fast.keys() == slow.keys()
    for k in fast:
        assert np.array_equal(fast[k], slow[k], equal_nan=True), k
    monkeypatch.undo()

    class Own(InsGnssNavigator):
        def estimate(self):
            return super().estimate()

    nav = ro.chains[0].navigator
    nav.__class__ = Own
    assert nav.attitude_views() is None
