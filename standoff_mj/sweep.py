"""Parameter sweeps: every combination of grid values x seeds, one run per task.

A task is ``(grid overrides, seed) -> row``. Rows are appended to ``results.csv`` (fixed
column order, flushed per row) as runs finish, so a killed sweep loses only the runs in
flight; rerunning the same command skips every task whose row has a final status. A run
that raises or diverges becomes a row with that status and its message. The finished CSV
is sorted by task id, so its rows do not depend on the number of workers or the backend.
The sweep definition is stored in ``sweep.json``; resuming into a directory holding a
different definition is refused.

Backends: ``local`` (a process pool, "spawn" context: MuJoCo and threads do not survive
``fork`` safely) or ``ray`` (an existing cluster via ``address``, else a local instance).
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import os
import socket
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path

import numpy as np

from standoff_mj.metrics import Metrics
from standoff_mj.scenario import (
    Scenario,
    apply_overrides,
    parse_toml,
    to_dict,
    to_toml,
)

RESULTS_FILE = "results.csv"
SUMMARY_FILE = "summary.csv"
DEFINITION_FILE = "sweep.json"
LOCK_FILE = ".sweep.lock"
DEFINITION_VERSION = 1
FINAL_STATUSES = ("ok", "not_converged", "crashed", "diverged", "error")
FAILED_STATUSES = ("crashed", "diverged", "error")
METRIC_COLUMNS = tuple(f.name for f in dataclasses.fields(Metrics)) + (
    "ekf_pos_rmse",
    "ekf_vel_rmse",
)
SUMMARY_METRICS = METRIC_COLUMNS + ("wall_time_s",)
BACKENDS = ("local", "ray")

Row = dict[str, str]
Progress = Callable[[int, int, Row], None]


class SweepError(ValueError):
    """A sweep definition or its output directory is unusable (message names the value)."""


# ----------------------------------------------------------------------------- definition
@dataclass(frozen=True)
class GridAxis:
    """One swept key path and its values, as TOML value strings (``"5"``, ``"[0, 5, 0]"``)."""

    key: str
    values: tuple[str, ...]


@dataclass(frozen=True)
class Task:
    """One run: grid point ``point`` (its ``params``) with ``seed``; ``task_id`` orders rows."""

    task_id: int
    point: int
    params: tuple[tuple[str, str], ...]
    seed: int
    base_toml: str


@dataclass(frozen=True)
class SweepSpec:
    """A base scenario, the grid axes (all combinations are run) and the seeds."""

    base: Scenario
    grid: tuple[GridAxis, ...]
    seeds: tuple[int, ...]

    def points(self) -> list[tuple[tuple[str, str], ...]]:
        """Grid points in task order (the last axis varies fastest)."""
        combos = itertools.product(*(a.values for a in self.grid))
        return [tuple(zip((a.key for a in self.grid), c, strict=True)) for c in combos]

    def tasks(self) -> list[Task]:
        """Every (grid point, seed) as a task; ids follow point-major, seed-minor order."""
        base = to_toml(self.base)
        out = []
        for p, params in enumerate(self.points()):
            for seed in self.seeds:
                out.append(Task(len(out), p, params, seed, base))
        return out

    def columns(self) -> tuple[str, ...]:
        """``results.csv`` columns, in order."""
        keys = tuple(a.key for a in self.grid)
        return ("task_id", "point", *keys, "seed", "status", "reason", "wall_time_s") + (
            METRIC_COLUMNS
        )

    def definition(self) -> dict:
        """What ``sweep.json`` stores: everything that determines the rows."""
        return {
            "version": DEFINITION_VERSION,
            "scenario": to_toml(self.base),
            "grid": [[a.key, list(a.values)] for a in self.grid],
            "seeds": list(self.seeds),
        }


def parse_seeds(text: str) -> tuple[int, ...]:
    """Seeds from ``"0:100"`` (0..99), ``"7"`` or a comma list of either (``"0:4,10"``)."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if ":" in part:
                lo, hi = (int(x) for x in part.split(":"))
                if hi <= lo:
                    raise ValueError
                seeds.extend(range(lo, hi))
            else:
                seeds.append(int(part))
        except ValueError:
            raise SweepError(
                f"--seeds {text!r}: expected START:STOP (STOP > START), N or a comma list of those"
            ) from None
    if any(s < 0 for s in seeds):
        raise SweepError(f"--seeds {text!r}: seeds must be >= 0")
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"--seeds {text!r}: a seed is repeated")
    return tuple(seeds)


