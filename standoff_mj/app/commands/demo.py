"""``standoff-mj demo``: the paper presets in 6-DOF on the EKF, with plots and videos."""

from __future__ import annotations

import argparse
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

from standoff_mj.app import guarded
from standoff_mj.app.artifacts import Artifacts
from standoff_mj.app.estimate import HORIZONTAL_FROM_S, estimate_errors
from standoff_mj.app.exitcodes import worst
from standoff_mj.app.inputs import build_scenario, output_flags, warn
from standoff_mj.app.outputs import check_out_dir, write_outputs
from standoff_mj.app.pool import run_pool
from standoff_mj.app.summary import fmt, outputs_text, real_time_factor
from standoff_mj.config.scenario import ScenarioError
from standoff_mj.sim.status import exit_code

DEMO_PRESETS = ("paper-2d-static", "paper-2d-moving", "paper-3d")


def add_parser(sub, common) -> None:
    """The ``demo`` subcommand's arguments."""
    d = sub.add_parser(
        "demo",
        help="the paper presets in 6-DOF with plots and video",
        description=f"Fly {', '.join(DEMO_PRESETS)} in 6-DOF on the EKF estimate and write each "
        "into OUT/<preset>/ (an earlier demo output there is replaced).",
    )
    d.add_argument("--out", default="renders", help="root folder (default renders)")
    d.add_argument(
        "--jobs",
        type=int,
        default=min(3, os.cpu_count() or 1),
        help="presets flown in parallel processes (default: min(3, CPU count))",
    )
    d.add_argument(
        "--overwrite",
        action="store_true",
        help="replace OUT/<preset> even if it holds files that are not an earlier output",
    )
    common.artifacts(d, default_help="on")
    common.sets(d)
    d.set_defaults(func=main, video=True, plots=True)


@dataclass(frozen=True)
class DemoRow:
    """One demo run's outcome for the table."""

    preset: str
    status: str
    exit_code: int
    settling_time: float
    standoff_rms: float
    height_rms: float
    ekf_hpos_rmse: float
    simulated_s: float
    wall_time: float  # the run's [s] (summary.py's definition: model and kernels included)
    outputs_s: float  # writing its files, plots and video [s]
    out_dir: str
    files: tuple[str, ...]
    notes: tuple[str, ...]


@dataclass(frozen=True)
class DemoJob:
    """What a worker needs to fly one preset (picklable)."""

    preset: str
    out_root: str
    overrides: tuple[str, ...]
    overwrite: bool = False
    progress: bool = False


def demo_one(job: DemoJob) -> DemoRow:
    """Run one demo preset (6-DOF on the EKF estimate) and write its outputs."""
    s = build_scenario(job.preset, list(job.overrides), model="6dof")
    result = guarded.run_guarded(s)
    arts = Artifacts(s, paper=job.preset, progress=job.progress)
    out = Path(job.out_root) / job.preset
    t0 = time.perf_counter()
    paths = write_outputs(result, out, arts, job.overwrite)
    m = result.metrics
    nan = math.nan
    log = result.log
    return DemoRow(
        job.preset,
        str(getattr(result.status, "value", result.status)),
        arts.exit_code(result.exit_code),
        m.settling_time if m else nan,
        m.standoff_rms if m else nan,
        m.height_rms if m else nan,
        estimate_errors(log).horizontal_rmse,
        float(log.t[-1]) if len(log) else 0.0,
        result.wall_time,
        time.perf_counter() - t0,
        str(out),
        tuple(str(Path(p).relative_to(out)) for p in paths.values()),
        tuple(arts.problems),
    )


def demo_table(rows: list[DemoRow]) -> str:
    """The aligned results table (EKF column: the README's definition; RTF and wall: the
    run's, as in ``run``'s summary; outputs: writing plots and video, apart)."""
    head = [
        "preset",
        "status",
        "settle [s]",
        "|d-R| rms [m]",
        "|h-H| rms [m]",
        f"EKF horiz. rmse t>={HORIZONTAL_FROM_S:g}s [m]",
        "RTF",
        "wall [s]",
        "outputs [s]",
    ]
    body = [
        [
            r.preset,
            r.status,
            fmt(r.settling_time, "", 4),
            fmt(r.standoff_rms, "", 3),
            fmt(r.height_rms, "", 3),
            fmt(r.ekf_hpos_rmse, "", 3),
            fmt(real_time_factor(r.simulated_s, r.wall_time), "", 3),
            f"{r.wall_time:.1f}",
            f"{r.outputs_s:.0f}",
        ]
        for r in rows
    ]
    table = [head, *body]
    widths = [max(len(r[i]) for r in table) for i in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in table)


def main(args: argparse.Namespace) -> int:
    """Check every preset and output folder, fly them, print the table; worst exit code."""
    if args.jobs < 1:
        raise ScenarioError(f"--jobs must be >= 1, got {args.jobs}")
    overrides = list(args.set or [])
    overrides += ['estimation.source="ekf"', *output_flags(args.video, args.plots)]
    root = Path(args.out)
    for p in DEMO_PRESETS:  # bad --set values and unusable folders fail here, before any run
        s = build_scenario(p, overrides, model="6dof")
        check_out_dir(root / p, args.overwrite)
        warn(s)
    jobs = min(args.jobs, len(DEMO_PRESETS))
    print(f"demo: {', '.join(DEMO_PRESETS)} (6-DOF, EKF, default seed), {jobs} process(es)")
    t0 = time.perf_counter()
    rows: dict[str, DemoRow] = {}

    def report(r: DemoRow) -> None:
        rows[r.preset] = r
        out = outputs_text(Path(r.out_dir), r.files)
        print(f"  {r.preset}: {r.status}, run {r.wall_time:.1f} s + outputs {r.outputs_s:.0f} s "
              f"wall -> {out}")  # fmt: skip
        for n in r.notes:
            print(f"    warning: {n}")

    todo = [DemoJob(p, args.out, tuple(overrides), args.overwrite) for p in DEMO_PRESETS]
    lost = run_pool(demo_one, todo, jobs, report)
    ordered = [rows[p] for p in DEMO_PRESETS if p in rows]
    print()
    print(demo_table(ordered))
    print(f"\nall outputs under {args.out}/ ({time.perf_counter() - t0:.0f} s)")
    codes = [r.exit_code for r in ordered] + [exit_code("error")] * lost
    return worst(codes)
