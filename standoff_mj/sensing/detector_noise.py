"""Box noise of each detector, measured: what the target EKF assumes unless told otherwise.

The model detector's noise is what its keys say (``camera.pixel_noise_px``,
``size_noise_px``). The rendered (colour) detector's was measured in flight
(``python validation/detector_noise.py``: ``paper-2d-moving`` with exact camera poses, 240 s,
seed 0, the 3000 boxes of the orbit after 120 s, each against the projection of the true
target centre and its bounding size at the capture's pose, the true box ~35 px at 224 m;
figures in model-camera pixels, where the detector reports whatever the render size) at
three render sizes. The EKF takes the larger centre std and the size's RMS error (std and
mean together); between the sizes the 1-sigma is interpolated linearly in log(render
height), constant beyond. Measured (2026-12-24):

| render | centre mean / std u, v [px] | size mean / std [px] | lag-1 corr u, v, size (25 Hz) |
|---|---|---|---|
| 160x120 | +0.03 / 0.90, -0.42 / 1.05 | +0.54 / 3.71 | 0.72, 0.66, 0.90 |
| 320x240 | +0.14 / 0.34, -0.15 / 0.58 | -0.05 / 2.38 | 0.55, -0.07, 0.31 |
| 640x480 | -0.00 / 0.22, -0.01 / 0.42 | -0.05 / 1.67 | 0.30, 0.49, 0.60 |

The errors are correlated frame to frame (lag-1 up to 0.9 at 160x120): a white filter is
overconfident on them (docs/sensors-and-navigation.md, "Camera box errors").

The learned finder's (``camera.finder = "learned"``, ``models/detector/cars.onnx``), the
same flight and rule (``--finder learned``; a 160x120 frame is searched enlarged to
320x240), measured 2026-12-24:

| render | centre mean / std u, v [px] | size mean / std [px] | lag-1 corr u, v, size (25 Hz) |
|---|---|---|---|
| 160x120 | -0.04 / 0.83, +0.44 / 1.33 | +2.70 / 3.97 | 0.76, 0.93, 0.77 |
| 320x240 | -0.07 / 0.60, +0.54 / 1.06 | +2.20 / 2.53 | 0.81, 0.85, 0.50 |
| 640x480 | -0.21 / 0.35, +0.10 / 0.30 | +0.99 / 2.04 | 0.94, 0.94, 0.75 |

Its boxes are 1-2.7 px (3-8 %) large on average (the net's size regression; the colour
finder's are unbiased), its centre ~0.5 px low at the two smaller sizes, and its errors
more correlated (lag-1 0.76-0.94: a slowly drifting offset, not frame noise). Its 1-sigma
are 0.8-1.8x the colour finder's (centre) and 1.3-1.4x (size).
"""

from __future__ import annotations

import math

__all__ = ["RENDERED_NOISE", "LEARNED_NOISE", "measurement_noise"]

# render height [px] -> (centre 1-sigma, size 1-sigma) [model px], from the table above.
RENDERED_NOISE: dict[int, tuple[float, float]] = {
    120: (1.05, 3.75),
    240: (0.58, 2.38),
    480: (0.42, 1.67),
}
# The learned finder's, from its table above (centre: the larger std; size: the RMS).
LEARNED_NOISE: dict[int, tuple[float, float]] = {
    120: (1.33, 4.80),
    240: (1.06, 3.35),
    480: (0.35, 2.27),
}


def _interp(h: float, table: dict[int, tuple[float, float]], j: int) -> float:
    hs = sorted(table)
    if h <= hs[0]:
        return table[hs[0]][j]
    if h >= hs[-1]:
        return table[hs[-1]][j]
    for a, b in zip(hs, hs[1:], strict=False):
        if a <= h <= b:
            w = (math.log(h) - math.log(a)) / (math.log(b) - math.log(a))
            return table[a][j] + w * (table[b][j] - table[a][j])
    raise AssertionError("unreachable")


def measurement_noise(camera) -> tuple[float, float]:
    """``(centre, size)`` 1-sigma [px, model camera] of the boxes ``camera``
    (:class:`~standoff_mj.sensing.camera.CameraParams`) delivers: the model detector's own
    keys, or the rendered detector's measured figures for its finder at its
    ``render_height``."""
    if camera.detector == "rendered":
        h = float(camera.render_height)
        table = LEARNED_NOISE if camera.finder == "learned" else RENDERED_NOISE
        return _interp(h, table, 0), _interp(h, table, 1)
    return float(camera.pixel_noise_px), float(camera.size_noise_px)