def _split_top_level(text: str) -> list[str]:
    """Split on commas outside brackets/quotes, so ``[0, 5, 0],[1, 0, 0]`` is two values."""
    parts, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur).strip())
    return parts


def parse_grid(text: str) -> GridAxis:
    """A ``key.path=v1,v2,...`` grid axis."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not p for p in key.split(".")):
        raise SweepError(f"--grid {text!r}: expected key.path=v1,v2,...")
    values = tuple(_split_top_level(raw))
    if any(not v for v in values):
        raise SweepError(f"--grid {text!r}: empty value in the list")
    if len(set(values)) != len(values):
        raise SweepError(f"--grid {text!r}: a value is repeated")
    return GridAxis(key, values)


def _check_key(base: Scenario, key: str) -> None:
    node = to_dict(base)
    parts = key.split(".")
    for i, part in enumerate(parts):
        if not isinstance(node, dict) or part not in node:
            allowed = ", ".join(node) if isinstance(node, dict) else "none"
            bad = ".".join(parts[: i + 1])
            raise SweepError(f"--grid {key}: unknown key {bad!r} (allowed here: {allowed})")
        node = node[part]
    if isinstance(node, dict):
        raise SweepError(f"--grid {key}: is a section, not a value")


def make_spec(base: Scenario, grid: list[str], seeds: str | None = None) -> SweepSpec:
    """Parse and check ``--grid`` strings and ``--seeds`` (default: the base's seed)."""
    axes = tuple(parse_grid(g) for g in grid)
    keys = [a.key for a in axes]
    for a in axes:
        if a.key in ("seed", "name", "description"):
            raise SweepError(f"--grid {a.key}: not sweepable here (use --seeds for seeds)")
        _check_key(base, a.key)
    if len(set(keys)) != len(keys):
        raise SweepError(f"--grid: key swept twice ({', '.join(keys)})")
    return SweepSpec(base, axes, parse_seeds(seeds) if seeds is not None else (base.seed,))


# ----------------------------------------------------------------------------- one task
def _cell(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def _one_line(text: str) -> str:
    return " ".join(text.split())


def run_task(task: Task) -> Row:
    """Run one task and return its row (all values as CSV strings); never raises."""
    # Imported here: worker processes only pay for what a run needs.
    from standoff_mj.outputs import estimate_errors, run_guarded

    t0 = time.perf_counter()
    row: Row = {"task_id": str(task.task_id), "point": str(task.point), "seed": str(task.seed)}
    row.update({k: v for k, v in task.params})
    try:
        overrides = [f"{k}={v}" for k, v in task.params] + [f"seed={task.seed}"]
        s = apply_overrides(parse_toml(task.base_toml, "sweep base"), overrides)
        result = run_guarded(s)
        row["status"], row["reason"] = result.status, _one_line(result.reason)
        if result.metrics is not None:
            row.update({k: _cell(v) for k, v in dataclasses.asdict(result.metrics).items()})
        est = estimate_errors(result.log)
        row["ekf_pos_rmse"], row["ekf_vel_rmse"] = (
            _cell(est.position_rmse),
            _cell(est.velocity_rmse),
        )
    except Exception as exc:  # a sweep records failures as rows; it never loses them
        row["status"] = "error"
        row["reason"] = _one_line(f"{type(exc).__name__}: {exc}")
    row["wall_time_s"] = _cell(time.perf_counter() - t0)
    return row


# ----------------------------------------------------------------------------- files
def read_rows(path: Path, columns: tuple[str, ...]) -> dict[int, Row]:
    """Final rows of a ``results.csv`` by task id (rows cut off by a kill are dropped)."""
    if not path.is_file():
        return {}
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return {}
        if tuple(header) != columns:
            raise SweepError(f"{path}: columns differ from this sweep's; use another --out")
        rows = {}
        for cells in reader:
            if len(cells) != len(columns):
                continue
            row = dict(zip(columns, cells, strict=True))
            if row["status"] in FINAL_STATUSES and row["task_id"].isdigit():
                rows[int(row["task_id"])] = row
    return rows


def _write_csv(path: Path, columns: tuple[str, ...], rows: list[Row]) -> None:
    tmp = path.with_name(path.name + ".part")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


def _check_definition(spec: SweepSpec, out_dir: Path) -> None:
    path = out_dir / DEFINITION_FILE
    new = spec.definition()
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise SweepError(f"{path}: unreadable sweep definition ({exc})") from None
        if old != new:
            keys = sorted(k for k in new if old.get(k) != new[k])
            raise SweepError(
                f"--out {str(out_dir)!r} holds a different sweep (differs in: "
                f"{', '.join(keys)}); use another --out or delete it"
            )
        return
    if out_dir.exists() and any(p.name != LOCK_FILE for p in out_dir.iterdir()):
        raise SweepError(
            f"--out {str(out_dir)!r}: exists, is not empty and holds no {DEFINITION_FILE}"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(new, indent=2) + "\n")
    os.replace(tmp, path)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextmanager
def _lock(out_dir: Path) -> Iterator[None]:
    """Refuse a second sweep writing the same directory; a killed sweep's lock is stale."""
    path = out_dir / LOCK_FILE
    me = f"{socket.gethostname()} {os.getpid()}"
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            host, _, pid = path.read_text().partition(" ")
            if host == socket.gethostname() and pid.isdigit() and not _pid_alive(int(pid)):
                path.unlink(missing_ok=True)
                continue
            raise SweepError(
                f"--out {str(out_dir)!r} is in use by another sweep ({host} pid {pid})"
            ) from None
        os.write(fd, me.encode())
        os.close(fd)
        break
    else:  # pragma: no cover - another process raced us twice
        raise SweepError(f"--out {str(out_dir)!r}: could not take the sweep lock")
    try:
        yield
    finally:
        path.unlink(missing_ok=True)


# ----------------------------------------------------------------------------- backends
def _pool_context():
    """``fork`` where it is safe (POSIX, no other Python thread running), else ``spawn``.

    A forked worker starts at once with standoff_mj, MuJoCo and filterpy already
    imported; a spawned one spends ~1 s importing them (scipy, through filterpy),
    which on a 2-core machine is a visible share of a sweep of short runs. No GL
    context or thread exists in a sweep's parent, so forking it is safe.
    """
    if "fork" in get_all_start_methods() and threading.active_count() == 1:
        return get_context("fork")
    return get_context("spawn")


def _run_local(tasks: list[Task], workers: int, emit: Callable[[Row], None]) -> int:
    """Run tasks in this process (1 worker) or a spawn process pool; return tasks lost."""
    if workers == 1:
        for t in tasks:
            emit(run_task(t))
        return 0
    lost = 0
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=_pool_context())
    try:
        pending = {pool.submit(run_task, t) for t in tasks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    emit(fut.result())
                except BrokenProcessPool:
                    # A worker died (e.g. killed): the task stays un-run, so a rerun retries it.
                    lost += 1
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return lost


def _import_ray():
    try:
        import ray
    except ImportError:
        raise SweepError(
            "--backend ray: the 'ray' package is not installed (pip install 'standoff_mj[ray]')"
        ) from None
    return ray


def _run_ray(
    tasks: list[Task], workers: int, address: str | None, emit: Callable[[Row], None]
) -> int:
    """Run tasks as Ray tasks, writing rows as ``ray.wait`` returns them; return tasks lost."""
    ray = _import_ray()
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
        refs = {remote.remote(t): t for t in tasks}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    emit(ray.get(ref))
                except Exception as exc:  # the worker process died or Ray failed the task
                    t = refs[ref]
                    emit(
                        {
                            "task_id": str(t.task_id),
                            "point": str(t.point),
                            "seed": str(t.seed),
                            **dict(t.params),
                            "status": "error",
                            "reason": _one_line(f"ray: {type(exc).__name__}: {exc}")[:500],
                        }
                    )
    finally:
        if started:
            ray.shutdown()
    return 0


# ----------------------------------------------------------------------------- driver
@dataclass(frozen=True)
class SweepReport:
    """Outcome of :func:`run_sweep`: task counts and the final rows, sorted by task id."""

    out_dir: Path
    n_tasks: int
    n_skipped: int
    n_run: int
    n_lost: int
    rows: tuple[Row, ...]


def run_sweep(
    spec: SweepSpec,
    out_dir: str | os.PathLike,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: Progress | None = None,
) -> SweepReport:
    """Run (or resume) a sweep into ``out_dir``; ``progress(done, total, row)`` per new row."""
    workers = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepError(f"--workers must be an integer >= 1, got {workers!r}")
    if backend not in BACKENDS:
        raise SweepError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "ray":
        _import_ray()  # fail before creating anything
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise SweepError(f"--out {str(out_dir)!r}: exists and is not a directory")
    columns = spec.columns()
    tasks = spec.tasks()
    _check_definition(spec, out_dir)
    with _lock(out_dir):
        path = out_dir / RESULTS_FILE
        rows = read_rows(path, columns)
        rows = {i: r for i, r in rows.items() if i < len(tasks)}
        # Rewrite without any row cut off by a kill, so appends start on a clean line.
        _write_csv(path, columns, [rows[i] for i in sorted(rows)])
        todo = [t for t in tasks if t.task_id not in rows]
        n_skipped = len(tasks) - len(todo)
        with path.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns, restval="", extrasaction="ignore")

            def emit(row: Row) -> None:
                writer.writerow(row)
                f.flush()
                rows[int(row["task_id"])] = row
                if progress is not None:
                    progress(len(rows) - n_skipped, len(todo), row)

            if todo:
                n = min(workers, len(todo))
                if backend == "ray":
                    lost = _run_ray(todo, n, address, emit)
                else:
                    lost = _run_local(todo, n, emit)
            else:
                lost = 0
        final = [rows[i] for i in sorted(rows)]
        _write_csv(path, columns, final)
    full = tuple({c: r.get(c, "") for c in columns} for r in final)
    return SweepReport(out_dir, len(tasks), n_skipped, len(todo) - lost, lost, full)


# ----------------------------------------------------------------------------- summary
@dataclass(frozen=True)
class SummaryRow:
    """One grid point: runs, converged, failed, and mean/std [metric units] of the metric
    over runs where it is finite (std NaN with fewer than two)."""

    point: int
    params: tuple[tuple[str, str], ...]
    n: int
    n_converged: int
    n_failed: int
    metric: str
    mean: float
    std: float

    @property
    def converged_fraction(self) -> float:
        """Converged runs / runs."""
        return self.n_converged / self.n if self.n else math.nan


def _float(cell: str) -> float:
    try:
        return float(cell)
    except ValueError:
        return math.nan


def check_metric(metric: str) -> None:
    """Raise :class:`SweepError` unless ``metric`` is a results column with numbers."""
    if metric not in SUMMARY_METRICS:
        raise SweepError(f"--metric {metric!r}: unknown (choose from {', '.join(SUMMARY_METRICS)})")


def summarize(spec: SweepSpec, rows: tuple[Row, ...], metric: str) -> list[SummaryRow]:
    """Per grid point statistics of ``metric`` over the rows of a finished sweep."""
    check_metric(metric)
    out = []
    for p, params in enumerate(spec.points()):
        sel = [r for r in rows if r["point"] == str(p)]
        vals = np.array([_float(r[metric]) for r in sel], dtype=float)
        vals = vals[np.isfinite(vals)]
        mean = float(vals.mean()) if vals.size else math.nan
        std = float(vals.std(ddof=1)) if vals.size >= 2 else math.nan
        out.append(
            SummaryRow(
                p,
                params,
                len(sel),
                sum(r["converged"] == "true" for r in sel),
                sum(r["status"] in FAILED_STATUSES for r in sel),
                metric,
                mean,
                std,
            )
        )
    return out


def _summary_table(spec: SweepSpec, summary: list[SummaryRow]) -> list[list[str]]:
    metric = summary[0].metric if summary else "metric"
    head = ["point", *(a.key for a in spec.grid), "n", "converged", "failed"]
    head += [f"{metric}_mean", f"{metric}_std"]
    body = []
    for s in summary:
        conv = f"{s.converged_fraction:.2f}" if s.n else ""
        body.append(
            [str(s.point), *(v for _, v in s.params), str(s.n), conv, str(s.n_failed)]
            + [_cell(s.mean), _cell(s.std)]
        )
    return [head, *body]


def write_summary(spec: SweepSpec, summary: list[SummaryRow], path: Path) -> Path:
    """``summary.csv``: one row per grid point."""
    table = _summary_table(spec, summary)
    tmp = path.with_name(path.name + ".part")
    with tmp.open("w", newline="") as f:
        csv.writer(f).writerows(table)
    os.replace(tmp, path)
    return path


def format_summary(spec: SweepSpec, summary: list[SummaryRow]) -> str:
    """The summary as an aligned text table."""
    table = _summary_table(spec, summary)
    for row in table[1:]:
        row[-2:] = [f"{_float(c):.4g}" if c else "-" for c in row[-2:]]
    widths = [max(len(r[i]) for r in table) for i in range(len(table[0]))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in table)


def plot_metric(spec: SweepSpec, rows: tuple[Row, ...], metric: str, vs: str, path: Path) -> Path:
    """PNG of ``metric`` against the swept parameter ``vs`` (a grid key or ``seed``):
    every run as a dot, mean +/- std per value, one line per combination of the other keys."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    check_metric(metric)
    keys = [a.key for a in spec.grid]
    if vs != "seed" and vs not in keys:
        raise SweepError(
            f"--vs {vs!r}: not a swept parameter (choose from {', '.join(keys + ['seed'])})"
        )
    xs_raw = (
        [str(s) for s in spec.seeds] if vs == "seed" else list(spec.grid[keys.index(vs)].values)
    )
    numeric = all(math.isfinite(_float(x)) for x in xs_raw)
    xpos = {x: (_float(x) if numeric else float(i)) for i, x in enumerate(xs_raw)}
    others = [k for k in keys if k != vs]
    groups: dict[tuple[str, ...], list[Row]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in others), []).append(r)
    fig = Figure(figsize=(6.4, 4.2), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for g, members in groups.items():
        label = ", ".join(f"{k}={v}" for k, v in zip(others, g, strict=True)) or None
        x = np.array([xpos[r[vs]] for r in members])
        y = np.array([_float(r[metric]) for r in members])
        (dots,) = ax.plot(x, y, "o", alpha=0.35, ms=4)
        means, stds, xu = [], [], sorted(set(x.tolist()))
        for xv in xu:
            yv = y[(x == xv) & np.isfinite(y)]
            means.append(yv.mean() if yv.size else np.nan)
            stds.append(yv.std(ddof=1) if yv.size >= 2 else 0.0)
        ax.errorbar(xu, means, yerr=stds, color=dots.get_color(), capsize=3, label=label)
    if not numeric:
        ax.set_xticks(list(xpos.values()), list(xpos))
    ax.set_xlabel(vs)
    ax.set_ylabel(metric)
    ax.set_title(f"{spec.base.name}: {metric} vs {vs}")
    ax.grid(True, alpha=0.3)
    if len(groups) > 1:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    return path
