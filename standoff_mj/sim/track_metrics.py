"""Track loss and reacquisition of a logged run: pure functions of the log's arrays.

A *loss* is a maximal run of samples whose ``track_status`` is "lost" (code 3). It ends at
the first later sample whose status is "tracking" (code 1): the reacquisition. The target
*reappears* at the first sample of the loss (or after it) at which the line of sight from
the camera to the true target centre is clear (the ``target_los`` column, 1 = clear, logged
by the search camera); the time to reacquire is reacquisition minus reappearance. Without a
``target_los`` column the reappearance is the start of the loss.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from standoff_mj.signals import TrackStatus

__all__ = ["track_losses", "accepted_look_alikes"]

_LOST = TrackStatus.LOST.code
_TRACKING = TrackStatus.TRACKING.code


def _f(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def track_losses(log) -> dict:
    """``{"losses": [...], "time_to_reacquire_s": worst, "all_reacquired": bool}``.

    Each loss: ``t_lost``, ``t_visible`` (reappearance), ``t_reacquired`` [s] (None if the
    run ended first) and ``time_to_reacquire_s``. ``time_to_reacquire_s`` is the largest
    over the losses (None if there was none or one never ended); times in seconds.
    """
    t = np.asarray(log.t, float)
    code = np.asarray(log.track_status, float)
    arrays = getattr(log, "arrays", {})
    los = np.asarray(arrays["target_los"], float) if "target_los" in arrays else None
    losses = []
    lost = code == _LOST
    i, n = 0, len(t)
    while i < n:
        if not lost[i]:
            i += 1
            continue
        j = i
        while j < n and code[j] != _TRACKING:
            j += 1
        t_back = t[j] if j < n else math.nan
        if los is None:
            t_vis = t[i]
        else:
            seen = np.nonzero(los[i:] == 1.0)[0]
            t_vis = t[i + seen[0]] if len(seen) else math.nan
        if math.isfinite(t_vis) and math.isfinite(t_back) and t_vis > t_back:
            t_vis = t[i]  # reacquired before a clear ray was logged (LOS sampled at frames)
        dt = t_back - t_vis
        losses.append(
            {
                "t_lost": float(t[i]),
                "t_visible": _f(t_vis),
                "t_reacquired": _f(t_back),
                "time_to_reacquire_s": _f(dt),
            }
        )
        i = j
    worst = None
    if losses and all(x["time_to_reacquire_s"] is not None for x in losses):
        worst = max(x["time_to_reacquire_s"] for x in losses)
    return {
        "losses": losses,
        "time_to_reacquire_s": worst,
        "all_reacquired": all(x["t_reacquired"] is not None for x in losses),
    }


def accepted_look_alikes(log, target, look_alikes, miss_m: float) -> tuple[int, float]:
    """Accepted detections that were not the target: ``(count, worst miss [m])``.

    An accepted detection (``detections`` column 4) is a look-alike's if its ground point
    (``det_ground``, horizontal) is nearer one of ``look_alikes`` (motions with
    ``state(t).position_w``, e.g. ``world.scenes.distractors``) than ``target`` (the run's
    target motion) at its capture time, or farther than ``miss_m`` [m] from the target.
    The worst miss is the largest target-to-ground-point distance [m] (NaN if none).
    """
    det = np.asarray(log.detections, float)
    ground = np.asarray(log.det_ground, float)
    acc = det[:, 4] > 0.5 if len(det) else np.zeros(0, bool)
    bad, worst = 0, math.nan
    for t, g in zip(det[acc, 0], ground[acc], strict=True):
        if not np.isfinite(g[:2]).all():
            continue
        d_t = math.dist(g[:2], target.state(t).position_w[:2])
        d_o = min((math.dist(g[:2], o.state(t).position_w[:2]) for o in look_alikes),
                  default=math.inf)  # fmt: skip
        worst = d_t if not math.isfinite(worst) else max(worst, d_t)
        bad += d_o < d_t or d_t > miss_m
    return bad, worst


def vehicle_events(log, i: int):
    """Vehicle ``i``'s detection events as an object with ``detections`` (M, 6) and
    ``det_ground`` (M, 3), the input of :func:`accepted_look_alikes`: vehicle 0's own
    columns, a further vehicle's rows of ``fleet_detections`` / ``fleet_det_ground``."""

    if i == 0:
        return SimpleNamespace(detections=log.detections, det_ground=log.det_ground)
    fd = np.asarray(log.arrays.get("fleet_detections", np.zeros((0, 7))), float)
    fg = np.asarray(log.arrays.get("fleet_det_ground", np.zeros((0, 3))), float)
    rows = fd[:, 0] == i
    return SimpleNamespace(detections=fd[rows, 1:], det_ground=fg[rows])
