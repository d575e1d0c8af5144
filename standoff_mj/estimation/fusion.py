"""Shared target estimates of a fleet (docs/cooperative.md, information architectures).

* :class:`CentralFusion` - one :class:`~standoff_mj.estimation.ekf.TargetEKF` fed every
  vehicle's detections. A detection is sent when the vehicle gets it, lost with
  ``loss_probability`` (a seeded ``numpy.random.Generator``), delivered ``latency_s`` later;
  the filter takes each delivered detection in capture order at its age (filter time -
  capture time), at the communication rate. Each detection carries its own camera pose, so
  one filter serves every camera.
* :class:`CIFusion` - covariance intersection of the vehicles' own estimates (each sent at
  the communication rate, with the same latency and loss), each predicted to now with the
  filter's constant-velocity model; the weight omega minimises the trace of the fused
  covariance (golden-section search), pairwise in vehicle order. Consistent whatever the
  (unknown) correlation of the estimates. Before fusing, a consensus gate keeps the
  largest set of mutually consistent estimates (:func:`consensus`, chi-square 99.9 %):
  one vehicle on a look-alike is left out instead of pulling the fleet's estimate.

Both publish ``estimate()`` (a :class:`~standoff_mj.signals.TargetEstimate`), which the
vehicles fly on and aim with.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from standoff_mj.signals import Detection, TargetEstimate, TrackStatus

__all__ = ["CentralFusion", "CIFusion", "ci_fuse", "consensus", "GATE_CHI2"]

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


class CentralFusion:
    """One filter over all detections. ``ekf``: a fresh TargetEKF (the cue as the others');
    ``latency_s`` [s] >= 0; ``loss_probability`` in [0, 1); ``rng``: message losses."""

    def __init__(
        self, ekf, latency_s: float, loss_probability: float, rng: np.random.Generator
    ) -> None:
        self.ekf = ekf
        self.latency_s = float(latency_s)
        self.loss_probability = float(loss_probability)
        self._rng = rng
        self.reset()

    def reset(self) -> None:
        """Empty inbox, filter reset; counters of sent / lost messages cleared."""
        self.ekf.reset()
        self._inbox: list[tuple[float, float, int, Detection]] = []
        self._seq = 0
        self.sent = self.lost = 0
        self._est: TargetEstimate | None = None

    def start(self, t: float) -> None:
        """Give the filter its start time [s] (the cue's estimate carries it)."""
        self.ekf.predict(t)
        self._est = self.ekf.estimate()

    def send(self, det: Detection, t: float) -> None:
        """A vehicle's detection, sent at ``t`` [s]."""
        self.sent += 1
        if self.loss_probability > 0.0 and self._rng.random() < self.loss_probability:
            self.lost += 1
            return
        self._seq += 1
        self._inbox.append((t + self.latency_s, det.t_capture, self._seq, det))

    def update(self, t: float) -> None:
        """Fuse every detection delivered by ``t`` [s], then predict to ``t``."""
        due = [m for m in self._inbox if m[0] <= t + 1e-12]
        if due:
            self._inbox = [m for m in self._inbox if m[0] > t + 1e-12]
            due.sort(key=lambda m: (m[1], m[2]))
            for _, _, _, det in due:
                self.ekf.update(det)
        self.ekf.predict(t)
        self._est = self.ekf.estimate()

    def estimate(self) -> TargetEstimate:
        """The fused estimate (as of the last :meth:`update`)."""
        return self._est


def _predict(est: TargetEstimate, t: float, q: float, dim: int):
    """Mean (n,) and covariance (n, n) of ``est`` predicted to ``t`` (white-noise accel.)."""
    dt = t - est.t
    p = np.asarray(est.position_w[:dim], dtype=float)
    v = np.asarray(est.velocity_w[:dim], dtype=float)
    x = np.concatenate([p + v * dt, v])
    cov = np.asarray(est.covariance, dtype=float)
    f = np.eye(2 * dim)
    qm = np.zeros((2 * dim, 2 * dim))
    for i in range(dim):
        f[i, dim + i] = dt
        qm[i, i] = q * dt**3 / 3.0
        qm[i, dim + i] = qm[dim + i, i] = q * dt * dt / 2.0
        qm[dim + i, dim + i] = q * dt
    return x, f @ cov @ f.T + qm


# chi-square 99.9 % quantiles by state dimension (4 in 2-D, 6 in 3-D): two estimates of one
# target differ by more than this Mahalanobis distance (covariance pa + pb) one time in 1000.
GATE_CHI2 = {4: 18.467, 6: 22.458}


def consensus(preds: Sequence[tuple[np.ndarray, np.ndarray]], gate: float) -> list[int]:
    """Indices (ascending) of the largest set of estimates ``(x, P)`` consistent with one of
    them (squared Mahalanobis distance of the difference, covariance ``Pa + Pb``, at most
    ``gate``): track-to-track association before CI, so that one vehicle locked on a
    look-alike does not drag the fleet's estimate. Ties: the set whose centre has the
    smallest covariance trace, then the lowest index. Unknown correlation only makes the
    true difference covariance smaller than ``Pa + Pb``: the gate then keeps more."""
    n = len(preds)
    best: list[int] = []
    best_key = None
    for i in range(n):
        xa, pa = preds[i]
        members = []
        for j in range(n):
            if j == i:
                members.append(j)
                continue
            xb, pb = preds[j]
            dx = xb - xa
            try:
                d2 = float(dx @ np.linalg.solve(pa + pb, dx))
            except np.linalg.LinAlgError:
                continue
            if d2 <= gate:
                members.append(j)
        key = (-len(members), float(np.trace(pa)), i)
        if best_key is None or key < best_key:
            best, best_key = members, key
    return best


def ci_fuse(xa, pa, xb, pb, iters: int = 40):
    """Covariance intersection of (xa, Pa) and (xb, Pb): P^-1 = w Pa^-1 + (1 - w) Pb^-1,
    w in [0, 1] minimising trace(P) by golden-section search. Returns (x, P, w)."""
    ia, ib = np.linalg.inv(pa), np.linalg.inv(pb)

    def fused(w: float):
        info = w * ia + (1.0 - w) * ib
        p = np.linalg.inv(info)
        return p, info

    lo, hi = 0.0, 1.0
    c, d = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
    fc, fd = np.trace(fused(c)[0]), np.trace(fused(d)[0])
    for _ in range(iters):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - _GOLDEN * (hi - lo)
            fc = np.trace(fused(c)[0])
        else:
            lo, c, fc = c, d, fd
            d = lo + _GOLDEN * (hi - lo)
            fd = np.trace(fused(d)[0])
    w = 0.5 * (lo + hi)
    # The end points too: the minimum may sit on the boundary (one estimate dominates).
    best = min((np.trace(fused(x)[0]), x) for x in (0.0, w, 1.0))[1]
    p, _ = fused(best)
    x = p @ (best * ia @ xa + (1.0 - best) * ib @ xb)
    return x, p, best


class CIFusion:
    """Covariance intersection of the vehicles' estimates (module docstring).

    ``sources``: one callable per vehicle returning its own current TargetEstimate;
    ``dim`` 2 or 3; ``accel_intensity`` q [m^2/s^3] of the prediction; ``plane_z``: the
    target body's height in 2-D [m]; latency, loss and rng as :class:`CentralFusion`.
    Until a vehicle's first message arrives the fused estimate is vehicle 0's.
    """

    def __init__(
        self,
        sources: Sequence[Callable[[], TargetEstimate]],
        dim: int,
        accel_intensity: float,
        latency_s: float,
        loss_probability: float,
        rng: np.random.Generator,
    ) -> None:
        self.sources = list(sources)
        self.dim = int(dim)
        self.q = float(accel_intensity)
        self.latency_s = float(latency_s)
        self.loss_probability = float(loss_probability)
        self._rng = rng
        self.reset()

    def reset(self) -> None:
        """Forget every message."""
        self._inbox: list[tuple[float, int, TargetEstimate]] = []
        self._latest: dict[int, TargetEstimate] = {}
        self.sent = self.lost = 0
        self.rejected = 0  # estimates left out by the consensus gate (track-to-track)
        self._est: TargetEstimate | None = None

    def start(self, t: float) -> None:
        """The first published estimate: vehicle 0's own at ``t``."""
        self._est = self.sources[0]()

    def update(self, t: float) -> None:
        """Send every vehicle's estimate, take the delivered ones, fuse them at ``t`` [s]."""
        for i, src in enumerate(self.sources):
            e = src()
            if e.status not in (TrackStatus.TRACKING, TrackStatus.COASTING):
                continue  # nothing worth sending
            self.sent += 1
            if self.loss_probability > 0.0 and self._rng.random() < self.loss_probability:
                self.lost += 1
                continue
            self._inbox.append((t + self.latency_s, i, e))
        keep = []
        for m in self._inbox:
            if m[0] <= t + 1e-12:
                self._latest[m[1]] = m[2]
            else:
                keep.append(m)
        self._inbox = keep
        d = self.dim
        fresh = [
            e for _, e in sorted(self._latest.items())
            if t - e.t <= 3.0 and e.status in (TrackStatus.TRACKING, TrackStatus.COASTING)
        ]  # fmt: skip
        if not fresh:
            self._est = self.sources[0]()
            return
        preds = [_predict(e, t, self.q, d) for e in fresh]
        keep = consensus(preds, GATE_CHI2[2 * d])
        self.rejected += len(preds) - len(keep)
        x, p = preds[keep[0]]
        for k in keep[1:]:
            x, p, _ = ci_fuse(x, p, *preds[k])
        fresh = [fresh[k] for k in keep]
        z = fresh[0].position_w[2]
        if d == 2:
            pos, vel = (x[0], x[1], z), (x[2], x[3], 0.0)
            sd = np.sqrt(np.diag(p))
            std = (sd[0], sd[1], 0.0, sd[2], sd[3], 0.0)
        else:
            pos, vel = (x[0], x[1], x[2]), (x[3], x[4], x[5])
            std = tuple(float(v) for v in np.sqrt(np.diag(p)))
        pos = tuple(float(v) for v in pos)
        vel = tuple(float(v) for v in vel)
        std = tuple(float(v) for v in std)
        # Tracking while some fused vehicle sees the car; coasting when every one only
        # predicts (so a fleet's search starts when the car is lost to all of them).
        seen = any(e.status == TrackStatus.TRACKING for e in fresh)
        status = TrackStatus.TRACKING if seen else TrackStatus.COASTING
        self._est = TargetEstimate(t, pos, vel, p, std, status, math.nan)

    def estimate(self) -> TargetEstimate:
        """The fused estimate (as of the last :meth:`update`)."""
        return self._est
