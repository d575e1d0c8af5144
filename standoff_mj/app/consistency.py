"""Filter consistency over a Monte Carlo of seeds, from the logged full covariances.

``python -m standoff_mj.app.consistency PRESET [--seeds 30] [--first-seed 0] [--duration S]
[--workers 2] [--set KEY=VALUE ...] [--save PATH.npz]``
prints, for the target EKF (``target_est_cov``) and the navigator (``nav_cov``), the
ensemble-average NEES per log sample and the fraction of time it lies inside its 95 %
chi-square band ``chi2(n_seeds * dof) / n_seeds`` (the issue #12 criterion: >= 90 %), and
per 10 s window after 20 s (issue #25: >= 90 % of the windows), with the target's
position and velocity blocks also on their own.

``--save`` writes the ensemble's time series (``save_npz``) so that *where* in time a
filter leaves its band, and which states are overconfident, can be read afterwards.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np

__all__ = ["nees_series", "band", "run_seed", "summarise", "windows", "save_npz", "main"]


def _chi2_ppf_large(p: float, k: int) -> float:
    """Chi-square quantile for k dof (Wilson-Hilferty, 0.1 % accurate for k >= 30)."""
    from statistics import NormalDist

    z = NormalDist().inv_cdf(p)
    a = 2.0 / (9.0 * k)
    return k * (1.0 - a + z * math.sqrt(a)) ** 3


def band(n_seeds: int, dof: int, p: float = 0.95) -> tuple[float, float]:
    """95 % band of the ensemble-average NEES of ``n_seeds`` runs with ``dof`` states."""
    k = n_seeds * dof
    lo = _chi2_ppf_large(0.5 * (1.0 - p), k) / n_seeds
    hi = _chi2_ppf_large(0.5 * (1.0 + p), k) / n_seeds
    return lo, hi


def nees_series(log) -> dict[str, np.ndarray]:
    """Per-sample NEES of the target EKF (its dof) and of the navigator (9: p, v, theta);
    NaN where the filter has no track."""
    from standoff_mj.estimation.nav import attitude_error

    d = int(log.meta.get("dimension", 3)) if hasattr(log, "meta") else 3
    idx = [0, 1, 2, 3, 4, 5] if d == 3 else [0, 1, 3, 4]
    e = np.concatenate([log.target_est_pos - log.target_pos,
                        log.target_est_vel - log.target_vel], axis=1)[:, idx]  # fmt: skip
    C = log.target_est_cov[:, idx][:, :, idx]
    ok = log.track_status >= 1
    tn = np.full(len(e), np.nan)
    tn[ok] = np.einsum("ni,nij,nj->n", e[ok], np.linalg.inv(C[ok]), e[ok])
    # The position and velocity blocks on their own (their marginal covariances): the full
    # state's figure can hide a conservative block beside an overconfident one.
    h = len(idx) // 2
    blocks = {}
    for name, sl in (("target_pos", slice(0, h)), ("target_vel", slice(h, 2 * h))):
        b = np.full(len(e), np.nan)
        eb, Cb = e[ok][:, sl], C[ok][:, sl, sl]
        b[ok] = np.einsum("ni,nij,nj->n", eb, np.linalg.inv(Cb), eb)
        blocks[name] = b
    x = np.concatenate([log.uav_pos - log.nav_pos, log.uav_vel - log.nav_vel,
                        attitude_error(log.uav_quat, log.nav_quat)], axis=1)  # fmt: skip
    nn = np.einsum("ni,nij,nj->n", x, np.linalg.inv(log.nav_cov), x)
    # Per-state normalised errors (e / sigma)^2 (NaN without a track): which states carry
    # an excess of the NEES.
    tz = np.full(e.shape, np.nan)
    tz[ok] = e[ok] ** 2 / np.diagonal(C[ok], axis1=1, axis2=2)
    te = np.where(ok[:, None], e, np.nan)
    nz = x**2 / np.diagonal(log.nav_cov, axis1=1, axis2=2)
    return {"target": tn, "nav": nn, "t": log.t, "dof": len(idx),
            "target_z2": tz, "nav_z2": nz, "target_err": te, **blocks}  # fmt: skip


def run_seed(args: tuple[str, int, float, tuple[str, ...]]):
    """One run; returns (t, target NEES, nav NEES, dof, metrics, per-state series) with the
    per-state series the dict ``{"target_z2": (N, dof), "nav_z2": (N, 9)}`` of (e/sigma)^2
    and ``"target_err"`` (N, dof), the signed error estimate - truth [m, m/s]."""
    import standoff_mj

    preset, seed, duration, extra = args
    dur = [] if duration is None else [f"duration={duration}"]  # None: the preset's own
    s = standoff_mj.load_scenario(preset, [f"seed={seed}", *dur, *extra])
    r = standoff_mj.run(s)
    n = nees_series(r.log)
    m = r.metrics
    z2 = {k: n[k] for k in ("target_z2", "nav_z2", "target_err", "target_pos", "target_vel")}
    return n["t"], n["target"], n["nav"], n["dof"], (r.status, m.standoff_rms, m.height_rms), z2


def summarise(results) -> dict:
    """Fractions of time inside the 95 % band for the ensemble of ``results``."""
    n = len(results)
    k = min(len(r[0]) for r in results)
    tgt = np.array([r[1][:k] for r in results])
    nav = np.array([r[2][:k] for r in results])
    dof = results[0][3]
    out = {}
    for name, arr, d in (("target", tgt, dof), ("nav", nav, 9)):
        have = ~np.isnan(arr).any(axis=0)
        mean = arr[:, have].mean(axis=0)
        lo, hi = band(n, d)
        inside = (mean >= lo) & (mean <= hi)
        out[name] = dict(dof=d, band=(lo, hi), fraction_in_band=float(inside.mean()),
                         fraction_low=float((mean < lo).mean()),
                         fraction_high=float((mean > hi).mean()),
                         median=float(np.median(mean)))  # fmt: skip
    t = np.asarray(results[0][0][:k], dtype=float)
    blocks = (("target", tgt, dof), ("target_pos", None, dof // 2),
              ("target_vel", None, dof // 2), ("nav", nav, 9))  # fmt: skip
    for name, arr, d in blocks:
        if arr is None:
            arr = np.array([r[5][name][:k] for r in results])
        out.setdefault(name, {"dof": d, "band": band(n, d)})
        out[name]["windows"] = windows(t, arr, band(n, d))
    out["runs"] = [r[4] for r in results]
    return out


WINDOW_S = 10.0  # the issue's windows (#25): consistency per 10 s, not only over the run
WINDOW_FROM_S = 20.0  # after the acquisition transient


def windows(t, arr, band_: tuple[float, float], width: float = WINDOW_S,
            start: float = WINDOW_FROM_S) -> dict:  # fmt: skip
    """Per ``width`` s window from ``start`` s: the window's mean of the ensemble-average
    NEES (``arr`` (seeds, T), NaN where a seed has no track: samples without every seed are
    left out), judged against the per-sample 95 % band ``band_`` (samples inside a window
    are strongly correlated, so its mean has about the per-sample spread). Returns the
    window starts [s], means, the fraction of windows inside / below / above the band and
    the worst window (largest mean)."""
    have = ~np.isnan(arr).any(axis=0)
    mean = np.where(have, np.nanmean(np.where(have, arr, 0.0), axis=0), np.nan)
    lo, hi = band_
    starts, means = [], []
    t0 = start
    while t0 + width <= t[-1] + 1e-9:
        sel = (t >= t0) & (t < t0 + width) & have
        if sel.any():
            starts.append(t0)
            means.append(float(mean[sel].mean()))
        t0 += width
    m = np.asarray(means)
    if not m.size:
        return {"starts": [], "means": [], "in_band": math.nan, "low": math.nan,
                "high": math.nan, "worst": None}  # fmt: skip
    w = int(np.argmax(m))
    return {"starts": starts, "means": means, "in_band": float(np.mean((m >= lo) & (m <= hi))),
            "low": float(np.mean(m < lo)), "high": float(np.mean(m > hi)),
            "worst": (starts[w], float(m[w]))}  # fmt: skip


TARGET_STATES = {3: ("x", "y", "z", "vx", "vy", "vz"), 2: ("x", "y", "vx", "vy")}
NAV_STATES = ("px", "py", "pz", "vx", "vy", "vz", "roll", "pitch", "yaw")


def save_npz(path: str, results, seeds) -> None:
    """Write the ensemble of ``results`` (``run_seed`` tuples, one per seed in ``seeds``) to
    ``path`` (numpy ``.npz``, float32, compressed; all runs cut to the shortest log):

    ``t`` (T,) s; ``seeds`` (S,); ``target_nees`` (S, T), ``nav_nees`` (S, T) per seed
    (target NaN without a track); ``target_z2`` (S, T, dof), ``nav_z2`` (S, T, 9) the
    per-state (e / sigma)^2 (world ENU: position m, velocity m/s, attitude error rad);
    ``target_err`` (S, T, dof) the target's signed error estimate - truth [m, m/s];
    ``target_states``, ``nav_states`` their names; ``target_band``, ``nav_band`` the
    ensemble's 95 % bands; ``dof``.  Written to ``path + ".tmp"`` and renamed, so a failed
    run leaves no half-written file."""
    import os

    k = min(len(r[0]) for r in results)
    dof = results[0][3]
    f32 = np.float32
    arrays = dict(
        t=np.asarray(results[0][0][:k], dtype=float), seeds=np.asarray(seeds),
        target_nees=np.array([r[1][:k] for r in results], dtype=f32),
        nav_nees=np.array([r[2][:k] for r in results], dtype=f32),
        target_z2=np.array([r[5]["target_z2"][:k] for r in results], dtype=f32),
        nav_z2=np.array([r[5]["nav_z2"][:k] for r in results], dtype=f32),
        target_err=np.array([r[5]["target_err"][:k] for r in results], dtype=f32),
        target_states=np.array(TARGET_STATES[3 if dof == 6 else 2]),
        nav_states=np.array(NAV_STATES), dof=dof,
        target_band=np.array(band(len(results), dof)), nav_band=np.array(band(len(results), 9)),
    )  # fmt: skip
    tmp = path + ".tmp"
    with open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    os.replace(tmp, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("preset")
    ap.add_argument("--seeds", type=int, default=30)
    first_help = "seeds FIRST .. FIRST + SEEDS - 1 (another ensemble of the same size)"
    ap.add_argument("--first-seed", type=int, default=0, help=first_help)
    dur_help = "simulated seconds of each run (default: the scenario's own duration)"
    ap.add_argument("--duration", type=float, default=None, help=dur_help)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", action="append", default=[])
    save_help = "write the ensemble NEES and per-state (e/sigma)^2 time series"
    ap.add_argument("--save", metavar="PATH.npz", default=None, help=save_help)
    a = ap.parse_args(argv)
    if a.save is not None:
        import os

        d = os.path.dirname(os.path.abspath(a.save))
        if not a.save.endswith(".npz") or not os.path.isdir(d):
            ap.error(f"--save {a.save!r}: must be a .npz file in an existing directory")
    if a.seeds < 1 or a.first_seed < 0:
        ap.error(f"--seeds {a.seeds} / --first-seed {a.first_seed}: need seeds >= 1, first >= 0")
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    jobs = [(a.preset, i, a.duration, tuple(a.set)) for i in seeds]
    with ProcessPoolExecutor(a.workers) as pool:
        results = list(pool.map(run_seed, jobs))
    s = summarise(results)
    if a.save is not None:
        save_npz(a.save, results, seeds)
    for name in ("target", "nav"):
        r = s[name]
        print(f"{a.preset} {name}: dof {r['dof']}, band [{r['band'][0]:.2f}, {r['band'][1]:.2f}], "
              f"in band {100 * r['fraction_in_band']:.1f} % (low {100 * r['fraction_low']:.1f} %, "
              f"high {100 * r['fraction_high']:.1f} %), median {r['median']:.2f}")  # fmt: skip
    for name in ("target", "target_pos", "target_vel", "nav"):
        r = s[name]
        w = r["windows"]
        worst = ""
        if w["worst"] is not None:
            t0, m = w["worst"]
            worst = f", worst {m:.2f} at {t0:.0f}-{t0 + WINDOW_S:.0f} s"
        print(f"{a.preset} {name} ({r['dof']} dof, band [{r['band'][0]:.2f}, {r['band'][1]:.2f}]):"
              f" {WINDOW_S:.0f} s windows from {WINDOW_FROM_S:.0f} s in band "
              f"{100 * w['in_band']:.0f} % (low {100 * w['low']:.0f} %, high "
              f"{100 * w['high']:.0f} %){worst}")  # fmt: skip
    st = [x[0] for x in s["runs"]]
    rms = [x[1] for x in s["runs"]]
    hr = [x[2] for x in s["runs"] if x[2] == x[2]]
    h = f", height RMS max {max(hr):.2f} m" if hr else ""
    print(f"{a.preset}: {st.count('ok')}/{len(st)} ok, standoff RMS max {max(rms):.2f} m{h}")
    # The issue #12 criterion (time in band) and #25's (10 s windows after 20 s), >= 90 %.
    ok = all(s[k]["fraction_in_band"] >= 0.9 and s[k]["windows"]["in_band"] >= 0.9
             for k in ("target", "nav"))  # fmt: skip
    # A consistent filter on runs that did not converge is no pass either.
    return 0 if ok and st.count("ok") == len(st) else 1


if __name__ == "__main__":
    raise SystemExit(main())
