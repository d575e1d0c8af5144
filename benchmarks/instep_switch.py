"""Issue #23: what the in-step inner loop (:mod:`standoff_mj.sim.instep`) still buys.

The closed loop (``paper-2d-moving``, camera + EKF) against bare ``mj_step`` in lockstep
(``benchmarks.__main__.closed_loop_lockstep``), with the switch on and off
(``STANDOFF_MJ_INSTEP``), pairs alternating so both see the same phases of this VM. Both
fly the whole duration (checked there) and give the same bits (tests/test_interpreted.py).

Run: ``PYTHONPATH=. python -m benchmarks.instep_switch [--reps 3] [--duration 400]``.
"""

from __future__ import annotations

import argparse
import os

from benchmarks.__main__ import closed_loop_lockstep, machine


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--duration", type=float, default=400.0)
    a = ap.parse_args()
    print(machine())
    rows = {"1": [], "0": []}
    for _ in range(a.reps):
        for switch in ("1", "0"):
            os.environ["STANDOFF_MJ_INSTEP"] = switch
            rows[switch].append(closed_loop_lockstep("paper-2d-moving", a.duration))
    os.environ.pop("STANDOFF_MJ_INSTEP")
    print("| in-step | closed loop / bare (lockstep) | bare us/step | loop RTF |")
    print("|---|---|---|---|")
    for switch, label in (("1", "on"), ("0", "off (STANDOFF_MJ_INSTEP=0)")):
        r = rows[switch]
        ratios = " / ".join(f"{x['ratio']:.3f}" for x in r)
        bare = " / ".join(f"{x['bare_us']:.2f}" for x in r)
        rtf = " / ".join(f"{x['rtf']:.0f}" for x in r)
        print(f"| {label} | {ratios} | {bare} | {rtf} |")


if __name__ == "__main__":
    main()
