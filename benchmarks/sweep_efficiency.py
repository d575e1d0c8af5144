"""Monte Carlo throughput on 2 workers against 2x the single-run throughput (issue #29).

``python -m benchmarks.sweep_efficiency [--runs 100] [--duration 20] [--preset NAME]
[--reps 2]``

The same ``--runs`` tasks (seeds 0..N-1 of ``--preset``, ``--duration`` s each) run through
the sweep's local backend (:func:`standoff_mj.app.sweep.run_sweep`, results written as a
user's sweep writes them), alternately with 1 worker (in this process) and 2 (the fork pool
of :mod:`standoff_mj.app.pool`), ``--reps`` times. Per pair:

* efficiency = (N / T2) / (2 N / T1) = T1 / (2 T2), T1 and T2 the sweeps' wall times
  (issue #29's target: >= 0.90);
* where the rest goes, from the rows' own ``wall_time_s`` (each run's time inside its
  worker): the pool's work W2 = sum of the 2-worker rows' times, so ``2 T2 - W2`` is the
  pool's overhead over both cores (start-up, hand-off and writing, the tail where one
  worker waits for the other's last run); ``W2 / W1`` is how much slower a run is while
  another runs beside it (the two cores share caches and memory bandwidth, and this VM's
  neighbours).

A sweep is counted only if every one of its N rows ran to the end (status ok or
not_converged: a short run is not judged); anything else stops the benchmark.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import tempfile
import time
from pathlib import Path

from standoff_mj.app import sweep
from standoff_mj.config import scenario as sc

DONE = {"ok", "not_converged"}  # ran to the end; a short run is not judged


def one_sweep(spec, workers: int) -> tuple[float, float]:
    """(wall time [s], sum of the rows' wall_time_s [s]) of one sweep with ``workers``."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "sweep"
        t0 = time.perf_counter()
        sweep.run_sweep(spec, out, workers=workers, backend="local")
        wall = time.perf_counter() - t0
        with open(out / "results.csv", newline="") as f:
            rows = list(csv.DictReader(f))
    n = len(spec.tasks())
    bad = [r for r in rows if r["status"] not in DONE]
    if len(rows) != n or bad:
        raise SystemExit(f"sweep with {workers} worker(s): {len(rows)} of {n} rows, "
                         f"{len(bad)} not run to the end (first: {bad[:1]})")  # fmt: skip
    return wall, sum(float(r["wall_time_s"]) for r in rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--preset", default="paper-2d-moving")
    ap.add_argument("--reps", type=int, default=2)
    a = ap.parse_args(argv)
    base = sc.apply_overrides(sc.load(a.preset), [f"duration={a.duration}"])
    spec = sweep.make_spec(base, [], seeds=f"0:{a.runs}")
    one_sweep(sweep.make_spec(base, [], seeds="0:2"), 2)  # warm the kernels' cache
    print(f"{a.runs} x {a.preset} ({a.duration:g} s each), 1 vs 2 workers, {a.reps} pairs")
    print("pair | T1 [s] | T2 [s] | runs/min 1 / 2 | efficiency T1/(2 T2) | "
          "pool overhead 2 T2 - W2 [s] | run slow-down W2/W1")  # fmt: skip
    effs = []
    for k in range(a.reps):
        t1, w1 = one_sweep(spec, 1)
        t2, w2 = one_sweep(spec, 2)
        eff = t1 / (2.0 * t2)
        effs.append(eff)
        print(f"{k} | {t1:.1f} | {t2:.1f} | {60 * a.runs / t1:.1f} / {60 * a.runs / t2:.1f} | "
              f"{eff:.3f} | {2 * t2 - w2:.1f} ({(2 * t2 - w2) / (2 * t2):.1%}) | "
              f"{w2 / w1:.3f}")  # fmt: skip
    print(f"efficiency: median {statistics.median(effs):.3f} (target >= 0.90)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
