"""Measure the rendered detector's box noise in flight (issue #26: "measured per detector").

``python validation/detector_noise.py [--sizes 160x120,320x240,640x480] [--duration 240]
[--after 120] [--seed 0] [--finder colour|learned]`` flies ``paper-2d-moving`` (ideal
sensors: the logged camera pose is the true one) with ``camera.detector = "rendered"`` and
the given finder at each render size and compares every box captured on the orbit (after
``--after`` s: the approach's ranges are not the orbit's) and not flagged as an outlier
with the projection of the true target centre and its bounding size at the capture's pose.
The flight's filter assumes 0.6 / 2.0 px (fixed, so the measurement does not depend on the
table it makes). Prints per size the centre's mean / std (u, v) and the size's mean / std
and lag-1 correlations, in model-camera pixels: the tables of
``standoff_mj/sensing/detector_noise.py``, which the target EKF takes as its measurement
noise unless ``ekf.pixel_noise_px`` / ``size_noise_px`` are set. Exit 2 on a bad argument.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import standoff_mj
from standoff_mj.sim.build import build_rollout


def box_errors(ro, log) -> np.ndarray:
    """(M, 5): capture time [s], u, v, size errors [px] (box minus truth) and the true size
    [px], of every detection not flagged as an outlier, at the logged camera poses."""
    intr, dz, rad = ro.intrinsics, ro.sim.target_center_offset[2], ro.sim.target_radius
    d, cp, cr = log.detections, log.det_cam_pos, log.det_cam_rot
    rows = []
    for k in range(len(d)):
        if d[k, 5] != 0.0:
            continue
        tc = float(d[k, 0])
        tp = ro.target.state(tc).position_w
        c = np.array([tp[0], tp[1], tp[2] + dz]) - cp[k]
        r = cr[k].reshape(3, 3)
        x, y, z = c @ r  # camera frame: x right, y up, -z forward
        f = intr.f_px
        u, v = intr.cx + f * x / -z, intr.cy - f * y / -z
        s_true = 2.0 * f * rad / float(np.linalg.norm(c))
        rows.append((tc, d[k, 1] - u, d[k, 2] - v, d[k, 3] - s_true, s_true))
    return np.array(rows).reshape(-1, 5)


def measure(
    width: int, height: int, duration: float, seed: int, after: float, finder: str = "colour"
) -> dict:
    s = standoff_mj.load_scenario("paper-2d-moving", [
        f"duration={duration}", f"seed={seed}", 'camera.detector="rendered"',
        f'camera.finder="{finder}"',
        f"camera.render_width={width}", f"camera.render_height={height}",
        "ekf.pixel_noise_px=0.6", "ekf.size_noise_px=2.0",
    ])  # fmt: skip
    ro = build_rollout(s)
    log = ro.run().log
    a = box_errors(ro, log)
    a = a[a[:, 0] >= after]

    def r1(x):
        return float(np.corrcoef(x[:-1], x[1:])[0, 1])

    def stats(j):
        return float(a[:, j].mean()), float(a[:, j].std()), r1(a[:, j])

    return {"n": len(a), "u": stats(1), "v": stats(2), "size": stats(3), "true": a[:, 4].mean()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="160x120,320x240,640x480")
    ap.add_argument("--duration", type=float, default=240.0)
    ap.add_argument("--after", type=float, default=120.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--finder", default="colour", choices=("colour", "learned"))
    a = ap.parse_args(argv)
    try:
        sizes = [tuple(int(x) for x in wh.split("x")) for wh in a.sizes.split(",")]
        assert all(len(wh) == 2 for wh in sizes)
    except (ValueError, AssertionError):
        ap.error(f"--sizes {a.sizes!r}: expected WxH[,WxH...], e.g. 320x240")
    if not 0 <= a.after < a.duration:
        ap.error(f"--after {a.after!r} / --duration {a.duration!r}: need 0 <= after < duration")
    for w, h in sizes:
        m = measure(w, h, a.duration, a.seed, a.after, a.finder)
        print(f"{w}x{h}: {m['n']} boxes; centre u mean {m['u'][0]:+.2f} std {m['u'][1]:.2f} "
              f"(lag-1 {m['u'][2]:.2f}), v mean {m['v'][0]:+.2f} std {m['v'][1]:.2f} "
              f"(lag-1 {m['v'][2]:.2f}); size mean {m['size'][0]:+.2f} std {m['size'][1]:.2f} "
              f"(lag-1 {m['size'][2]:.2f}, true {m['true']:.1f} px)", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
