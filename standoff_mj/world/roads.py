"""The roads of a world and where a car on them can be (``search.pattern = "road"``,
``initiation.road_gate_m``).

A road is a centreline segment (x0, y0, x1, y1) [m, world ENU, horizontal]; a scene's roads
are its world-body box geoms named ``road*`` (:func:`road_centrelines`). The street has two:
its own along y = 0 and the parallel road 120 m north, with no road between them.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["nearest_road", "road_centrelines", "road_chords", "road_distance"]


def road_centrelines(model) -> np.ndarray:
    """(K, 4) centrelines (x0, y0, x1, y1) [m, world ENU] of the world's roads: every box
    geom on the world body named ``road*`` (flat, axis-aligned, as the street's are), along
    its long axis. Empty for a world without roads."""
    import mujoco

    rows = []
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if model.geom_bodyid[g] != 0 or not name.startswith("road"):
            continue
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
            continue
        (x, y, _), (hx, hy, _) = model.geom_pos[g], model.geom_size[g]
        rows.append((x - hx, y, x + hx, y) if hx >= hy else (x, y - hy, x, y + hy))
    return np.array(rows, dtype=float).reshape(-1, 4)


def road_distance(road, point) -> float:
    """Horizontal distance [m] from ``point`` (x, y) to the centreline segment ``road``."""
    x0, y0, x1, y1 = road
    px, py = point
    dx, dy = x1 - x0, y1 - y0
    a = dx * dx + dy * dy
    u = 0.0 if a <= 0.0 else min(1.0, max(0.0, ((px - x0) * dx + (py - y0) * dy) / a))
    return math.hypot(px - x0 - u * dx, py - y0 - u * dy)


def road_chords(roads, centre, radius: float) -> list[tuple[float, float, float, float]]:
    """The parts (x0, y0, x1, y1) [m] of the road centrelines ``roads`` inside the disc of
    ``radius`` [m] about ``centre`` (x, y) [m, world ENU], in the roads' order, each from
    its first end's side; none shorter than 1 m."""
    out = []
    cx, cy = centre
    for x0, y0, x1, y1 in roads:
        dx, dy = x1 - x0, y1 - y0
        a = dx * dx + dy * dy
        if a <= 0.0:
            continue
        fx, fy = x0 - cx, y0 - cy
        b = 2.0 * (fx * dx + fy * dy)
        c = fx * fx + fy * fy - radius * radius
        disc = b * b - 4.0 * a * c
        if disc <= 0.0:
            continue
        r = math.sqrt(disc)
        u0, u1 = max(0.0, (-b - r) / (2.0 * a)), min(1.0, (-b + r) / (2.0 * a))
        if (u1 - u0) * math.sqrt(a) < 1.0:
            continue
        out.append((x0 + u0 * dx, y0 + u0 * dy, x0 + u1 * dx, y0 + u1 * dy))
    return out


def nearest_road(roads, point) -> tuple:
    """The road centreline of ``roads`` nearest ``point`` (x, y) [m], as a 1-tuple (empty
    if there are none)."""
    best, best_d = (), math.inf
    for r in roads:
        d = road_distance(r, point)
        if d < best_d:
            best, best_d = (r,), d
    return best
