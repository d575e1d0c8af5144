"""Sweep files: the results CSV (append, resume), the stored definition, the lock."""

from __future__ import annotations

import csv
import json
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from standoff_mj.app.sweep.spec import (
    DEFINITION_FILE,
    LOCK_FILE,
    Row,
    SweepError,
    SweepSpec,
)
from standoff_mj.atomic import probe_writable, replacing, write_text
from standoff_mj.sim.status import FINAL_STATUSES


# ----------------------------------------------------------------------------- files
def read_rows(path: Path, columns: tuple[str, ...]) -> list[Row]:
    """Final rows of a ``results.csv``, in file order (rows cut off by a kill are dropped)."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return []
        if tuple(header) != columns:
            raise SweepError(f"{path}: columns differ from this sweep's; use another --out")
        rows = []
        for cells in reader:
            if len(cells) != len(columns):
                continue
            row = dict(zip(columns, cells, strict=True))
            if row["status"] in FINAL_STATUSES and row["seed"].isdigit():
                rows.append(row)
    return rows


def write_csv(path: Path, columns: tuple[str, ...], rows: list[Row]) -> None:
    """Write ``results.csv`` whole (header + rows), atomically."""
    with replacing(path) as tmp, tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def grows(old: object, new: dict) -> bool:
    """True if definition ``new`` is ``old`` with more seeds and/or more values on its grid
    axes (same scenario, same keys in the same order): every old task is one of the new."""
    if not isinstance(old, dict) or old.keys() != new.keys():
        return False
    if any(old[k] != new[k] for k in new if k not in ("grid", "seeds")):
        return False
    try:
        if [k for k, _ in old["grid"]] != [k for k, _ in new["grid"]]:
            return False
        values = zip(old["grid"], new["grid"], strict=True)
        return set(old["seeds"]) <= set(new["seeds"]) and all(
            set(o) <= set(n) for (_, o), (_, n) in values
        )
    except (TypeError, ValueError):  # a hand-edited sweep.json: not a sweep to grow
        return False


def check_out(spec: SweepSpec, out_dir: Path) -> dict | None:
    """Check ``--out`` for this sweep without writing; return the definition it holds
    (``None``: a new or empty folder). Equal to this sweep's: a resume; else it
    :func:`grows` into this one (only the new tasks run).

    Refused (:class:`SweepError`): a file, a folder holding a different sweep or foreign
    files, a place that cannot be written.
    """
    flag = f"--out {str(out_dir)!r}"
    if out_dir.exists() and not out_dir.is_dir():
        raise SweepError(f"{flag}: exists and is not a directory")
    path = out_dir / DEFINITION_FILE
    new = spec.definition()
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise SweepError(f"{path}: unreadable sweep definition ({exc})") from None
        if old != new and not grows(old, new):
            keys = sorted(k for k in new if not isinstance(old, dict) or old.get(k) != new[k])
            raise SweepError(
                f"{flag} holds a different sweep (differs in: "
                f"{', '.join(keys)}); use another --out or delete it"
            )
    elif out_dir.exists() and any(p.name != LOCK_FILE for p in out_dir.iterdir()):
        raise SweepError(f"{flag}: exists, is not empty and holds no {DEFINITION_FILE}")
    else:
        old = None
    try:
        probe_writable(out_dir)
    except OSError as exc:
        raise SweepError(f"{flag}: cannot write there ({exc.strerror or exc})") from None
    return old


def create_out(spec: SweepSpec, out_dir: Path) -> None:
    """Make ``--out`` and store the definition (after :func:`check_out` passed)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if not (out_dir / DEFINITION_FILE).is_file():
        write_definition(spec, out_dir)


def write_definition(spec: SweepSpec, out_dir: Path) -> None:
    """Store (or replace, for a sweep that grew) ``sweep.json``, atomically."""
    write_text(out_dir / DEFINITION_FILE, json.dumps(spec.definition(), indent=2) + "\n")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextmanager
def lock(out_dir: Path) -> Iterator[None]:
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
