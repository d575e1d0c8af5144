"""Issue 13: the airspeed drag feed-forward on the wind observer's estimate, against the
same feed-forward on the true wind and against none.

Run: ``PYTHONPATH=. python -m benchmarks.wind_observer [PRESET ...]`` (default: the 7
presets of the bit-identity check, paper-2d-moving-turbulent, paper-2d-moving-real and
paper-2d-static-real);
``--tau`` adds observer runs at other time constants on crosswind and
paper-2d-moving-turbulent. Prints one JSON line per run and a Markdown table
(docs/rotors-and-air.md holds one run). Settings, as explicit overrides:

* off: ``control.velocity.drag_airspeed = false`` (drag feed-forward on ground velocity);
* truth: ``drag_airspeed = true``, ``wind_estimate = "truth"`` (the wind at the vehicle);
* observer: ``drag_airspeed = true``, ``wind_estimate = "observer"``.

Columns: settling [s], standoff RMS [% R] (vehicle 0), and for the observer the RMS of its
horizontal wind error over the settled window [m/s] (against the ``wind`` log column where
the wind varies, else the steady ``wind.velocity``).
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

import standoff_mj

PRESETS = ["circle-target", "crosswind", "paper-2d-moving", "paper-2d-static", "paper-3d",
           "s-turn-8ms", "stop-and-go", "paper-2d-moving-turbulent",
           "paper-2d-moving-real", "paper-2d-static-real"]  # fmt: skip
SETTINGS = {
    "off": ["control.velocity.drag_airspeed=false"],
    "truth": ["control.velocity.drag_airspeed=true", 'wind_observer.source="truth"'],
    "observer": ["control.velocity.drag_airspeed=true",
                 'wind_observer.source="observer"'],
}  # fmt: skip
TAUS = (0.2, 2.0)


def _row(preset: str, overrides: list[str]) -> dict:
    s = standoff_mj.load_scenario(preset, overrides)
    r = standoff_mj.run(s)
    m = r.metrics
    row = {"status": str(r.status), "settle_s": m.settling_time,
           "rms_pct_R": 100 * m.standoff_rms / s.guidance.radius}  # fmt: skip
    a = r.log.arrays
    if "wind_est" in a:
        t = r.log.t
        w = a["wind"] if "wind" in a else np.broadcast_to(s.wind.velocity, a["wind_est"].shape)
        t0 = m.settling_time if math.isfinite(m.settling_time) else 0.0
        sel = t >= t0
        # The log's wind is the one applied at the sample; the estimate the latest update's.
        e = a["wind_est"][sel, :2] - w[sel, :2]
        row["wind_err_rms"] = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
    return row


def _cell(row: dict) -> str:
    f = lambda v, d: "-" if not math.isfinite(v) else f"{v:.{d}f}"  # noqa: E731
    c = f"{f(row['settle_s'], 1)}, {f(row['rms_pct_R'], 3)}"
    if "wind_err_rms" in row:
        c += f" ({row['wind_err_rms']:.3f} m/s)"
    return c if row["status"] == "ok" else f"{c} {row['status']}"


def main(argv: list[str]) -> None:
    taus = "--tau" in argv
    presets = [a for a in argv if a != "--tau"] or PRESETS
    table = {}
    for p in presets:
        for k, ov in SETTINGS.items():
            table[p, k] = row = _row(p, ov)
            print(json.dumps({"preset": p, "setting": k, **row}), flush=True)
    print("\n| preset | off | truth | observer (its wind error RMS) |")
    print("|---|---|---|---|")
    for p in presets:
        print(f"| {p} | {' | '.join(_cell(table[p, k]) for k in SETTINGS)} |")
    if taus:
        print("\n| preset | " + " | ".join(f"observer, tau = {t} s" for t in TAUS) + " |")
        print("|---|" + "---|" * len(TAUS))
        for p in ("crosswind", "paper-2d-moving-turbulent"):
            cells = []
            for tau in TAUS:
                ov = SETTINGS["observer"] + [f"wind_observer.time_constant={tau}"]
                row = _row(p, ov)
                print(json.dumps({"preset": p, "tau": tau, **row}), flush=True)
                cells.append(_cell(row))
            print(f"| {p} | {' | '.join(cells)} |")


if __name__ == "__main__":
    main(sys.argv[1:])
