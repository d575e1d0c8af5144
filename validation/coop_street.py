"""Acceptance of ``coop-street-real`` (issue #23): everything at once, on three seeds.

``python validation/coop_street.py [--seeds 0 1 2] [--workers 2] [--out DIR]`` flies the
preset per seed and checks, per vehicle: converged, standoff RMS <= 2 % of R over the final
window (``metrics.window``, 60 s), no look-alike detection accepted (each vehicle's own
detections, :func:`standoff_mj.sim.track_metrics.vehicle_events`: an accepted detection
whose ground point lies nearer a look-alike's true position than the target's, the
nearest-car rule of :func:`~standoff_mj.sim.track_metrics.accepted_look_alikes` with no
distance cap); for the fleet: orbit-phase spacing RMS <= 3 deg over that window.

Reported beside it, not judged: the camera's truth flag (``is_outlier``: a box farther than
its own size from the target's projection, which the target's own sliver trips as it drives
behind a building: seed 0, t = 69.2 s, an 11 px box 2.5 m from the car and 74 m from the
nearest look-alike), the 4 m ground rule of ``validation/vision.py`` (pose errors put the
target's own ground points several metres off), the phase lock time, and the street
section (target among the buildings: within 15 m of one,
:func:`~standoff_mj.sim.track_metrics.among_buildings`): the fraction of it the fleet's estimate
was tracking, and each vehicle's standoff RMS over the part of it after the first fused
track (the final window is in the open field after the street). Prints one line per seed
and exits 1 if any check fails. Figures: docs/cooperative.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

import standoff_mj
from standoff_mj.signals import TrackStatus
from standoff_mj.sim.track_metrics import (
    accepted_look_alikes,
    among_buildings,
    vehicle_events,
)
from standoff_mj.world.scenes import building_footprints, scenario_look_alikes, scenario_world

PRESET = "coop-street-real"
STANDOFF_FRACTION = 0.02  # of R, per vehicle, final window (the figure)
PHASE_RMS_DEG = 3.0
# An accepted ground point farther than this from the target is not the target's: the
# look-alikes' lanes are >= 6 m from the target's (validation/vision.py, same rule).
MISS_M = 4.0
BAND = 0.05  # of R: the convergence band of the metrics


def one(seed: int) -> dict:
    s = standoff_mj.load_scenario(PRESET, [f"seed={seed}"])
    t0 = time.perf_counter()
    r = standoff_mj.run(s)
    wall = time.perf_counter() - t0
    log, f = r.log, r.fleet
    keep = os.environ.get("COOP_STREET_LOGS")  # a folder: each seed's log arrays, for study
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        np.savez_compressed(Path(keep) / f"seed{seed}.npz", **log.arrays)
    n, radius = s.vehicles.count, s.guidance.radius
    cars = scenario_look_alikes(s).values()  # the scene's cars and any [[traffic]]
    target = s.target.build(None, s.duration)  # the preset's target is not random
    looks, flagged, ground_rule = [], [], []
    for i in range(n):
        ev = vehicle_events(log, i)
        d = np.asarray(ev.detections, float).reshape(-1, 6)
        looks.append(accepted_look_alikes(ev, target, cars, math.inf)[0])
        flagged.append(int(np.sum((d[:, 4] > 0.5) & (d[:, 5] > 0.5))))
        ground_rule.append(accepted_look_alikes(ev, target, cars, MISS_M)[0])
    street = _street_section(log, radius, building_footprints(scenario_world(s)))
    checks = {
        "converged": all(f.converged),
        "standoff": all(x <= STANDOFF_FRACTION * radius for x in f.standoff_rms),
        "phase": f.phase_rms_deg <= PHASE_RMS_DEG,
        "no_look_alike": sum(looks) == 0,
    }
    return {
        "seed": seed,
        "status": r.status,
        "standoff_rms_m": f.standoff_rms,
        "standoff_limit_m": STANDOFF_FRACTION * radius,
        "phase_rms_deg": f.phase_rms_deg,
        "look_alike_accepted": looks,
        "truth_flag_count": flagged,
        "ground_rule_count": ground_rule,
        "lock_time_s": f.lock_time,
        **street,
        "fused_rmse_m": f.fused_rmse,
        "detections": [len(vehicle_events(log, i).detections) for i in range(n)],
        "sim_s": float(log.t[-1]),
        "wall_s": wall,
        "checks": checks,
        "ok": all(checks.values()),
    }


def _street_section(log, radius: float, footprints) -> dict:
    """While the target is among the buildings: the fraction of samples the fleet's (fused)
    estimate is tracking, and each vehicle's standoff RMS [m] from its first entry into the
    +-5 % R band on (the approach from 500 m out is not standoff keeping)."""
    t = np.asarray(log.t)
    tp = np.asarray(log.target_pos)
    st = np.asarray(log.track_status)
    fp = np.asarray(log.fleet_pos)
    inside = among_buildings(tp, footprints)
    tracking = st == TrackStatus.TRACKING.code
    d = np.hypot(fp[..., 0] - tp[:, None, 0], fp[..., 1] - tp[:, None, 1])
    rms = []
    for i in range(fp.shape[1]):
        band = np.flatnonzero(np.abs(d[:, i] - radius) <= BAND * radius)
        sel = inside & (t >= t[band[0]]) if band.size else np.zeros(len(t), bool)
        rms.append(float(np.sqrt(np.mean((d[sel, i] - radius) ** 2))) if sel.any() else None)
    return {
        "street_end_s": float(t[inside][-1]) if inside.any() else None,
        "street_tracked_fraction": float(np.mean(tracking[inside])) if inside.any() else None,
        "street_standoff_rms_m": rms,
    }


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="write results.json here")
    a = ap.parse_args()
    with Pool(a.workers) as pool:
        rows = pool.map(one, a.seeds)
    for o in rows:
        st = ", ".join(f"{x:.2f}" for x in o["standoff_rms_m"])
        print(
            f"seed {o['seed']}: {o['status']}, standoff RMS [{st}] m (limit "
            f"{o['standoff_limit_m']:.1f}), phase RMS {o['phase_rms_deg']:.2f} deg, look-alike "
            f"accepted {o['look_alike_accepted']} (truth flag {o['truth_flag_count']}, ground "
            f"rule {o['ground_rule_count']}), lock {o['lock_time_s']:.0f} s, street: tracked "
            f"{o['street_tracked_fraction']:.2f}, standoff RMS "
            f"{[round(x, 1) for x in o['street_standoff_rms_m']]} m, fused "
            f"RMSE {o['fused_rmse_m']:.1f} m, detections {o['detections']}, "
            f"{o['sim_s']:.0f} s in {o['wall_s']:.0f} s wall: {'ok' if o['ok'] else 'FAIL'}"
        )
    if a.out is not None:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "results.json").write_text(json.dumps(rows, indent=1))
    return 0 if all(o["ok"] for o in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
