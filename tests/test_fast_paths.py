"""The closed loop's hand-tuned fast paths give the results of the plain code they replace."""

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from standoff_mj.control.mixer import Mixer
from standoff_mj.estimation.ekf import _EKF
from standoff_mj.world.physics import Simulation, free_joint_of


def _spd(rng, n):
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


def test_ekf_update_equals_filterpys():
    """The update with numpy's LAPACK inverse vs filterpy's own (scipy's inverse), on random
    well-conditioned 4-state / 3-measurement problems: the same equations, so only rounding
    differs. S is SPD with eigenvalues >= 3, so cond(S) < ~1e3 and the two inverses agree to
    ~1e-13 relative; 1e-12 leaves a margin, and a wrong equation misses it by orders."""
    rng = np.random.default_rng(0)
    for _ in range(50):
        P, R = _spd(rng, 4), _spd(rng, 3)
        H = rng.normal(size=(3, 4))
        x = rng.normal(size=(4, 1))
        z = rng.normal(size=(3, 1))
        hx = H @ x + rng.normal(size=(3, 1))
        out = []
        for cls in (_EKF, ExtendedKalmanFilter):
            kf = cls(dim_x=4, dim_z=3)
            kf.x, kf.P = x.copy(), P.copy()
            kf.update(z, lambda _x, H=H: H, lambda _x, hx=hx: hx, R=R)
            out.append((kf.x, kf.P, kf.y, kf.SI, kf.K))
        for a, b in zip(*out, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())


def test_ekf_gated_update_equals_update_then_restore():
    """The gate-first update against filterpy's order (update, then NIS, then restore x and P
    if rejected): an accepted frame gives the same x and P bit for bit (the same operations
    in the same order), a rejected one leaves them untouched, and the NIS is the same."""
    rng = np.random.default_rng(1)
    n_rejected = 0
    for _ in range(100):
        P, R = _spd(rng, 4), _spd(rng, 3)
        H = rng.normal(size=(3, 4))
        x = rng.normal(size=(4, 1))
        z = rng.normal(size=(3, 1))
        hx = H @ x + rng.normal(size=(3, 1)) * rng.choice([0.1, 10.0])
        gate = 7.81  # chi-square 95 % for 3 dof
        ref = ExtendedKalmanFilter(dim_x=4, dim_z=3)
        ref.x, ref.P = x.copy(), P.copy()
        ref.update(z, lambda _x, H=H: H, lambda _x, hx=hx: hx, R=R)
        y = ref.y.ravel()
        nis_ref = float(y @ ref.SI @ y)
        kf = _EKF(dim_x=4, dim_z=3)
        kf.x, kf.P = x.copy(), P.copy()
        nis = kf.gated_update(z, H, hx, R, gate)
        np.testing.assert_allclose(nis, nis_ref, rtol=1e-12)  # inverse: LAPACK vs scipy
        if nis > gate:
            n_rejected += 1
            assert np.array_equal(kf.x, x) and np.array_equal(kf.P, P)
        else:
            plain = _EKF(dim_x=4, dim_z=3)
            plain.x, plain.P = x.copy(), P.copy()
            plain.update(z, lambda _x, H=H: H, lambda _x, hx=hx: hx, R=R)
            assert np.array_equal(kf.x, plain.x) and np.array_equal(kf.P, plain.P)
    assert 10 < n_rejected < 90  # both branches exercised


def _mix_loop(mx: Mixer, t, torque):
    """Mixer.mix with its yaw-headroom search written as the loop it was before unrolling."""
    c0, c1, c2, c3 = (tuple(float(v) for v in mx.inverse[:, j]) for j in range(4))
    tx, ty, tz = torque
    umax = mx.thrust_max
    d = [tx * c1[i] + ty * c2[i] for i in range(4)]
    u = [t * c0[i] + d[i] for i in range(4)]
    lo, hi = min(u), max(u)
    if lo < 0.0 or hi > umax:
        dmin = min(d)
        spread = max(d) - dmin
        if spread > umax:
            u = [(di - dmin) * (umax / spread) for di in d]
        else:
            shift = -lo if lo < 0.0 else umax - hi
            u = [ui + shift for ui in u]
    y = [tz * c3[i] for i in range(4)]
    lam = 1.0
    for ui, yi in zip(u, y, strict=True):
        if yi > 0.0:
            if umax - ui < lam * yi:
                lam = (umax - ui) / yi
        elif yi < 0.0 and ui < -lam * yi:
            lam = -ui / yi
    lam = max(lam, 0.0)
    return tuple(min(max(ui + lam * yi, 0.0), umax) for ui, yi in zip(u, y, strict=True))


def test_unrolled_mixer_equals_the_loop():
    """Bit for bit, inside the range and in every saturation branch (thrust from 0 to 1.2x
    the maximum, torques up to the range's edge)."""
    sim = Simulation()
    mx = Mixer(sim.allocation, sim.rotor_thrust_max)
    rng = np.random.default_rng(1)
    tmax = 4 * sim.rotor_thrust_max
    hit_yaw = 0
    for _ in range(3000):
        t = float(rng.uniform(0.0, 1.2 * tmax))
        tq = tuple(float(v) for v in rng.normal(0.0, [2.0, 2.0, 0.5]))
        assert mx.mix(t, tq) == _mix_loop(mx, t, tq)
        hit_yaw += mx.saturated_yaw
    assert hit_yaw > 100  # the yaw-headroom branches were exercised


def test_attitude_views_are_what_attitude_reads():
    sim = Simulation()
    sim.reset((1.0, 2.0, 30.0), 0.7, (1.0, 0.0, 0.0))
    v = int(sim.model.jnt_dofadr[free_joint_of(sim.model, sim.body_id)])  # its free joint
    sim.data.qvel[v + 3 : v + 6] = (0.1, -0.2, 0.3)  # body-frame rates
    qv, wv = sim.attitude_views()
    q, w = sim.attitude()
    assert tuple(qv.tolist()) == q and tuple(wv.tolist()) == w
    sim.step(5)  # views: they follow the data
    q, w = sim.attitude()
    assert tuple(qv.tolist()) == q and tuple(wv.tolist()) == w
