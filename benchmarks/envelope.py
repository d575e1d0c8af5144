"""The flight envelope, flown (issue #25): the fastest level airspeed, climb and descent rate
our vehicle holds on each rotor model, with our flight controller.

``python -m benchmarks.envelope [--speeds 16 18 20 22 24] [--hold 30]``

Each point is one closed-loop 6-DOF run on the truth (no camera, ideal sensors, still air):
a guidance block (:class:`StraightLine`) ramps the velocity command at 2 m/s^2 to the
point's value along +x (level, altitude held at 100 m) or along z (climb from 100 m;
descent from high enough to end 50 m up) and holds it for ``--hold`` s. The point is
*held* if over the final 10 s the mean speed is within 2 % of the command (0.4 m/s at
20 m/s: the band of the paper's convergence metric, 5 % of R, needs ~1-2 % of the speed for
eq. 29's correction to hold the orbit) and the run neither crashed nor diverged. Also
reported: the mean tilt [deg], the largest rotor command over its limit (1: saturated)
and, on the power train, the throttle.

Rotor models: ``force_lag`` (thrust as commanded, first-order lag), ``speed`` (rotor
speeds, blade-element inflow; the flight controller inverts the inflow model, the
default thrust map), ``esc`` (the same rotors driven by throttle through ESCs, motors and
the battery; the controller maps thrust to throttle by PX4's thrust curve and knows no
inflow). Figures: docs/rotors-and-air.md ("The envelope").
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

import standoff_mj
from standoff_mj.signals import VelocitySetpoint
from standoff_mj.sim.build import build_rollout

MODELS = {
    "force_lag": [],
    "speed": ["rotors.model=speed"],
    "esc": ["rotors.model=speed", "rotors.thrust_map=esc"],
}
BAND = 0.02  # of the command: "held"
RAMP_M_S2 = 2.0
ALT_M = 100.0


class StraightLine:
    """Guidance block: the velocity command ramps to ``v_w`` [m/s, world ENU] at
    ``RAMP_M_S2`` and stays there; altitude held at ``ALT_M`` while ``v_w[2]`` is 0."""

    rate_hz = None

    def __init__(self, v_w: tuple[float, float, float]) -> None:
        self.v_w = np.asarray(v_w, float)
        self.reset()

    def reset(self) -> None:
        self._k = 0
        self._z0 = ALT_M

    def update(self, uav_pos_w, target_pos_w, target_vel_w) -> VelocitySetpoint:
        self._k += 1
        t = self._k / 50.0  # the velocity loop's 50 Hz
        n = float(np.linalg.norm(self.v_w))
        f = min(1.0, RAMP_M_S2 * t / n) if n > 0 else 1.0
        v = self.v_w * f
        vz = v[2] if self.v_w[2] != 0.0 else 0.5 * (self._z0 - uav_pos_w[2])
        return VelocitySetpoint((float(v[0]), float(v[1]), float(vz)), yaw=0.0)


def fly(model: str, v_w: tuple[float, float, float], hold: float) -> dict:
    """One point: the final 10 s mean speed along the command, tilt, saturation."""
    n = float(np.linalg.norm(v_w))
    duration = n / RAMP_M_S2 + hold
    # A descent starts high enough to end its hold 50 m up.
    z0 = ALT_M if v_w[2] >= 0.0 else ALT_M + 50.0 - v_w[2] * duration
    # guidance.speed: the orbit's, unused here (10: no envelope warning for the base).
    sets = [f"duration={duration!r}", "estimation.source=truth", f"uav.position=[0.0, 0.0, {z0}]",
            "uav.yaw=0.0", "target.velocity=[0.0, 0.0, 0.0]",
            "guidance.speed=10.0"] + MODELS[model]  # fmt: skip
    s = standoff_mj.load_scenario("paper-2d-moving", sets)
    ro = build_rollout(s, guidance=StraightLine(v_w))
    t0 = time.perf_counter()
    r = ro.run()
    wall = time.perf_counter() - t0
    log = r.log
    t = np.asarray(log.t)
    sel = t >= t[-1] - 10.0
    u = np.asarray(v_w, float) / n
    along = np.asarray(log.uav_vel)[sel] @ u
    q = np.asarray(log.uav_quat)[sel]
    tilt = np.degrees(np.arccos(np.clip(1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1, 1)))
    cmd = np.asarray(log.rotor_cmd)
    tmax = ro.chains[0].sim.rotor_thrust_max
    arrays = log.arrays
    thr = float(np.max(np.asarray(arrays["throttle"])[sel])) if "throttle" in arrays else math.nan
    flown = abs(t[-1] - duration) < 1e-6 and r.status not in ("crashed", "diverged", "error")
    mean = float(np.mean(along))
    return {
        "model": model,
        "command": n,
        "mean": mean,
        "held": bool(flown and abs(mean - n) <= BAND * n),
        "tilt_deg": float(np.mean(tilt)),
        "rotor_peak": float(np.max(cmd[t >= t[-1] - 10.0]) / tmax),
        "throttle_peak": thr,
        "status": str(r.status),
        "wall_s": wall,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=float, nargs="+", default=[16, 18, 20, 22, 24])
    ap.add_argument("--climbs", type=float, nargs="+", default=[4, 6, 8])
    ap.add_argument("--descents", type=float, nargs="+", default=[2, 4, 6])
    ap.add_argument("--models", nargs="+", default=list(MODELS))
    ap.add_argument("--hold", type=float, default=30.0)
    a = ap.parse_args(argv)
    print("model | axis | command [m/s] | mean, final 10 s [m/s] | held (2 %) | tilt [deg] | "
          "rotor cmd peak / limit | throttle peak | status | wall [s]")  # fmt: skip
    for model in a.models:
        pts = [("level", (v, 0.0, 0.0)) for v in a.speeds]
        pts += [("climb", (0.0, 0.0, v)) for v in a.climbs]
        pts += [("descent", (0.0, 0.0, -v)) for v in a.descents]
        for axis, v_w in pts:
            o = fly(model, v_w, a.hold)
            print(f"{model} | {axis} | {o['command']:.1f} | {o['mean']:.2f} | "
                  f"{'yes' if o['held'] else 'no'} | {o['tilt_deg']:.1f} | "
                  f"{o['rotor_peak']:.2f} | {o['throttle_peak']:.2f} | {o['status']} | "
                  f"{o['wall_s']:.1f}", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
