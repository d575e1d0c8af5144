"""``standoff-mj sweep``: a grid of parameters x seeds, resumable, with a summary and a plot."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from standoff_mj.app import sweep as sw
from standoff_mj.app.feasibility import scenario_warnings
from standoff_mj.app.inputs import PROG, build_scenario
from standoff_mj.app.progress import count_bar, want_progress
from standoff_mj.sim.status import FAILED_STATUSES, interrupted_exit_code


def add_parser(sub, common) -> None:
    """The ``sweep`` subcommand's arguments."""
    p = sub.add_parser(
        "sweep",
        help="run a grid of parameters x seeds (resumable)",
        description="Run every combination of --grid values for every seed; one row per run "
        "in OUT/results.csv (rerun the same command to resume; with more seeds or more values "
        "on the same --grid keys, to run only the new rows). Every grid point is checked "
        "before the first run. Exit code: the worst row's (docs/cli.md).",
    )
    p.add_argument("scenario", metavar="SCENARIO|FILE", help="preset name or TOML file")
    p.add_argument("--seeds", help="START:STOP (STOP excluded), N, or a comma list")
    p.add_argument(
        "--grid", action="append", metavar="KEY.PATH=V1,V2,...", help="a swept key, repeatable"
    )
    common.sets(p)
    p.add_argument("--model", choices=("kinematic", "6dof"), help="override the scenario's model")
    p.add_argument("--workers", type=int, help="parallel runs (default: CPU count)")
    p.add_argument("--backend", choices=("local", "ray"), default="local", help="default local")
    p.add_argument(
        "--address",
        help="Ray cluster to join, HOST:PORT of its head (--backend ray; 'auto': the one "
        "started on this machine with `ray start --head`); the package is shipped to its "
        "nodes (docs/cluster.md). Without it a local Ray is started for the sweep",
    )
    p.add_argument("--out", required=True, help="sweep folder (rerun to resume or grow)")
    p.add_argument("--metric", default="standoff_rms", help="metric to summarise")
    p.add_argument("--vs", help="swept parameter for the plot (default: first grid key)")
    common.progress(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Check everything, run the missing rows, summarise; exit code of the worst row."""
    base = build_scenario(args.scenario, args.set, model=args.model)
    spec = sw.make_spec(base, args.grid or [], args.seeds)  # builds every grid point
    sw.check_metric(args.metric)
    keys = [a.key for a in spec.grid]
    vs = args.vs or (keys[0] if keys else "seed")
    if vs != "seed" and vs not in keys:
        raise sw.SweepError(
            f"--vs {vs!r}: not a swept parameter (choose from {', '.join(keys + ['seed'])})"
        )
    if args.workers is not None and args.workers < 1:
        raise sw.SweepError(f"--workers must be >= 1, got {args.workers}")
    for p, (params, s) in enumerate(zip(spec.points(), spec.scenarios(), strict=True)):
        where = ", ".join(f"{k}={v}" for k, v in params)
        for w in scenario_warnings(s):
            print(f"{PROG}: warning: grid point {p}{f' ({where})' if where else ''}: {w}",
                  file=sys.stderr)  # fmt: skip
    out = Path(args.out)
    n_points = len(spec.points())

    def banner() -> None:  # only once --out, the lock and Ray have all been accepted
        print(
            f"sweep {base.name}: {n_points} grid point(s) x {len(spec.seeds)} seed(s) = "
            f"{n_points * len(spec.seeds)} runs ({args.backend}) -> {out}/"
        )

    show = want_progress(args.progress)
    bars: list = []

    def progress(done: int, total: int, row: dict) -> None:
        if not bars:
            bars.append(count_bar(total, "run", show))
        bars[0].update(1)

    try:
        report = sw.run_sweep(
            spec, out, args.workers, args.backend, args.address, progress, on_start=banner
        )
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM/SIGHUP through app/entry.py
        print(f"interrupted: finished rows are in {out / sw.RESULTS_FILE}; rerun to resume")
        return interrupted_exit_code(exc)
    finally:
        for b in bars:
            b.close()
    print(f"{report.n_run} run(s) now, {report.n_skipped} already in {out / sw.RESULTS_FILE}")
    if report.rows_per_node:
        nodes = ", ".join(f"{node[:8]} {n}" for node, n in report.rows_per_node)
        print(f"ray: rows per node: {nodes} ({len(report.rows_per_node)} node(s))")
    counts: dict[str, int] = {}
    for r in report.rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    print("status: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    summary = sw.summarize(spec, report.rows, args.metric)
    sw.write_summary(spec, summary, out / sw.SUMMARY_FILE)
    print(sw.format_summary(spec, summary))
    png = sw.plot_metric(spec, report.rows, args.metric, vs, out / f"{args.metric}_vs_{vs}.png")
    print(f"wrote {out / sw.RESULTS_FILE}, {out / sw.SUMMARY_FILE}, {png}")
    failed = [r for r in report.rows if r["status"] in FAILED_STATUSES]
    for r in failed[:3]:
        print(f"  failed: task {r['task_id']} (seed {r['seed']}): {r['status']}: {r['reason']}")
    if len(failed) > 3:
        print(f"  ... and {len(failed) - 3} more failed row(s) in {out / sw.RESULTS_FILE}")
    if report.n_lost:
        print(
            f"{report.n_lost} run(s) lost ({report.lost_reason or 'a worker died'}); "
            "rerun the command to finish them"
        )
    code = report.exit_code
    print(f"exit {code}")
    return code
