"""Accuracy of the physics step: semi-implicit Euler at 1 ms (the MJCF's choice) against
coarser and finer steps and other integrators, on the closed loop, against a fine reference.

``python -m benchmarks.physics_step [--preset P] [--duration S]``

Each case flies the same scenario (guidance fed the true target, so no camera draw depends
on the trajectory: the runs differ only by the integration) on ``models/scene.xml`` with
``option/timestep`` and ``option/integrator`` replaced. The reference is RK4 at 0.125 ms.
Reported per case: the largest distance to the reference's vehicle position over the run
[m], the difference in standoff RMS over the final 60 s [% R], and the wall time per
simulated second of the closed loop [ms/s] (one run each, so the cost is indicative; the
ratios of ``python -m benchmarks`` are the speed figures).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import mujoco
import numpy as np

from standoff_mj.config import scenario as sc
from standoff_mj.sim.rollout import build_rollout
from standoff_mj.world.physics import Simulation, load_model, scene_path

INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
CASES = (
    ("RK4", 0.000125),  # the reference
    ("Euler", 0.00025),
    ("Euler", 0.0005),
    ("Euler", 0.001),  # the MJCF's
    ("Euler", 0.002),
    ("Euler", 0.004),
    ("RK4", 0.001),
    ("RK4", 0.002),
    ("RK4", 0.004),
    ("implicitfast", 0.001),
    ("implicitfast", 0.002),
)


def fly(s, integrator: str, dt: float):
    """(log arrays, standoff RMS over the final 60 s [m], wall seconds) of one run."""
    m = load_model(scene_path(s.rotors.model))
    m.opt.timestep = dt
    m.opt.integrator = INTEGRATORS[integrator]
    ro = build_rollout(s, sim=Simulation(m))
    t = time.perf_counter()
    res = ro.run()
    wall = time.perf_counter() - t
    if ro.stopped is not None:
        raise RuntimeError(f"{integrator} at {dt} s: the run stopped early ({ro.stopped})")
    return res.log.arrays, float(res.metrics.standoff_rms), wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.physics_step", description=__doc__)
    ap.add_argument("--preset", default="paper-2d-moving")
    ap.add_argument("--duration", type=float, default=200.0)
    a = ap.parse_args(argv)
    s = sc.apply_overrides(
        sc.load(a.preset), [f"duration={a.duration}", 'estimation.source="truth"']
    )
    radius = s.guidance.radius
    rows = []
    ref = None
    for integ, dt in CASES:
        arrays, rms, wall = fly(s, integ, dt)
        if ref is None:
            ref = arrays
        n = min(len(ref["t"]), len(arrays["t"]))
        assert np.allclose(ref["t"][:n], arrays["t"][:n]), "the logs must share their times"
        dp = np.linalg.norm(arrays["uav_pos"][:n] - ref["uav_pos"][:n], axis=1)
        rows.append((integ, dt, float(dp.max()), rms, wall / a.duration * 1e3))
        print(f"{integ:12s} {dt * 1e3:6.3f} ms  max |dp| {dp.max():.2e} m  "
              f"RMS {100 * rms / radius:.4f} % R  {wall / a.duration * 1e3:.2f} ms/s",
              flush=True)  # fmt: skip
    rms_ref = rows[0][3]
    print()
    print(f"{a.preset}, {a.duration:.0f} s, guidance on the true target; reference RK4 0.125 ms")
    print()
    print("| integrator | step [ms] | max distance to the reference [m] | "
          "standoff RMS - reference's [% R] | closed loop [ms per simulated s] |")  # fmt: skip
    print("|---|---|---|---|---|")
    for integ, dt, dpm, rms, cost in rows[1:]:
        d = 100 * (rms - rms_ref) / radius
        print(f"| {integ} | {dt * 1e3:g} | {dpm:.2e} | {d:+.5f} | {cost:.2f} |")
    return 0 if all(math.isfinite(r[2]) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
