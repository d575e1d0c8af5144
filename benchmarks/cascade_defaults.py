"""Issue 13: the presets before and after the rate-loop fixes became the defaults.

Run: ``PYTHONPATH=. python -m benchmarks.cascade_defaults [PRESET ...]`` (default: every
preset); prints one JSON line per (preset, setting) and a Markdown table
(docs/rotors-and-air.md holds one run). Both settings are given as explicit overrides, so
the table is the same whichever of them is the code's default:

* before: ``d_cutoff_hz = inf``, ``freeze_on_saturation = false``,
  ``integrator_limit_yaw = inf`` (the defaults until issue 13);
* after: ``30``, ``true``, ``7.0`` (the defaults since).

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
    "before": ["control.rate.d_cutoff_hz=inf", "control.rate.freeze_on_saturation=false",
               "control.rate.integrator_limit_yaw=inf"],
    "after": ["control.rate.d_cutoff_hz=30.0", "control.rate.freeze_on_saturation=true",
              "control.rate.integrator_limit_yaw=7.0"],
}  # fmt: skip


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
    return f"{f(row['settle_s'], 1)}, {f(row['rms_pct_R'], 3)}, {f(row['ekf_pos_rmse_m'], 3)}"


def main(presets: list[str]) -> None:
    presets = presets or standoff_mj.list_presets()
    table = {}
    for p in presets:
        for k, ov in SETTINGS.items():
            table[p, k] = row = _row(p, ov)
            print(json.dumps({"preset": p, "setting": k, **row}), flush=True)
    print("\n| preset | before: settling [s], RMS [% R], EKF RMSE [m] | after | status |")
    print("|---|---|---|---|")
    for p in presets:
        b, a = table[p, "before"], table[p, "after"]
        st = b["status"] if b["status"] == a["status"] else f"{b['status']} -> {a['status']}"
        print(f"| {p} | {_cell(b)} | {_cell(a)} | {st} |")


if __name__ == "__main__":
    main(sys.argv[1:])
