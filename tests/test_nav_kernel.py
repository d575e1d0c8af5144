"""The navigator's compiled step (estimation/nav_kernel.py): the interpreted kernel's bits,
and the numpy expressions of the filter's equations to rounding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from standoff_mj.estimation import nav_kernel as nk
from standoff_mj.frames import quat_to_mat

N = nk.N_STATES
P, V, TH, BG, BA, BM, BN, BH, BO = nk.P, nk.V, nk.TH, nk.BG, nk.BA, nk.BM, nk.BN, nk.BH, nk.BO
SL = nk.STATE.slots


def _unit(rng, n=4):
    q = rng.normal(size=n)
    return q / np.linalg.norm(q)


def _spd(rng, n=N):
    """A covariance of the filter's scales (positive definite, off-diagonal terms)."""
    a = rng.normal(size=(n, n)) * np.logspace(-4, 0, n)
    return a @ a.T + np.diag(np.full(n, 1e-6))


def _prm(rng):
    return nk.PRM.pack(
        dt=0.004, g=(0.0, 0.0, -9.81), qg=rng.uniform(1e-8, 1e-6), qa=rng.uniform(1e-4, 1e-2),
        qbg=1e-10, qba=1e-7, qbm=1e-16, phi_n=math.exp(-0.02 / 300.0),
        sbn=rng.uniform(0.2, 1.0, 3), phi_h=math.exp(-0.02 / 120.0), sbh=0.5, qbh_rw=1e-4,
        r_mag=rng.uniform(1e-14, 1e-12), m_w=(0.0, 2.2e-5, -4.2e-5), r_baro=0.01,
        r_gnss=rng.uniform(0.01, 1.0, 6),
    )  # fmt: skip


def _state(rng, hist_len=7):
    X = nk.STATE.zeros()
    for name, (i, n) in SL.items():
        X[i : i + n] = rng.normal(0.0, 1.0, n) * {"bm": 1e-6, "bg": 1e-3, "ba": 0.05}.get(name, 1.0)
    X[SL["q"][0] : SL["q"][0] + 4] = _unit(rng)
    X[SL["dt_acc"][0]] = rng.choice([0.0, 0.004, 0.02])
    X[SL["hist_head"][0]] = float(rng.integers(0, hist_len))
    X[SL["hist_n"][0]] = float(rng.integers(0, hist_len + 1))
    return X


def test_step_compiled_equals_interpreted():
    """step compiled and interpreted, bit for bit, over random states and inputs that reach
    every branch: the first sample, the covariance step with and without IMU time, each
    fusion, a fix found in the history and one not (the current state), the ring's wrap."""
    jit = nk.compiled()
    rng = np.random.default_rng(5)
    hits = dict.fromkeys(("first", "cov", "cov_skipped", "mag", "baro", "fix_hist",
                          "fix_now", "wrap"), 0)  # fmt: skip
    for _ in range(60):
        prm, L = _prm(rng), int(rng.integers(3, 9))
        X, Pm, A, hist = _state(rng, L), _spd(rng), np.eye(N) + 0.01 * rng.normal(size=(N, N)), \
            rng.normal(size=(L, 7))  # fmt: skip
        t = float(rng.uniform(0.0, 100.0))
        hist[:, 0] = t - 0.004 * np.arange(L)[::-1]
        a = [X.copy(), Pm.copy(), A.copy(), hist.copy()]
        b = [X.copy(), Pm.copy(), A.copy(), hist.copy()]
        for k in range(12):
            t += 0.004
            w_m, f_m = tuple(rng.normal(0.0, 0.5, 3)), tuple(rng.normal((0, 0, 9.8), 2.0))
            m_b = tuple(rng.normal(0.0, 4e-5, 3))
            first = k == 0 and rng.random() < 0.5
            do_cov = first or rng.random() < 0.4  # the first: with dt_acc 0 a third of runs
            do_mag, do_baro, do_fix = rng.random(3) < 0.3
            back = int(rng.integers(0, L + 3))  # beyond the ring: no entry, the current state
            fix = (t - 0.004 * back, *rng.normal(0.0, 5.0, 6))
            z = float(rng.normal(0.0, 5.0))
            args = (prm, t, w_m, f_m, first, do_cov, do_mag, m_b, do_baro, z, do_fix, fix)
            had_time = a[0][SL["dt_acc"][0]] > 0.0 or not first
            n_held = a[0][SL["hist_n"][0]]
            out_a = nk.step(*a, *args)
            out_b = jit.step(*b, *args)
            for u, v in zip(a, b, strict=True):
                assert np.array_equal(u, v, equal_nan=True), np.nanmax(np.abs(u - v))
            assert np.array_equal(out_a, out_b, equal_nan=True)
            hits["first"] += first
            hits["cov"] += do_cov and had_time
            hits["cov_skipped"] += do_cov and not had_time
            hits["mag"] += do_mag
            hits["baro"] += do_baro
            hits["fix_hist"] += do_fix and back < min(n_held + 1, L)
            hits["fix_now"] += do_fix and back >= L
            hits["wrap"] += a[0][SL["hist_head"][0]] == 0.0
    assert min(hits.values()) >= 3, hits


