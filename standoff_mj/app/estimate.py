"""How well the target estimate guidance flew on matched the truth (EKF runs only).

Two definitions, both reported (``metrics.json`` ``estimate``, the run summary, sweep rows):

* ``horizontal_rmse`` [m]: RMSE of the horizontal (x, y) position error over
  ``t >= HORIZONTAL_FROM_S`` (20 s, after the first-fix transient). This is the README's
  "EKF horizontal position RMSE, t >= 20 s".
* ``position_rmse`` [m] / ``velocity_rmse`` [m/s]: RMSE of the 3-D error over the whole run,
  first-fix transient and (in 2-D) the unobserved height included, so larger.

``horizontal_by_status`` splits the ``horizontal_rmse`` samples by the logged track status
("tracking", "coasting", "lost", "searching"): the error while detections are fused apart from
the drifting extrapolation of a coast or a lost track (a street run's run-wide figure is
mostly the latter). Per status: ``horizontal_rmse`` [m], ``horizontal_max`` [m], ``n``; the
parts recombine exactly, ``sum n_s rmse_s^2 = n_horizontal horizontal_rmse^2``.

Samples where guidance flew on truth (``track_status == -1``) or where the estimate is not
finite are left out; a truth-fed run has ``n == 0`` and NaN errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from standoff_mj.sim.log import STATUS_CODES, Log

__all__ = ["HORIZONTAL_FROM_S", "EstimateErrors", "estimate_errors", "flew_on_truth"]

HORIZONTAL_FROM_S = 20.0
_TRUTH = STATUS_CODES["truth"]
_SPLIT = ("tracking", "coasting", "lost", "searching")  # every status but truth


@dataclass(frozen=True)
class EstimateErrors:
    """Estimate - truth RMSEs (module docstring); NaN where no sample qualifies.

    position_rmse [m], velocity_rmse [m/s], n: whole run, 3-D. horizontal_rmse [m],
    n_horizontal: x-y position over t >= ``horizontal_from_s`` [s]. by_status: the same samples
    per track status, ``{status: (horizontal_rmse [m], horizontal_max [m], n)}``.
    """

    position_rmse: float
    velocity_rmse: float
    n: int
    horizontal_rmse: float = math.nan
    n_horizontal: int = 0
    horizontal_from_s: float = HORIZONTAL_FROM_S
    by_status: tuple[tuple[str, float, float, int], ...] = ()

    def to_dict(self) -> dict:
        """JSON-ready (NaN becomes None)."""

        def f(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {
            "horizontal_rmse": f(self.horizontal_rmse),
            "horizontal_from_s": self.horizontal_from_s,
            "n_horizontal": self.n_horizontal,
            "position_rmse": f(self.position_rmse),
            "velocity_rmse": f(self.velocity_rmse),
            "n": self.n,
            "horizontal_by_status": {
                name: {"horizontal_rmse": f(rms), "horizontal_max": f(mx), "n": n}
                for name, rms, mx, n in self.by_status
            },
        }

    def status_rmse(self, status: str) -> float:
        """Horizontal RMSE [m] over the samples of one track status (NaN if none)."""
        return next((rms for name, rms, _, _ in self.by_status if name == status), math.nan)


def flew_on_truth(log: Log) -> bool:
    """True if every logged sample was truth-fed (``track_status == -1``); False if empty."""
    return len(log) > 0 and bool(np.all(log.track_status == _TRUTH))


def estimate_errors(log: Log, horizontal_from_s: float = HORIZONTAL_FROM_S) -> EstimateErrors:
    """:class:`EstimateErrors` of a log (``target_est_*`` vs ``target_*``)."""
    nan = math.nan
    if len(log) == 0:
        return EstimateErrors(nan, nan, 0, nan, 0, horizontal_from_s)
    dp = log.target_est_pos - log.target_pos
    dv = log.target_est_vel - log.target_vel
    # Truth-fed samples (track status -1) would report a meaningless zero error.
    sel = np.isfinite(dp).all(axis=1) & np.isfinite(dv).all(axis=1) & (log.track_status != _TRUTH)
    n = int(sel.sum())
    if n == 0:
        return EstimateErrors(nan, nan, 0, nan, 0, horizontal_from_s)
    pos = float(np.sqrt(np.mean(np.sum(dp[sel] ** 2, axis=1))))
    vel = float(np.sqrt(np.mean(np.sum(dv[sel] ** 2, axis=1))))
    late = sel & (log.t >= horizontal_from_s)
    n_h = int(late.sum())
    e2 = np.sum(dp[:, :2] ** 2, axis=1)
    hor = float(np.sqrt(np.mean(e2[late]))) if n_h else nan
    by_status = []
    for name in _SPLIT:
        part = late & (log.track_status == STATUS_CODES[name])
        k = int(part.sum())
        if k:
            by_status.append(
                (name, float(np.sqrt(np.mean(e2[part]))), float(np.sqrt(e2[part].max())), k)
            )
    return EstimateErrors(pos, vel, n, hor, n_h, horizontal_from_s, tuple(by_status))
