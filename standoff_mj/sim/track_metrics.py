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

__all__ = [
    "track_losses",
    "accepted_look_alikes",
    "among_buildings",
    "street_section",
]

_LOST = TrackStatus.LOST.code
_TRACKING = TrackStatus.TRACKING.code
_COASTING = TrackStatus.COASTING.code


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


# "Among the buildings" is within this distance of one's footprint: the street's 6 m half
# road plus its 3 m kerb to the facades, and the 12.5 m half gap between two blocks.
AMONG_M = 15.0


def among_buildings(points_w, footprints: np.ndarray, within_m: float = AMONG_M) -> np.ndarray:
    """(N,) True where a point (N, >= 2) [m, world ENU] lies within ``within_m`` of a
    footprint (:func:`standoff_mj.world.scenes.building_footprints`)."""
    p = np.asarray(points_w, dtype=float)
    if len(footprints) == 0:
        return np.zeros(len(p), bool)
    x, y = p[:, :1], p[:, 1:2]
    dx = np.maximum(np.maximum(footprints[:, 0] - x, x - footprints[:, 1]), 0.0)
    dy = np.maximum(np.maximum(footprints[:, 2] - y, y - footprints[:, 3]), 0.0)
    return np.any(np.hypot(dx, dy) <= within_m, axis=1)


def street_section(log, footprints: np.ndarray, radius: float, band: float = 0.05) -> dict:
    """What a run did while its target was among the buildings (issue #26's street score).

    log: a vehicle-0 log (``t``, ``target_pos``, ``target_est_pos``, ``track_status``,
    ``uav_pos``); footprints: :func:`standoff_mj.world.scenes.building_footprints` of
    its world; radius: R [m].
    Returns the section's start and end [s] (first and last sample with the target among
    the buildings), its length [s] (samples among them, not the span), the fraction of
    those samples ``tracking`` and the fraction ``tracking`` or ``coasting`` (held: the
    track predicted through a short occlusion), the fraction with the line of sight to the
    target clear (``target_los``, the truth a tracker cannot beat; None without the
    column), the horizontal estimate error RMS [m] over
    them, and the standoff RMS [m] over those from the vehicle's first entry into the
    +-``band`` R ring on (the approach from far out is not standoff keeping), with the
    number of samples it is over; ``None`` figures where there are none.
    """
    t = np.asarray(log.t, dtype=float)
    tp = np.asarray(log.target_pos, dtype=float)
    inside = among_buildings(tp, footprints)
    out = {"street_start_s": None, "street_end_s": None, "street_s": 0.0,
           "street_tracked_fraction": None, "street_held_fraction": None,
           "street_visible_fraction": None,
           "street_estimate_rms_m": None,
           "street_standoff_rms_m": None, "street_standoff_samples": 0}  # fmt: skip
    if not inside.any():
        return out
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    est = np.asarray(log.target_est_pos, dtype=float)
    e = np.hypot(est[:, 0] - tp[:, 0], est[:, 1] - tp[:, 1])
    up = np.asarray(log.uav_pos, dtype=float)
    d = np.hypot(up[:, 0] - tp[:, 0], up[:, 1] - tp[:, 1])
    ring = np.flatnonzero(np.abs(d - radius) <= band * radius)
    keep = inside & (t >= t[ring[0]]) if ring.size else np.zeros(len(t), bool)
    ok = inside & np.isfinite(e)
    status = np.asarray(log.track_status)
    los = getattr(log, "target_los", None)  # the search camera's truth column, if logged
    visible = float(np.mean(np.asarray(los)[inside] > 0.5)) if los is not None else None
    out.update(
        street_start_s=float(t[inside][0]),
        street_end_s=float(t[inside][-1]),
        street_s=float(inside.sum() * dt),
        street_tracked_fraction=float(np.mean(status[inside] == _TRACKING)),
        street_held_fraction=float(np.mean(np.isin(status[inside], (_TRACKING, _COASTING)))),
        street_visible_fraction=visible,
        street_estimate_rms_m=float(np.sqrt(np.mean(e[ok] ** 2))) if ok.any() else None,
        street_standoff_rms_m=(
            float(np.sqrt(np.mean((d[keep] - radius) ** 2))) if keep.any() else None
        ),
        street_standoff_samples=int(keep.sum()),
    )
    return out