def _numpy_predict(X, Pm, A, prm, dt):
    """The covariance step as the numpy expressions it replaced (nav.py before the kernel)."""
    q = X[SL["q"][0] : SL["q"][0] + 4]
    R = np.array(quat_to_mat(tuple(q))).reshape(3, 3)
    f_w = R @ X[SL["f"][0] : SL["f"][0] + 3]
    sk = np.array([[0.0, -f_w[2], f_w[1]], [f_w[2], 0.0, -f_w[0]], [-f_w[1], f_w[0], 0.0]])
    F = np.zeros((N, N))
    F[P : P + 3, V : V + 3] = np.eye(3)
    F[V : V + 3, TH : TH + 3] = -sk
    F[V : V + 3, BA : BA + 3] = -R
    F[TH : TH + 3, BG : BG + 3] = -R
    Phi = np.eye(N) + F * dt + 0.5 * (F @ F) * dt * dt
    o = nk.PRM.slots
    phi_n, phi_h = prm[o["phi_n"][0]], prm[o["phi_h"][0]]
    Phi[BN : BN + 3, BN : BN + 3] = np.eye(3) * phi_n
    Phi[BH, BH] = phi_h
    Qc = np.zeros(N)
    for s, key in ((V, "qa"), (TH, "qg"), (BG, "qbg"), (BA, "qba"), (BM, "qbm")):
        Qc[s : s + 3] = prm[o[key][0]]
    Q = np.diag(Qc * dt)
    Q = 0.5 * (Phi @ Q @ Phi.T + Q)
    sbn = prm[o["sbn"][0] : o["sbn"][0] + 3]
    for i in range(3):
        Q[BN + i, BN + i] = sbn[i] ** 2 * (1.0 - phi_n**2)
    Q[BH, BH] = prm[o["sbh"][0]] ** 2 * (1.0 - phi_h**2) + prm[o["qbh_rw"][0]] * dt
    return Phi @ Pm @ Phi.T + Q, Phi @ A


def _numpy_correct(Pm, A, H, y, Rm):
    PHt = Pm @ H.T
    Si = np.linalg.inv(H @ PHt + Rm)
    K = PHt @ Si
    IKH = np.eye(N) - K @ H
    return IKH @ Pm @ IKH.T + K @ Rm @ K.T, IKH @ A, K @ y, float(y @ Si @ y)


def _close(a, b, scale):
    # Rounding only: the loops sum the same products in another order than BLAS (and skip
    # exact zeros), ~1e-16 relative per operation over a few dozen terms; 1e-12 of the
    # matrix's scale leaves 4 orders of margin and catches any wrong term (a missing
    # coupling is >= 1e-6 of it here).
    assert np.max(np.abs(a - b)) <= 1e-12 * scale, np.max(np.abs(a - b)) / scale


