"""Issue #26: the street presets on the model detector over many seeds (~1 min for 20 here).

``python validation/street_seeds.py [--seeds 20] [--first 0] [--workers 2] [--runs
lost-and-found,occluded-street] [--geometry]`` flies each preset (its own detector,
``camera.detector = "model"``) on seeds first .. first + N - 1 and checks each run:
converged (``metrics.converged``, status ok), standoff RMS <= 1.5 % R over the metrics
window, every loss reacquired, no look-alike detection accepted
(``sim.track_metrics.accepted_look_alikes``: a box whose ground point is nearer a
look-alike than the target, validation/coop_street.py's nearest-car rule; the 4 m ground
rule of validation/vision.py reported beside it, not judged). Prints a markdown table
with the street section's own figures (``sim.track_metrics.street_section``: tracked and
line-of-sight fractions, standoff RMS while among the buildings) and the worst figures;
exits 1 if a run fails a check, 2 on a bad argument.

``--geometry``: seed k also draws the geometry (:func:`geometry`, its own generator): the
street's buildings (``world.street.seed = k``), the target's start and speed (lost-and-found
still stops under the carport), the vehicle's start bearing and range, and an oncoming
look-alike's timing, so the seeds differ in what the camera looks through, not only in the
noise. ``--vary street,starts,speed,traffic``: only those factors (each drawn as in the
whole sweep), to see which one a failure comes from. ``--set KEY=VALUE`` (repeatable): an
override for every run (after the geometry's), e.g. to try a setting over the sweep.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import statistics
import sys

RUNS = ("lost-and-found", "occluded-street")
RMS_FRACTION = 0.015  # of R, as validation/vision.py
MISS_M = 4.0  # validation/vision.py's: half the car's length plus the back-projected noise


FACTORS = ("street", "starts", "speed", "traffic")


def geometry(preset: str, seed: int, factors=FACTORS) -> list[str]:
    """The overrides of seed ``seed``'s geometry, drawn from ``default_rng([seed, 26])`` (the
    same draws whichever ``factors`` are kept, so a factor alone is the same as in the
    whole sweep):

    * ``street``: ``world.street.seed = seed`` (the buildings drawn);
    * ``starts``: the target's start x uniform in [-40, 40] m (lost-and-found's stop point
      stays under the carport at x = 315 m) and the vehicle 400-700 m from it at a uniform
      bearing, 100 m up, facing it;
    * ``speed``: the target's speed uniform in [3, 5.5] m/s (under the initiation's 6 m/s
      top speed; above the presets' 4 m/s, ``search.grow_m_s`` raised to it, as the load's
      warning asks);
    * ``traffic``: an oncoming look-alike on the south lane starting 500-1100 m east at
      6-9 m/s (a ``[[traffic]]`` car besides the scene's three).
    """
    import math

    import numpy as np

    bad = set(factors) - set(FACTORS)
    if bad:
        raise ValueError(f"geometry: unknown factors {sorted(bad)} (factors: {FACTORS})")
    rng = np.random.default_rng([seed, 26])
    x0 = float(rng.uniform(-40.0, 40.0))
    v = float(rng.uniform(3.0, 5.5))
    bearing, rng_m = float(rng.uniform(0.0, 2.0 * math.pi)), float(rng.uniform(400.0, 700.0))
    cx, cv = float(rng.uniform(500.0, 1100.0)), float(rng.uniform(6.0, 9.0))
    out = []
    if "street" in factors:
        out.append(f"world.street.seed={seed}")
    if "starts" in factors:
        ux, uy = x0 + rng_m * math.cos(bearing), 3.0 + rng_m * math.sin(bearing)
        out += [f"target.position=[{x0!r}, 3.0, 0.0]", f"uav.position=[{ux!r}, {uy!r}, 100.0]",
                f"uav.yaw={math.atan2(3.0 - uy, x0 - ux)!r}"]  # fmt: skip
        if preset == "lost-and-found":
            out.append(f"target.stop_distance={315.0 - x0!r}")
    if "speed" in factors:
        if v > 4.0:  # the search region must grow as fast as the car drives (the load warns)
            out.append(f"search.grow_m_s={v!r}")
        out.append(f"target.speed={v!r}" if preset == "lost-and-found" else
                   f"target.velocity=[{v!r}, 0.0, 0.0]")  # fmt: skip
    if "traffic" in factors:
        out.append(f'traffic=[{{motion = "constant_velocity", position = [{cx!r}, -3.0, 0.0], '
                   f"velocity = [{-cv!r}, 0.0, 0.0]}}]")  # fmt: skip
    return out


def one(job: tuple) -> dict:
    """One preset on one seed, ``(preset, seed)``, ``(preset, seed, factors)`` (with
    :func:`geometry`'s overrides of those factors) or ``(preset, seed, factors, sets)``
    (``sets``: further scenario overrides, after them): its figures and checks."""
    import standoff_mj
    from standoff_mj.sim.mot import target_mot
    from standoff_mj.sim.track_metrics import (
        accepted_look_alikes,
        among_buildings,
        street_section,
        track_losses,
    )
    from standoff_mj.world.scenes import building_footprints, scenario_look_alikes, scenario_world

    preset, seed, *rest = job
    factors = rest[0] if rest else ()
    extra = list(rest[1]) if len(rest) > 1 else []
    sets = geometry(preset, seed, factors) if factors else []
    s = standoff_mj.load_scenario(preset, [f"seed={seed}", *sets, *extra])
    r = standoff_mj.run(s)
    m, log = r.metrics, r.log
    fp = building_footprints(scenario_world(s))
    st = street_section(log, fp, s.guidance.radius)
    target = s.target.build(None, s.duration)
    # MOT scores of the track (sim/mot.py), a match within 5 % R: the whole run and the
    # street section (the target among the buildings).
    match = 0.05 * s.guidance.radius
    mot = target_mot(log, target, match)
    mot_st = target_mot(log, target, match, among_buildings(log.target_pos, fp))
    cars = scenario_look_alikes(s).values()
    # Judged by the nearest-car rule (a box whose ground point is nearer a look-alike than
    # the target: validation/coop_street.py's); the 4 m ground rule beside it, not judged: at
    # 400-700 m and 8-14 deg of look-down the target's own boxes back-project 4-7 m off.
    bad = accepted_look_alikes(log, target, cars, math.inf)[0]
    ground_rule = accepted_look_alikes(log, target, cars, MISS_M)[0]
    track = track_losses(log)
    waits = [x["time_to_reacquire_s"] for x in track["losses"] if x["time_to_reacquire_s"]]
    o = {
        "preset": preset, "seed": seed, "status": r.status, "converged": bool(m.converged),
        "settling_s": m.settling_time, "rms_m": m.standoff_rms, "radius_m": s.guidance.radius,
        "look_alikes": bad, "ground_rule": ground_rule, "losses": len(track["losses"]),
        "all_reacquired": bool(track["all_reacquired"]),
        "worst_reacquire_s": max(waits) if waits else 0.0,
        "street_tracked": st["street_tracked_fraction"],
        "street_visible": st["street_visible_fraction"],
        "street_rms_m": st["street_standoff_rms_m"],
        "mota": mot["mota"], "idf1": mot["idf1"], "street_mota": mot_st["mota"],
        "street_idf1": mot_st["idf1"], "identities": mot["identities"],
    }  # fmt: skip
    o["ok"] = (o["status"] == "ok" and o["converged"] and o["all_reacquired"] and bad == 0
               and o["rms_m"] <= RMS_FRACTION * o["radius_m"])  # fmt: skip
    return o


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="N seeds (default 20)")
    ap.add_argument("--first", type=int, default=0, help="the first seed (default 0)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--runs", default=",".join(RUNS), help=f"comma-separated, of {RUNS}")
    ap.add_argument(
        "--geometry",
        action="store_true",
        help="each seed also draws the street, the starts, the speed and the traffic",
    )
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override for every run (repeatable)")  # fmt: skip
    ap.add_argument("--vary", default="",
                    help=f"comma-separated: only these geometry factors, of {FACTORS}")  # fmt: skip
    a = ap.parse_args(argv)
    runs = [x.strip() for x in a.runs.split(",") if x.strip()]
    for x in runs:
        if x not in RUNS:
            ap.error(f"--runs: unknown run {x!r} (runs: {', '.join(RUNS)})")
    if a.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {a.seeds!r}")
    if a.workers < 1:
        ap.error(f"--workers must be >= 1, got {a.workers!r}")
    factors = tuple(x.strip() for x in a.vary.split(",") if x.strip())
    for x in factors:
        if x not in FACTORS:
            ap.error(f"--vary: unknown factor {x!r} (factors: {', '.join(FACTORS)})")
    if a.geometry and not factors:
        factors = FACTORS
    import standoff_mj

    for p in runs:  # a bad override: named, exit 2, before any run
        try:
            standoff_mj.load_scenario(p, a.set)
        except ValueError as e:
            ap.error(f"--set: {e}")
    if a.first < 0:
        ap.error(f"--first must be >= 0, got {a.first!r}")
    seeds = range(a.first, a.first + a.seeds)
    jobs = [(p, k, factors, tuple(a.set)) for p in runs for k in seeds]
    if a.workers == 1:
        rows = [one(j) for j in jobs]
    else:
        with multiprocessing.get_context("spawn").Pool(a.workers) as pool:
            rows = pool.map(one, jobs)

    def pct(x):
        return "-" if x is None else f"{100 * x:.0f} %"

    def num(x, f=".1f"):
        return "-" if x is None else format(x, f)

    print("| preset | seed | result | settling [s] | standoff RMS [m] | losses | worst "
          "reacquire [s] | look-alikes accepted (4 m rule) | street: tracked / visible | street "
          "standoff RMS [m] | MOTA / IDF1 (identities) | street MOTA / IDF1 |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for o in rows:
        print(f"| `{o['preset']}` | {o['seed']} | {'PASS' if o['ok'] else 'FAIL'} | "
              f"{num(o['settling_s'])} | {o['rms_m']:.3f} | {o['losses']} | "
              f"{o['worst_reacquire_s']:.1f} | {o['look_alikes']} ({o['ground_rule']}) | "
              f"{pct(o['street_tracked'])} / {pct(o['street_visible'])} | "
              f"{num(o['street_rms_m'])} | {num(o['mota'], '.2f')} / {num(o['idf1'], '.2f')} "
              f"({o['identities']}) | {num(o['street_mota'], '.2f')} / "
              f"{num(o['street_idf1'], '.2f')} |")  # fmt: skip
    for p in runs:
        r = [o for o in rows if o["preset"] == p]
        print(f"{p}: {sum(o['ok'] for o in r)}/{len(r)} pass, standoff RMS max "
              f"{max(o['rms_m'] for o in r):.3f} m, worst reacquire "
              f"{max(o['worst_reacquire_s'] for o in r):.1f} s, look-alikes accepted "
              f"{sum(o['look_alikes'] for o in r)} (4 m rule "
              f"{sum(o['ground_rule'] for o in r)}), MOTA median "
              f"{statistics.median(o['mota'] for o in r):.2f}, IDF1 median "
              f"{statistics.median(o['idf1'] for o in r):.2f}")  # fmt: skip
    return 0 if all(o["ok"] for o in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
