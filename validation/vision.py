"""Acceptance runs of issue #15 on the rendered detector (long: ~2-4 min wall per run here).

``python validation/vision.py [--runs occluded-street,lost-and-found,paper-2d-moving]
[--seeds 0] [--workers 1] [--json FILE] [--set KEY=VALUE ...]`` flies each preset with
``camera.detector = "rendered"`` (320x240), the target EKF on the detector's measured noise
(no hand keys: ``standoff_mj/sensing/detector_noise.py``, 0.58 / 2.38 px at 320x240), per
seed, and checks:

* every run: converged (``metrics.converged``, status ok) and the standoff RMS over the final
  60 s <= 1.5 % R (the issue's bound for ``paper-2d-moving``, applied to all three);
* street presets: no look-alike detection accepted. An accepted detection is a look-alike's
  if its ground point (``det_ground``) is nearer a look-alike (their fixed motions: the
  scene's and the scenario's ``[[traffic]]``, ``world.scenes.scenario_look_alikes``) than
  the target, or farther than ``MISS_M`` from the target;
* ``lost-and-found``: every loss reacquired, the worst time from the target reappearing to
  the track (``metrics.json`` ``track.time_to_reacquire_s``) <= 15 s (issue #26; it was
  60 s for issue #15);
* street presets, the street on its own (issue #26: the final 60 s are in the open field
  after it): while the target is among the buildings
  (:func:`standoff_mj.sim.track_metrics.street_section`: within 15 m of a building's
  footprint, read from the world's MJCF), tracked >= 60 % of the samples and the standoff
  RMS <= 5 % R from the vehicle's first entry into the +-5 % R ring on; the estimate's
  horizontal error RMS there is reported.

Prints one line per run (with its wall time and the EKF error split by track status) and
exits 1 if any check failed, 2 on a bad argument. Results: docs/vision.md.
"""

from __future__ import annotations

import argparse
import sys
import time

import rendered_runs

import standoff_mj
from standoff_mj.app.estimate import estimate_errors
from standoff_mj.sim.track_metrics import (
    accepted_look_alikes,
    street_section,
    track_losses,
)
from standoff_mj.world.scenes import building_footprints, scenario_look_alikes, scenario_world

RUNS = ("occluded-street", "lost-and-found", "paper-2d-moving")
RENDERED = ['camera.detector="rendered"']  # the EKF takes the detector's measured noise
RMS_FRACTION = 0.015  # standoff RMS bound, fraction of R (issue #15)
REACQUIRE_S = 15.0  # lost-and-found: reacquired within 15 s of the target reappearing
STREET_TRACKED = 0.60  # street section: tracked fraction (issue #26)
STREET_RMS_FRACTION = 0.05  # street section: standoff RMS bound, fraction of R (issue #26)
# An accepted detection of the target lies within half the car's length (a partly hidden
# car's box centre moves to its visible half: 2.4 m, docs/vision.md) plus the rendered noise
# back-projected at 300 m (0.6 px x 0.8 m/px / sin 18 deg: ~1.6 m) of its centre; the
# look-alikes' lanes are >= 6 m from the target's.
MISS_M = 4.0


def _look_alike_accepted(s, log) -> tuple[int, float]:
    """(accepted detections that were a look-alike's, worst miss from the target [m])."""
    target = s.target.build(None, s.duration)
    return accepted_look_alikes(log, target, scenario_look_alikes(s).values(), MISS_M)


