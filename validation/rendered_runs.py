"""What the rendered-detector validations share (validation/vision.py, validation/audit_cases.py):
their comma-separated choices and seeds, a pool of EGL workers, the summary and the JSON.

Imported by the scripts from their own directory (``python validation/<script>.py`` puts it
first on ``sys.path``).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
from collections.abc import Callable, Sequence


def choices(ap: argparse.ArgumentParser, flag: str, value: str, allowed: Sequence[str]) -> list:
    """The comma-separated names of ``value``, each one of ``allowed`` (else exit 2 naming
    it)."""
    names = [x.strip() for x in value.split(",") if x.strip()]
    for x in names:
        if x not in allowed:
            ap.error(f"{flag}: unknown {x!r} (one of: {', '.join(allowed)})")
    return names


def seeds(ap: argparse.ArgumentParser, value: str, workers: int) -> list[int]:
    """The comma-separated seeds of ``value`` (exit 2 on a bad one, or on workers < 1)."""
    if workers < 1:
        ap.error(f"--workers must be >= 1, got {workers!r}")
    try:
        return [int(x) for x in value.split(",")]
    except ValueError:
        ap.error(f"--seeds: comma-separated integers, got {value!r}")


def fly(one: Callable, jobs: list, workers: int, line: Callable[[dict], str]) -> list[dict]:
    """``one(job)`` for every job, in this process (1 worker) or a pool, printing ``line``
    of each result as it comes, in job order."""
    rows = []
    if workers == 1:
        for j in jobs:
            rows.append(one(j))
            print(line(rows[-1]), flush=True)
        return rows
    # spawn: each worker makes its own EGL context (none is inherited through fork)
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        for o in pool.imap(one, jobs):
            rows.append(o)
            print(line(o), flush=True)
    return rows


def finish(rows: list[dict], json_path: str | None) -> int:
    """Write ``rows`` to ``json_path`` (if given), print the count passed; 0 if all passed,
    else 1."""
    if json_path:
        with open(json_path, "w") as f:
            json.dump(rows, f, indent=1, default=float)
    n_ok = sum(o["ok"] for o in rows)
    print(f"{n_ok}/{len(rows)} runs passed")
    return 0 if n_ok == len(rows) else 1
