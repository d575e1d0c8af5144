"""Issue 13: the effect of the cascade keys on the presets, one at a time (settling, RMS).

Run: ``PYTHONPATH=. python -m benchmarks.cascade_keys``; prints one JSON line per
(preset, key) and a Markdown table (docs/rotors-and-air.md holds one run). One key at a
time, force-lag model, everything else at the preset's values.
"""

from __future__ import annotations

import json

import standoff_mj

PRESETS = ("paper-2d-moving", "paper-2d-static", "paper-3d", "circle-target", "crosswind",
           "s-turn-8ms", "stop-and-go")  # fmt: skip
KEYS = {
    "defaults": [],
    # The rate-loop fixes are the defaults since issue 13: each column turns one off.
    "d_cutoff_hz inf": ["control.rate.d_cutoff_hz=inf"],  # default 30: PX4's IMU_DGYRO_CUTOFF
    "freeze_on_saturation false": ["control.rate.freeze_on_saturation=false"],
    "integrator_limit_yaw inf": ["control.rate.integrator_limit_yaw=inf"],  # default 7 < 7.8
    "drag_airspeed": ["control.velocity.drag_airspeed=true"],
    "descent_rate_max 3": ["control.velocity.descent_rate_max=3.0"],
}


def main() -> None:
    table = {}
    for p in PRESETS:
        for k, ov in KEYS.items():
            s = standoff_mj.load_scenario(p, ov)
            r = standoff_mj.run(s)
            m = r.metrics
            row = {"preset": p, "key": k, "status": str(r.status), "settle_s": m.settling_time,
                   "rms_pct_R": 100 * m.standoff_rms / s.guidance.radius}  # fmt: skip
            print(json.dumps(row), flush=True)
            table[p, k] = row
    print("| preset | " + " | ".join(KEYS) + " |")
    print("|---" * (len(KEYS) + 1) + "|")
    for p in PRESETS:
        cells = [f"{table[p, k]['settle_s']:.1f}, {table[p, k]['rms_pct_R']:.3f}" for k in KEYS]
        print(f"| {p} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