def one(job: tuple) -> dict:
    """Fly one preset on the rendered detector (``job``: preset, seed, and optionally extra
    ``--set`` overrides); its figures and checks."""
    preset, seed, *extra = job
    s = standoff_mj.load_scenario(preset, [*RENDERED, f"seed={seed}", *(extra[0] if extra else ())])
    w = time.perf_counter()
    r = standoff_mj.run(s)
    wall = time.perf_counter() - w
    m, log = r.metrics, r.log
    est = estimate_errors(log)
    track = track_losses(log)
    det = log.detections
    R = s.guidance.radius
    checks = {
        "converged": r.status == "ok" and bool(m.converged),
        "standoff_rms": bool(m.standoff_rms <= RMS_FRACTION * R),
    }
    out = {
        "preset": preset,
        "seed": seed,
        "wall_s": round(wall, 1),
        "status": str(getattr(r.status, "value", r.status)),
        "settling_s": m.settling_time,
        "standoff_rms_m": m.standoff_rms,
        "standoff_max_m": m.standoff_max,
        "ekf_horizontal_rmse_m": est.horizontal_rmse,
        "ekf_velocity_rmse_m_s": est.velocity_rmse,
        "ekf_by_status": est.to_dict()["horizontal_by_status"],
        "detections": len(det),
        "accepted": int((det[:, 4] > 0.5).sum()),
        "flagged_accepted": int(((det[:, 4] > 0.5) & (det[:, 5] > 0.5)).sum()),
        "losses": len(track["losses"]),
        "all_reacquired": track["all_reacquired"],
        "time_to_reacquire_s": track["time_to_reacquire_s"],
    }
    foot = building_footprints(scenario_world(s))
    if len(foot):
        st = street_section(log, foot, R)
        out.update(st)
        tr, rms = st["street_tracked_fraction"], st["street_standoff_rms_m"]
        checks["street_tracked"] = tr is not None and tr >= STREET_TRACKED
        checks["street_standoff"] = rms is not None and rms <= STREET_RMS_FRACTION * R
    if scenario_look_alikes(s):
        bad, worst = _look_alike_accepted(s, log)
        out["look_alike_accepted"], out["accepted_worst_miss_m"] = bad, worst
        checks["no_look_alike"] = bad == 0
    if preset == "lost-and-found":
        ttr = track["time_to_reacquire_s"]
        checks["reacquired_60s"] = bool(
            track["all_reacquired"] and ttr is not None and ttr <= REACQUIRE_S
        )
    out["checks"] = checks
    out["ok"] = all(checks.values())
    return out


def _line(o: dict) -> str:
    by = ", ".join(f"{k} {v['horizontal_rmse']:.2f} m" for k, v in o["ekf_by_status"].items())
    ttr = o["time_to_reacquire_s"]
    extra = ""
    if "look_alike_accepted" in o:
        extra = f", look-alike accepted {o['look_alike_accepted']}"
        extra += f" (worst miss {o['accepted_worst_miss_m']:.2f} m)"
    if o.get("street_s"):
        f = o["street_standoff_rms_m"]
        extra += (
            f" | street {o['street_start_s']:.0f}-{o['street_end_s']:.0f} s: tracked "
            f"{o['street_tracked_fraction']:.2f} (held {o['street_held_fraction']:.2f}, visible "
            f"{o['street_visible_fraction']:.2f}), "
            f"standoff RMS {'-' if f is None else f'{f:.1f} m'}"
            f", estimate RMS {o['street_estimate_rms_m']:.1f} m"
        )
    failed = [k for k, v in o["checks"].items() if not v]
    return (
        f"{o['preset']:16s} seed {o['seed']}: {'PASS' if o['ok'] else 'FAIL ' + ','.join(failed)}"
        f" | {o['status']}, settling {o['settling_s']:.1f} s, standoff RMS "
        f"{o['standoff_rms_m']:.3f} m, max {o['standoff_max_m']:.3f} m | EKF horizontal "
        f"{o['ekf_horizontal_rmse_m']:.2f} m [{by}] | {o['detections']} detections, "
        f"{o['accepted']} accepted, {o['flagged_accepted']} flagged accepted{extra} | "
        f"{o['losses']} losses, worst time to reacquire "
        f"{'-' if ttr is None else f'{ttr:.1f} s'} | wall {o['wall_s']:.0f} s"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default=",".join(RUNS), help=f"comma-separated, of {RUNS}")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds (default 0)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", help="also write every run's figures to this file")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a scenario override for every run (e.g. camera.window_px=64)",
    )
    a = ap.parse_args(argv)
    runs = rendered_runs.choices(ap, "--runs", a.runs, RUNS)
    seeds = rendered_runs.seeds(ap, a.seeds, a.workers)
    jobs = [(p, k, tuple(a.set)) for p in runs for k in seeds]
    return rendered_runs.finish(rendered_runs.fly(one, jobs, a.workers, _line), a.json)


if __name__ == "__main__":
    sys.exit(main())
