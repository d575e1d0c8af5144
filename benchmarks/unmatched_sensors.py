"""Issue #25: the navigator's error on the ``realistic`` sensors and on the ``unmatched``
ones (errors its model leaves out), one source at a time and with its tuning inflated.

Run: ``PYTHONPATH=. python -m benchmarks.unmatched_sensors [--duration 120] [--seed 0]``
(about 7 s per run on one core). Flies ``paper-2d-moving-real`` per row and prints a
Markdown table (docs/sensors-and-navigation.md holds one run): horizontal and vertical RMS
of the navigator's position error over the run [m], the largest horizontal error [m], the
mean position NEES (3 dof) and the mean NEES of position, velocity and attitude (9 dof), all
from the logged ``nav_cov``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import standoff_mj
from standoff_mj.estimation.nav import attitude_error

_D = math.pi / 180.0
# One row per setting: (label, overrides on paper-2d-moving-real).
ROWS = [
    ("realistic", ['sensors.profile="realistic"']),
    ("unmatched", ['sensors.profile="unmatched"']),
    ("realistic + IMU scale, misalignment, drift", [
        'sensors.profile="realistic"', "sensors.gyro.scale_factor_ppm=3000.0",
        f"sensors.gyro.misalignment_rad={0.2 * _D}", f"sensors.gyro.thermal_drift={0.05 * _D}",
        "sensors.accel.scale_factor_ppm=5000.0", f"sensors.accel.misalignment_rad={0.2 * _D}",
        f"sensors.accel.thermal_drift={1.5e-3 * 9.80665}"]),
    ("realistic + magnetometer iron, interference", [
        'sensors.profile="realistic"', "sensors.mag.hard_iron_t=1e-6",
        "sensors.mag.soft_iron=0.01", "sensors.mag.interference_t_per_a=3e-8"]),
    ("realistic + barometer static error", [
        'sensors.profile="realistic"', "sensors.baro.static_pressure_coefficient=0.075"]),
    ("realistic + GNSS at 2.0 m CEP", [
        'sensors.profile="realistic"', "sensors.gnss.horizontal_noise_m=0.5",
        "sensors.gnss.vertical_noise_m=0.8", "sensors.gnss.horizontal_bias_m=1.6",
        "sensors.gnss.vertical_bias_m=2.5"]),
    ("unmatched, navigation.noise_scale = 2", [
        'sensors.profile="unmatched"', "navigation.noise_scale=2.0"]),
    ("unmatched, navigation.noise_scale = 3", [
        'sensors.profile="unmatched"', "navigation.noise_scale=3.0"]),
]  # fmt: skip


def nav_errors(log) -> dict[str, float]:
    """The navigator's error figures of one run's log (module docstring)."""
    e = log.uav_pos - log.nav_pos
    x = np.concatenate([e, log.uav_vel - log.nav_vel,
                        attitude_error(log.uav_quat, log.nav_quat)], axis=1)  # fmt: skip
    P = log.nav_cov
    h = np.hypot(e[:, 0], e[:, 1])
    return {
        "h_rms": float(np.sqrt(np.mean(h**2))),
        "v_rms": float(np.sqrt(np.mean(e[:, 2] ** 2))),
        "h_max": float(h.max()),
        "pos_nees": float(np.mean(np.einsum("ni,nij,nj->n", e, np.linalg.inv(P[:, :3, :3]), e))),
        "nees9": float(np.mean(np.einsum("ni,nij,nj->n", x, np.linalg.inv(P), x))),
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    print("| sensors | horizontal RMS [m] | vertical RMS [m] | horizontal max [m] "
          "| position NEES (3) | NEES p, v, theta (9) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for label, over in ROWS:
        s = standoff_mj.load_scenario(
            "paper-2d-moving-real", [*over, f"duration={a.duration}", f"seed={a.seed}"]
        )
        r = nav_errors(standoff_mj.run(s).log)
        print(f"| {label} | {r['h_rms']:.2f} | {r['v_rms']:.2f} | {r['h_max']:.2f} "
              f"| {r['pos_nees']:.2f} | {r['nees9']:.1f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
