"""Issue #26: the street presets on the model detector over many seeds (~1 min for 20 here).

``python validation/street_seeds.py [--seeds 20] [--workers 2] [--runs lost-and-found,
occluded-street]`` flies each preset (its own detector, ``camera.detector = "model"``) on
seeds 0 .. N-1 and checks each run: converged (``metrics.converged``, status ok), standoff
RMS <= 1.5 % R over the metrics window, every loss reacquired, no look-alike detection
accepted (``sim.track_metrics.accepted_look_alikes``, the rule of validation/vision.py).
Prints a markdown table and the worst figures; exits 1 if a run fails a check, 2 on a bad
argument.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys

RUNS = ("lost-and-found", "occluded-street")
RMS_FRACTION = 0.015  # of R, as validation/vision.py
MISS_M = 4.0  # validation/vision.py's: half the car's length plus the back-projected noise


def one(job: tuple[str, int]) -> dict:
    """One preset on one seed: its figures and checks."""
    import standoff_mj
    from standoff_mj.sim.track_metrics import accepted_look_alikes, track_losses
    from standoff_mj.world.scenes import scenario_look_alikes

    preset, seed = job
    s = standoff_mj.load_scenario(preset, [f"seed={seed}"])
    r = standoff_mj.run(s)
    m, log = r.metrics, r.log
    target = s.target.build(None, s.duration)
    bad, worst = accepted_look_alikes(log, target, scenario_look_alikes(s).values(), MISS_M)
    track = track_losses(log)
    waits = [x["time_to_reacquire_s"] for x in track["losses"] if x["time_to_reacquire_s"]]
    o = {
        "preset": preset, "seed": seed, "status": r.status, "converged": bool(m.converged),
        "settling_s": m.settling_time, "rms_m": m.standoff_rms, "radius_m": s.guidance.radius,
        "look_alikes": bad, "losses": len(track["losses"]),
        "all_reacquired": bool(track["all_reacquired"]),
        "worst_reacquire_s": max(waits) if waits else 0.0,
    }  # fmt: skip
    o["ok"] = (o["status"] == "ok" and o["converged"] and o["all_reacquired"] and bad == 0
               and o["rms_m"] <= RMS_FRACTION * o["radius_m"])  # fmt: skip
    return o


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeds 0 .. N-1 (default 20)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--runs", default=",".join(RUNS), help=f"comma-separated, of {RUNS}")
    a = ap.parse_args(argv)
    runs = [x.strip() for x in a.runs.split(",") if x.strip()]
    for x in runs:
        if x not in RUNS:
            ap.error(f"--runs: unknown run {x!r} (runs: {', '.join(RUNS)})")
    if a.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {a.seeds!r}")
    if a.workers < 1:
        ap.error(f"--workers must be >= 1, got {a.workers!r}")
    jobs = [(p, k) for p in runs for k in range(a.seeds)]
    if a.workers == 1:
        rows = [one(j) for j in jobs]
    else:
        with multiprocessing.get_context("spawn").Pool(a.workers) as pool:
            rows = pool.map(one, jobs)
    print("| preset | seed | result | settling [s] | standoff RMS [m] | losses | worst "
          "reacquire [s] | look-alikes accepted |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for o in rows:
        print(f"| `{o['preset']}` | {o['seed']} | {'PASS' if o['ok'] else 'FAIL'} | "
              f"{o['settling_s']:.1f} | {o['rms_m']:.3f} | {o['losses']} | "
              f"{o['worst_reacquire_s']:.1f} | {o['look_alikes']} |")  # fmt: skip
    for p in runs:
        r = [o for o in rows if o["preset"] == p]
        print(f"{p}: {sum(o['ok'] for o in r)}/{len(r)} pass, standoff RMS max "
              f"{max(o['rms_m'] for o in r):.3f} m, worst reacquire "
              f"{max(o['worst_reacquire_s'] for o in r):.1f} s, look-alikes accepted "
              f"{sum(o['look_alikes'] for o in r)}")  # fmt: skip
    return 0 if all(o["ok"] for o in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
