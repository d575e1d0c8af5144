"""Where each vehicle of a fleet starts and flies: the separation rule of ``[vehicles]``."""

from __future__ import annotations

from dataclasses import replace

__all__ = ["start_position", "vehicle_guidance"]


def start_position(scenario, i: int) -> tuple[float, float, float]:
    """Start position of vehicle ``i`` [m, world ENU]: ``uav.position + i * start_offset``,
    raised by ``i * altitude_step``."""
    u, v = scenario.uav, scenario.vehicles
    p, o = u.position, v.start_offset
    return (p[0] + i * o[0], p[1] + i * o[1], p[2] + i * (o[2] + v.altitude_step))


def vehicle_guidance(s, i: int):
    """Vehicle ``i``'s guidance parameters: its altitude (2-D) or height (3-D) raised by
    ``i * vehicles.altitude_step`` (the separation rule)."""
    g, step = s.guidance, s.vehicles.altitude_step
    if g.dimension == 2:
        return replace(g, altitude=g.altitude + i * step)
    return replace(g, height=g.height + i * step)
