"""Issue 13: the presets before and after the airspeed drag feed-forward on the wind
observer became the defaults.

Run: ``PYTHONPATH=. python -m benchmarks.airspeed_defaults [--only SETTING] [PRESET ...]``
(default: every preset, both settings); prints one JSON line per (preset, setting) and a
Markdown table (docs/rotors-and-air.md holds one run). ``--table FILE ...`` prints the
table from JSON lines written before (one file per setting, e.g. two processes). Both
settings are explicit overrides, so the table is the same whichever is the code's default:

* before: ``control.velocity.drag_airspeed = false``, ``wind_estimate = "truth"`` (the
  drag feed-forward on ground velocity: the default until issue 13's last commit);
* after: ``drag_airspeed = true``, ``wind_estimate = "observer"`` (on airspeed, with every
  vehicle's own wind observer: the default since).

Columns: settling [s], standoff RMS [% R] (vehicle 0's metrics), EKF 3-D position RMSE over
the whole run [m] (``-`` where guidance flew on truth).
"""

from __future__ import annotations

import json
import math
import sys

import standoff_mj
from standoff_mj.app.estimate import estimate_errors

SETTINGS = {
    "before": ["control.velocity.drag_airspeed=false", 'wind_observer.source="truth"'],
    "after": ["control.velocity.drag_airspeed=true", 'wind_observer.source="observer"'],
}


def _row(preset: str, overrides: list[str]) -> dict:
    s = standoff_mj.load_scenario(preset, overrides)
    r = standoff_mj.run(s)
    m = r.metrics
    est = estimate_errors(r.log)
    rmse = est.position_rmse if est.n else math.nan
    rms = 100 * m.standoff_rms / s.guidance.radius
    return {"status": str(r.status), "settle_s": m.settling_time, "rms_pct_R": rms,
            "ekf_pos_rmse_m": rmse}  # fmt: skip


def _cell(row: dict) -> str:
    f = lambda v, d: "-" if not math.isfinite(v) else f"{v:.{d}f}"  # noqa: E731
    return f"{f(row['settle_s'], 1)}, {f(row['rms_pct_R'], 4)}, {f(row['ekf_pos_rmse_m'], 3)}"


def _print_table(table: dict, presets: list[str]) -> None:
    print("\n| preset | before: settling [s], RMS [% R], EKF RMSE [m] | after | status |")
    print("|---|---|---|---|")
    for p in presets:
        b, a = table.get((p, "before")), table.get((p, "after"))
        if b is None or a is None:
            continue
        st = b["status"] if b["status"] == a["status"] else f"{b['status']} -> {a['status']}"
        print(f"| {p} | {_cell(b)} | {_cell(a)} | {st} |")


def main(argv: list[str]) -> None:
    if argv[:1] == ["--table"]:
        table, presets = {}, []
        for path in argv[1:]:
            with open(path) as fh:
                for line in fh:
                    if line.startswith("{"):
                        d = json.loads(line)
                        table[d["preset"], d["setting"]] = d
                        if d["preset"] not in presets:
                            presets.append(d["preset"])
        _print_table(table, presets)
        return
    settings = list(SETTINGS)
    if argv[:1] == ["--only"]:
        if len(argv) < 2 or argv[1] not in SETTINGS:
            print(f"--only: expected one of {list(SETTINGS)}, got {argv[1:2]}", file=sys.stderr)
            raise SystemExit(2)
        settings, argv = [argv[1]], argv[2:]
    presets = argv or standoff_mj.list_presets()
    table = {}
    for p in presets:
        for k in settings:
            table[p, k] = row = _row(p, SETTINGS[k])
            print(json.dumps({"preset": p, "setting": k, **row}), flush=True)
    _print_table(table, presets)


if __name__ == "__main__":
    main(sys.argv[1:])
