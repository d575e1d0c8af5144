"""The vision audit's failure cases (issue #26), each built from scenario data and flown to the
end on the rendered detector (long: ~2-3 min wall per street run here).

``python validation/audit_cases.py [--cases overtake,convoy,...] [--seeds 0] [--workers 2]
[--finders colour,learned] [--json FILE]`` flies each case with ``camera.detector =
"rendered"`` and each ``camera.finder`` asked for (the EKF on the detector's measured
noise) and checks that it is **tracked to the end on the true target**:

* the run converged (status ok);
* no look-alike detection accepted (``validation/vision.py``'s rule: an accepted detection
  whose ground point is nearer another car than the target, or over 4 m from the target);
* over the final 60 s: tracking in >= 90 % of the samples and the estimate's horizontal
  error RMS <= 4 m (the look-alikes' lanes are >= 6 m from the target's, so a track on one
  of them fails it).

The cases (the audit's words, then what they are here):

* ``overtake``: a look-alike overtaking the target in the open (``paper-2d-moving``, a car
  of the target's paint 40 m behind it at 14 m/s, one lane left: level at 10 s);
* ``convoy``: a convoy follower (``occluded-street``, a car 15 m behind the target at its
  4 m/s);
* ``six-parked``: six parked look-alikes on the kerbs of the street;
* ``noise-blur``: the image model's noise and blur (docs/vision.md's set: 6 DN read noise,
  shot noise, 0.7 px defocus, 10 ms exposure with 5 % body-rate leak, 4x multisampling,
  exposure and white-balance variation);
* ``terracotta``: every building repainted terracotta (``world.building_colors``);
* ``fast-target``: the target at 8 m/s (``initiation.max_speed_m_s`` and ``search.grow_m_s``
  10 m/s, as the load-time warning asks);
* ``low-res``: a 160x120 render.

Prints one line per run and exits 1 if any check failed, 2 on a bad argument. Results:
docs/vision.md, "The audit's cases".
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np
import rendered_runs

import standoff_mj
from standoff_mj.signals import TrackStatus
from standoff_mj.sim.track_metrics import accepted_look_alikes
from standoff_mj.world.scenes import scenario_look_alikes

MISS_M = 4.0  # validation/vision.py's rule (its docstring gives the reason)
FINAL_S = 60.0  # the final window [s]
TRACKED = 0.90  # tracking in the final window
ERROR_M = 4.0  # estimate horizontal RMS in the final window [m]

_PARKED = ", ".join(
    f"{{position = [{x:.1f}, {y:.1f}, 0.0]}}"
    for x, y in ((40.0, 5.5), (95.0, -5.5), (150.0, 5.5), (205.0, -5.5), (260.0, 5.5),
                 (330.0, -5.5))
)  # fmt: skip
_IMAGE = [
    "camera.image.read_noise_dn=6.0", "camera.image.shot_var_per_dn=0.25",
    "camera.image.defocus_sigma_px=0.7", "camera.image.exposure_s=0.01",
    "camera.image.body_rate_leak=0.05", "camera.image.offsamples=4",
    "camera.image.exposure_std=0.05", "camera.image.white_balance_std=0.02",
    "camera.image.gain_tau_s=2.0",
]  # fmt: skip
CASES: dict[str, tuple[str, list[str]]] = {
    "overtake": ("paper-2d-moving", [
        'traffic=[{motion = "constant_velocity", position = [-40.0, 0.0, 0.0], '
        "velocity = [14.0, 0.0, 0.0], lane = 3.5}]"]),
    "convoy": ("occluded-street", [
        'traffic=[{motion = "constant_velocity", position = [-15.0, 3.0, 0.0], '
        "velocity = [4.0, 0.0, 0.0]}]"]),
    "six-parked": ("occluded-street", [f"traffic=[{_PARKED}]"]),
    "noise-blur": ("occluded-street", _IMAGE),
    "terracotta": ("occluded-street", ["world.building_colors=[[0.78, 0.36, 0.22]]"]),
    "fast-target": ("occluded-street", ["target.velocity=[8.0, 0.0, 0.0]",
                                        "initiation.max_speed_m_s=10.0",
                                        "search.grow_m_s=10.0"]),
    "low-res": ("occluded-street", ["camera.render_width=160", "camera.render_height=120"]),
}  # fmt: skip
RENDERED = ['camera.detector="rendered"']


def one(job: tuple[str, int, str]) -> dict:
    """Fly one case on one seed with one finder; its figures and checks."""
    case, seed, finder = job
    preset, sets = CASES[case]
    s = standoff_mj.load_scenario(preset, [*RENDERED, f'camera.finder="{finder}"',
                                           f"seed={seed}", *sets])  # fmt: skip
    w = time.perf_counter()
    r = standoff_mj.run(s)
    wall = time.perf_counter() - w
    log = r.log
    t = np.asarray(log.t)
    final = t >= t[-1] - FINAL_S
    tracking = np.asarray(log.track_status)[final] == TrackStatus.TRACKING.code
    est, tp = np.asarray(log.target_est_pos)[final], np.asarray(log.target_pos)[final]
    e = np.hypot(est[:, 0] - tp[:, 0], est[:, 1] - tp[:, 1])
    err = float(np.sqrt(np.mean(e[np.isfinite(e)] ** 2))) if np.isfinite(e).any() else math.inf
    target = s.target.build(None, s.duration)
    bad, worst = accepted_look_alikes(log, target, scenario_look_alikes(s).values(), MISS_M)
    checks = {
        "converged": r.status == "ok" and bool(r.metrics.converged),
        "no_look_alike": bad == 0,
        "tracked_at_end": float(np.mean(tracking)) >= TRACKED,
        "on_target_at_end": err <= ERROR_M,
    }
    return {
        "case": case, "preset": preset, "seed": seed, "finder": finder, "status": str(r.status),
        "standoff_rms_m": r.metrics.standoff_rms, "final_tracked": float(np.mean(tracking)),
        "final_error_rms_m": err, "look_alike_accepted": bad, "worst_miss_m": worst,
        "detections": len(log.detections), "sim_s": float(t[-1]), "wall_s": round(wall, 1),
        "checks": checks, "ok": all(checks.values()),
    }  # fmt: skip


def _line(o: dict) -> str:
    failed = [k for k, v in o["checks"].items() if not v]
    return (
        f"{o['case']:12s} {o['finder']:7s} seed {o['seed']}: "
        f"{'PASS' if o['ok'] else 'FAIL ' + ','.join(failed)}"
        f" | {o['status']}, standoff RMS {o['standoff_rms_m']:.2f} m | final 60 s: tracked "
        f"{o['final_tracked']:.2f}, estimate error RMS {o['final_error_rms_m']:.2f} m | "
        f"look-alike accepted {o['look_alike_accepted']} | {o['detections']} detections | "
        f"{o['sim_s']:.0f} s in {o['wall_s']:.0f} s wall"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma-separated, of {list(CASES)}")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds (default 0)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--finders", default="colour",
                    help="comma-separated camera.finder values, of colour, learned")  # fmt: skip
    ap.add_argument("--json", help="also write every run's figures to this file")
    a = ap.parse_args(argv)
    cases = rendered_runs.choices(ap, "--cases", a.cases, list(CASES))
    seeds = rendered_runs.seeds(ap, a.seeds, a.workers)
    finders = rendered_runs.choices(ap, "--finders", a.finders, ["colour", "learned"])
    jobs = [(c, k, f) for c in cases for k in seeds for f in finders]
    return rendered_runs.finish(rendered_runs.fly(one, jobs, a.workers, _line), a.json)


if __name__ == "__main__":
    sys.exit(main())