@pytest.mark.parametrize("seed", range(5))
def test_kernels_match_the_numpy_equations(seed):
    """predict_cov and correct (through each fusion's H) give the numpy expressions' P, A,
    error injection and NIS to rounding."""
    jit = nk.compiled()
    rng = np.random.default_rng(seed)
    prm, X, Pm = _prm(rng), _state(rng), _spd(rng)
    A = np.eye(N) + 0.01 * rng.normal(size=(N, N))
    want_P, want_A = _numpy_predict(X, Pm, A, prm, 0.02)
    X2, P2, A2 = X.copy(), Pm.copy(), A.copy()
    jit.predict_cov(X2, P2, A2, prm, 0.02)
    _close(P2, want_P, np.max(np.abs(want_P)))
    _close(A2, want_A, np.max(np.abs(want_A)))
    bn = SL["bn"][0]
    assert np.array_equal(X2[bn : bn + 3], X[bn : bn + 3] * prm[nk.PRM.slots["phi_n"][0]])
    # A GNSS-like update: position + bias rows, velocity rows.
    H = np.zeros((6, N))
    for i in range(3):
        H[i, P + i] = H[i, BN + i] = H[3 + i, V + i] = 1.0
    y, Rm = rng.normal(size=6), np.diag(rng.uniform(0.01, 1.0, 6))
    want_P, want_A, dx, nis = _numpy_correct(P2, A2, H, y, Rm)
    X3, P3, A3 = X2.copy(), P2.copy(), A2.copy()
    got = jit.correct(X3, P3, A3, H, y, Rm)
    _close(P3, want_P, np.max(np.abs(want_P)))
    _close(A3, want_A, np.max(np.abs(want_A)))
    assert abs(got - nis) <= 1e-12 * nis
    p, bo = SL["p"][0], SL["bo"][0]
    _close(X3[p : p + 6] - X2[p : p + 6], dx[:6], np.max(np.abs(dx)))
    _close(X3[bo] - X2[bo], dx[BO], np.max(np.abs(dx)))
    c = SL["corr"][0]
    _close(X3[c : c + 6] - X2[c : c + 6], dx[:6], np.max(np.abs(dx)))


def test_fix_fused_against_its_epoch():
    """A fix is compared with the state at its epoch: the history's entry plus the
    corrections injected since, not the current state (the GNSS latency)."""
    jit = nk.compiled()
    rng = np.random.default_rng(2)
    prm, L = _prm(rng), 5
    X, Pm, hist = nk.STATE.zeros(), _spd(rng), np.zeros((L, 7))
    X[SL["q"][0]] = 1.0
    X[SL["hist_n"][0]], X[SL["hist_head"][0]] = 5.0, 2.0
    hist[:, 0] = [10.0, 10.004, 9.988, 9.992, 9.996]  # oldest at the head: 9.988
    hist[0, 1:] = [1.0, 2.0, 3.0, 0.1, 0.2, 0.3]  # the entry at t = 10.0
    X[SL["corr"][0] : SL["corr"][0] + 6] = 0.5
    X[SL["p"][0] : SL["p"][0] + 6] = 100.0  # the current state: far away
    fix = (10.0, 1.5, 2.5, 3.5, 0.6, 0.7, 0.8)  # exactly the epoch's state + corrections
    X2 = X.copy()
    nis = jit.fuse_gnss(X2, Pm.copy(), np.eye(N), hist, prm, fix)
    # Zero residual: nothing injected, NIS 0.
    assert nis == 0.0
    assert np.array_equal(X2[SL["p"][0] : SL["p"][0] + 6], X[SL["p"][0] : SL["p"][0] + 6])
    nis_now = jit.fuse_gnss(X.copy(), Pm.copy(), np.eye(N), hist, prm, (20.0, *fix[1:]))
    assert nis_now > 100.0  # no entry at t = 20 s: against the current state, ~98 m off
