"""Sweep definition: grid axes x seeds -> tasks (validated against the base scenario)."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from dataclasses import dataclass

from standoff_mj.config.scenario import (
    Scenario,
    ScenarioError,
    apply_overrides,
    may_be_unset,
    to_dict,
    to_toml,
)
from standoff_mj.sim.metrics import Metrics

RESULTS_FILE = "results.csv"
SUMMARY_FILE = "summary.csv"
DEFINITION_FILE = "sweep.json"
LOCK_FILE = ".sweep.lock"
DEFINITION_VERSION = 2  # 2: exit_code and ekf_hpos_rmse columns
METRIC_COLUMNS = tuple(f.name for f in dataclasses.fields(Metrics)) + (
    "ekf_hpos_rmse",  # horizontal position, t >= 20 s (the README's definition)
    "ekf_pos_rmse",  # 3-D position, whole run
    "ekf_vel_rmse",
)
# With [[faults]]: fault 0's score on the first vehicle it hits (standoff_mj.faults.score).
FAULT_COLUMNS = ("fault_detect_s", "fault_recover_s", "fault_worst_m", "fault_survived")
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

    @property
    def key(self) -> tuple[str, ...]:
        """What the task is, independent of its numbering: grid values, then seed."""
        return (*(v for _, v in self.params), str(self.seed))


def row_key(row: Row, keys: tuple[str, ...]) -> tuple[str, ...]:
    """A ``results.csv`` row's :attr:`Task.key` (``keys``: the grid keys, in axis order)."""
    return (*(row[k] for k in keys), row["seed"])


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

    def scenarios(self) -> list[Scenario]:
        """The scenario of every grid point (base seed), in point order.

        Raises :class:`SweepError` naming the first point that does not build (a value of
        the wrong type, out of range, or one that conflicts with another key).
        """
        out = []
        for p, params in enumerate(self.points()):
            try:
                out.append(apply_overrides(self.base, [f"{k}={v}" for k, v in params]))
            except ScenarioError as exc:
                msg = " ".join(str(exc).split())
                raise SweepError(f"--grid point {p} ({_point_label(params)}): {msg}") from None
        return out

    def columns(self) -> tuple[str, ...]:
        """``results.csv`` columns, in order."""
        keys = tuple(a.key for a in self.grid)
        head = ("task_id", "point", *keys, "seed", "status", "exit_code", "reason")
        faults = FAULT_COLUMNS if self.base.faults else ()
        return (*head, "wall_time_s", *METRIC_COLUMNS, *faults)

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
    if may_be_unset(key):
        return  # a key a scenario may leave out; each grid point's scenario judges it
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
    spec = SweepSpec(base, axes, parse_seeds(seeds) if seeds is not None else (base.seed,))
    spec.scenarios()  # every grid point must build before the first run
    return spec


def _point_label(params: tuple[tuple[str, str], ...]) -> str:
    return ", ".join(f"{k}={v}" for k, v in params) or "(base)"
