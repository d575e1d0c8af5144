"""Acceptance of ``coop-street-real`` (issue #23): everything at once, on three seeds.

``python validation/coop_street.py [--seeds 0 1 2] [--workers 2] [--out DIR]`` flies the
preset per seed and checks, per vehicle: converged, standoff RMS <= 2 % of R over the final
window (``metrics.window``, 60 s), no look-alike detection accepted (each vehicle's own
detections, :func:`standoff_mj.sim.track_metrics.vehicle_events`: an accepted detection the
camera's truth flag marks as not the target's, column 5; the ground-point rule of
``validation/vision.py`` is reported beside it but not judged, because with realistic
sensors the navigator's and the gimbal's pose errors put the target's own ground points
several metres off, past its 4 m rule); for the fleet:
orbit-phase spacing RMS <= 3 deg over that window. Prints one line per seed and exits 1 if
any check fails. Figures: docs/cooperative.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

import standoff_mj
from standoff_mj.sim.track_metrics import accepted_look_alikes, vehicle_events
from standoff_mj.world.scenes import distractors

PRESET = "coop-street-real"
STANDOFF_FRACTION = 0.02  # of R, per vehicle, final window (the figure)
PHASE_RMS_DEG = 3.0
# An accepted ground point farther than this from the target is not the target's: the
# look-alikes' lanes are >= 6 m from the target's (validation/vision.py, same rule).
MISS_M = 4.0


def one(seed: int) -> dict:
    s = standoff_mj.load_scenario(PRESET, [f"seed={seed}"])
    t0 = time.perf_counter()
    r = standoff_mj.run(s)
    wall = time.perf_counter() - t0
    log, f = r.log, r.fleet
    n, radius = s.vehicles.count, s.guidance.radius
    cars = distractors(s.world.scene).values()
    target = s.target.build(None, s.duration)  # the preset's target is not random
    looks, ground_rule = [], []
    for i in range(n):
        ev = vehicle_events(log, i)
        d = np.asarray(ev.detections, float).reshape(-1, 6)
        looks.append(int(np.sum((d[:, 4] > 0.5) & (d[:, 5] > 0.5))))
        ground_rule.append(accepted_look_alikes(ev, target, cars, MISS_M)[0])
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
        "ground_rule_count": ground_rule,
        "fused_rmse_m": f.fused_rmse,
        "detections": [len(vehicle_events(log, i).detections) for i in range(n)],
        "sim_s": float(log.t[-1]),
        "wall_s": wall,
        "checks": checks,
        "ok": all(checks.values()),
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
            f"accepted {o['look_alike_accepted']} (ground rule {o['ground_rule_count']}), fused "
            f"RMSE {o['fused_rmse_m']:.1f} m, detections {o['detections']}, "
            f"{o['sim_s']:.0f} s in {o['wall_s']:.0f} s wall: {'ok' if o['ok'] else 'FAIL'}"
        )
    if a.out is not None:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "results.json").write_text(json.dumps(rows, indent=1))
    return 0 if all(o["ok"] for o in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
