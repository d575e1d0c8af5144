"""Multiple-object-tracking scores of the target track against the truth (issue #26): CLEAR
MOT (MOTA, MOTP, misses, false positives, identity switches; Bernardin and Stiefelhagen
2008) and the identity scores (IDF1, IDTP / IDFP / IDFN; Ristani et al. 2016), as
``motmetrics`` computes them (tests/test_mot.py checks it, frame for frame).

The ground truth is the target, present in every log sample (it exists whether or not it
is in view: a tracker that predicts it through an occlusion is right). The hypothesis is the
vehicle's track while it holds one (``track_status`` tracking or coasting), its position the
logged estimate (``target_est_pos``); each held episode (from the sample a track starts to
the sample it is given up) is one hypothesis identity, so a track lost and started again is
a new identity, and one started on a look-alike scores as a false positive and a miss.
Distances are horizontal [m, world ENU]; a hypothesis matches the target within
``match_m``.
"""

from __future__ import annotations

import numpy as np

from standoff_mj.signals import TrackStatus

__all__ = ["held_episodes", "target_mot"]

_TRACKING = float(TrackStatus.TRACKING.code)
_COASTING = float(TrackStatus.COASTING.code)


def held_episodes(status) -> np.ndarray:
    """Per sample the held track's episode number (1, 2, ... from the start), 0 where no
    track is held (``status``: the log's ``track_status`` codes)."""
    s = np.asarray(status, dtype=float)
    held = (s == _TRACKING) | (s == _COASTING)
    starts = held & ~np.concatenate(([False], held[:-1]))
    ep = np.cumsum(starts)
    return np.where(held, ep, 0)


def target_mot(log, target, match_m: float, mask=None) -> dict:
    """The scores of the log's target track (see the module docstring).

    log: a vehicle-0 log (``t``, ``target_est_pos``, ``track_status``); target: the run's
    target motion (``state(t).position_w``); match_m [m] > 0: the match distance; mask:
    optional boolean per sample, the samples scored (e.g. the street section), all if None.
    Returns ``frames`` (ground-truth samples), ``hypotheses`` (held samples), ``matches``,
    ``misses``, ``false_positives``, ``switches``, ``mota``, ``motp_m`` (mean distance of
    the matches, NaN if none), ``idtp``, ``idfp``, ``idfn``, ``idf1``, ``identities`` (held
    episodes scored).
    """
    if not match_m > 0.0:
        raise ValueError(f"target_mot: match_m must be > 0 m, got {match_m!r}")
    t = np.asarray(log.t, dtype=float)
    est = np.asarray(log.target_est_pos, dtype=float)[:, :2]
    ep = held_episodes(np.asarray(log.track_status))
    truth = np.array([target.state(float(x)).position_w[:2] for x in t]).reshape(-1, 2)
    keep = np.ones(len(t), bool) if mask is None else np.asarray(mask, bool)
    ep, est, truth = ep[keep], est[keep], truth[keep]
    d = np.hypot(*(est - truth).T) if len(ep) else np.zeros(0)
    hyp = ep > 0
    match = hyp & (d <= match_m)
    n, nh, nm = int(len(ep)), int(hyp.sum()), int(match.sum())
    # A switch: a match whose identity differs from the previous match's.
    ids = ep[match]
    switches = int(np.count_nonzero(ids[1:] != ids[:-1])) if len(ids) else 0
    misses, fps = n - nm, nh - nm
    # One ground-truth identity: it is given the hypothesis identity it matches most.
    counts = np.bincount(ids) if len(ids) else np.zeros(1, int)
    idtp = int(counts.max()) if len(ids) else 0
    idfp, idfn = nh - idtp, n - idtp
    return {
        "frames": n, "hypotheses": nh, "matches": nm, "misses": misses,
        "false_positives": fps, "switches": switches,
        "mota": 1.0 - (misses + fps + switches) / n if n else float("nan"),
        "motp_m": float(d[match].mean()) if nm else float("nan"),
        "idtp": idtp, "idfp": idfp, "idfn": idfn,
        "idf1": 2.0 * idtp / (nh + n) if nh + n else float("nan"),
        "identities": int(len(np.unique(ep[hyp]))),
    }  # fmt: skip
