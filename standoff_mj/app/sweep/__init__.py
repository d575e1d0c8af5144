"""Parameter sweeps: every combination of grid values x seeds, one run per task.

A task is ``(grid overrides, seed) -> row``. Rows are appended to ``results.csv`` (fixed
column order, flushed per row) as runs finish, so a killed sweep loses only the runs in
flight; rerunning the same command skips every task whose row has a final status. A run
that raises or diverges becomes a row with that status and its message. Whenever the sweep
stops (finished, Ctrl-C, an error; a killed one when resumed) the CSV is rewritten in task
order, so its rows do not depend on the number of workers or the backend. The sweep
definition is stored in ``sweep.json``; a directory holding a different definition is
refused, unless the new one only adds seeds or values on the same grid axes: then only
the new tasks run (a sweep grows).

Modules: :mod:`.spec` (definition), :mod:`.task` (one run -> one row), :mod:`.store`
(CSV, definition file, lock), :mod:`.backends` (a local process pool, forked where that is
safe, else spawned; or Ray, local or a cluster the package is shipped to: docs/cluster.md),
:mod:`.summary` (statistics, table, plot). This module is the driver, :func:`run_sweep`.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from standoff_mj.app.sweep.backends import BackendOutcome, connect_ray, run_local, run_ray
from standoff_mj.app.sweep.spec import (
    BACKENDS,
    DEFINITION_FILE,
    LOCK_FILE,
    RESULTS_FILE,
    SUMMARY_FILE,
    GridAxis,
    Progress,
    Row,
    SweepError,
    SweepSpec,
    make_spec,
    parse_grid,
    parse_seeds,
    row_key,
)
from standoff_mj.app.sweep.store import (
    check_out,
    create_out,
    lock,
    read_rows,
    write_csv,
    write_definition,
)
from standoff_mj.app.sweep.summary import (
    check_metric,
    format_summary,
    plot_metric,
    summarize,
    write_summary,
)
from standoff_mj.sim.status import exit_code

__all__ = [
    "DEFINITION_FILE",
    "LOCK_FILE",
    "RESULTS_FILE",
    "SUMMARY_FILE",
    "GridAxis",
    "SweepError",
    "SweepReport",
    "SweepSpec",
    "check_metric",
    "format_summary",
    "make_spec",
    "parse_grid",
    "parse_seeds",
    "plot_metric",
    "run_sweep",
    "summarize",
    "write_summary",
]


# ----------------------------------------------------------------------------- driver
@dataclass(frozen=True)
class SweepReport:
    """Outcome of :func:`run_sweep`: task counts and the final rows, sorted by task id.

    ``n_lost``: tasks left without a row (their worker or node died; a rerun runs them),
    ``lost_reason`` why the first was lost; ``rows_per_node``: (Ray node id, rows this
    call) for the Ray backend.
    """

    out_dir: Path
    n_tasks: int
    n_skipped: int
    n_run: int
    n_lost: int
    rows: tuple[Row, ...]
    lost_reason: str = ""
    rows_per_node: tuple[tuple[str, int], ...] = ()

    @property
    def exit_code(self) -> int:
        """The sweep's exit status by sim/status.py: the worst row's (3 if any failed, else
        1 if any did not converge, else 0); a run lost with its worker counts as failed."""
        codes = [exit_code(r["status"]) for r in self.rows]
        if self.n_lost:
            codes.append(exit_code("error"))
        return max(codes, default=0)


def run_sweep(
    spec: SweepSpec,
    out_dir: str | os.PathLike,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: Progress | None = None,
    on_start: Callable[[], None] | None = None,
) -> SweepReport:
    """Run (or resume, or grow) a sweep into ``out_dir``; ``progress(done, total, row)`` per
    new row.

    Every check (workers, backend, ``--out``, the Ray connection, the lock) happens before
    anything is written and before ``on_start()`` (the caller's banner): a refused sweep
    leaves no file behind and announces nothing. Finished rows are found by what they are
    (grid values and seed, :attr:`Task.key`), not by their number, so a sweep grown by
    seeds or grid values reuses them renumbered.
    """
    workers = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepError(f"--workers must be an integer >= 1, got {workers!r}")
    if backend not in BACKENDS:
        raise SweepError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if address and backend != "ray":
        raise SweepError(f"--address {address}: only used with --backend ray")
    out_dir = Path(out_dir)
    columns = spec.columns()
    keys = tuple(a.key for a in spec.grid)
    tasks = spec.tasks()
    stored = check_out(spec, out_dir)
    session = connect_ray(address, workers) if backend == "ray" else None
    try:
        create_out(spec, out_dir)
        with lock(out_dir):
            path = out_dir / RESULTS_FILE
            by_key = {t.key: t for t in tasks}
            rows: dict[int, Row] = {}
            for r in read_rows(path, columns):
                t = by_key.get(row_key(r, keys))
                if t is not None:
                    rows[t.task_id] = {**r, "task_id": str(t.task_id), "point": str(t.point)}
            # Rewrite in task order, without any row cut off by a kill (appends then start
            # on a clean line) and, for a grown sweep, renumbered; then store the grown
            # definition before any new row: rows are matched by key, so a kill between the
            # two writes leaves a folder that the old command or the new one resumes.
            write_csv(path, columns, [rows[i] for i in sorted(rows)])
            if stored is not None and stored != spec.definition():
                write_definition(spec, out_dir)
            todo = [t for t in tasks if t.task_id not in rows]
            n_skipped = len(tasks) - len(todo)
            if on_start is not None:
                on_start()
            try:
                with path.open("a", newline="") as f:
                    writer = csv.DictWriter(
                        f, fieldnames=columns, restval="", extrasaction="ignore"
                    )

                    def emit(row: Row) -> None:
                        writer.writerow(row)
                        f.flush()
                        rows[int(row["task_id"])] = row
                        if progress is not None:
                            progress(len(rows) - n_skipped, len(todo), row)

                    if not todo:
                        outcome = BackendOutcome()
                    elif session is not None:
                        outcome = run_ray(session, todo, emit)
                    else:
                        outcome = run_local(todo, min(workers, len(todo)), emit)
            finally:
                # Rows were appended as they finished (a kill loses only the runs in
                # flight); however the sweep stops (done, Ctrl-C, an error) the file is
                # left in task order.
                final = [rows[i] for i in sorted(rows)]
                write_csv(path, columns, final)
    finally:
        if session is not None:
            session.close()
    full = tuple({c: r.get(c, "") for c in columns} for r in final)
    lost = outcome.lost
    return SweepReport(
        out_dir,
        len(tasks),
        n_skipped,
        len(todo) - lost,
        lost,
        full,
        outcome.lost_reason,
        outcome.rows_per_node,
    )
