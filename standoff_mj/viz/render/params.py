"""What the views are and how they look: model names, :class:`ViewParams`, input checks."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from standoff_mj.offscreen.backend import check_size  # noqa: F401  (re-exported)
from standoff_mj.sim.log import Log

__all__ = [
    "VIEWS",
    "TRAIL_FRAMES",
    "VEHICLE_BODY",
    "TARGET_BODY",
    "TARGET_SITE",
    "GIMBAL_CAMERA",
    "GROUND_GEOM",
    "ViewParams",
    "check_log",
    "check_view",
    "check_views",
    "check_size",
]

VIEWS = ("chase", "onboard", "overview")
TRAIL_FRAMES = ("auto", "world", "target")
VEHICLE_BODY = "quadrotor"
TARGET_BODY = "target"
TARGET_SITE = "target_center"
GIMBAL_CAMERA = "gimbal"
GROUND_GEOM = "ground"


@dataclass(frozen=True, slots=True)
class ViewParams:
    """Camera and overlay settings of the three views.

    chase_distance_m: camera to UAV [m] > 0. chase_elevation_deg: camera pitch [deg] in
    (-90, 90) (negative looks down). chase_tau_s: time constant of the heading filter [s sim]
    > 0. overview_elevation_deg: [deg] in [-90, 0). overview_azimuth_deg: viewing direction
    [deg] from world +x (90 looks north). overview_margin: frame fill factor [-] > 1 (the
    bounding sphere of UAV, target and circle fills 1/margin of the half field of view).
    trail_s: UAV trail length [s sim] >= 0. trail_frame: ``world`` (the path flown),
    ``target`` (the path relative to the target, drawn around its current position: the
    orbit as the paper's target-frame figures show it) or ``auto`` (target for a moving
    target, world otherwise). trail_segments, ring_segments: line segments [-] >= 3.
    line_px: line width at 360 px image height [px] > 0 (scales with height). marker_px:
    marker diameter at 360 px [px] > 0. box_line_px: detection box line width at 480 px [px] > 0.
    min_box_px: smallest drawn detection box side at 480 px [px] >= 0, so a far target's box
    stays visible. box_hold_s: a detection's box stays drawn this long [s sim] >= 0 (at
    least one camera period), so a single missed frame does not blank it. cross_px: EKF
    cross arm length at 480 px [px] > 0; its arms start outside the box (or cross_gap_px
    from the centre), so the cross never hides the target. onboard_near_m: near clipping
    distance of the onboard view [m] > 0 (hides the vehicle). ground_margin_m: the ground
    plane of the render model reaches this far beyond every logged position [m] >= 0.
    """

    chase_distance_m: float = 3.0
    chase_elevation_deg: float = -15.0
    chase_tau_s: float = 1.5
    overview_elevation_deg: float = -60.0
    overview_azimuth_deg: float = 90.0
    overview_margin: float = 1.15
    trail_s: float = 90.0
    trail_frame: str = "auto"
    trail_segments: int = 90
    ring_segments: int = 72
    line_px: float = 2.0
    marker_px: float = 9.0
    box_line_px: float = 2.0
    min_box_px: float = 12.0
    box_hold_s: float = 0.25
    cross_px: float = 8.0
    cross_gap_px: float = 6.0
    onboard_near_m: float = 1.0
    ground_margin_m: float = 5000.0

    def __post_init__(self) -> None:
        own = "ViewParams"
        for name in ("chase_distance_m", "chase_tau_s", "line_px", "marker_px", "box_line_px",
                     "onboard_near_m", "cross_px"):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{own}.{name} must be > 0, got {v!r}")
        for name in ("min_box_px", "box_hold_s", "cross_gap_px", "ground_margin_m", "trail_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{own}.{name} must be >= 0, got {v!r}")
        if not -90.0 < self.chase_elevation_deg < 90.0:
            raise ValueError(
                f"{own}.chase_elevation_deg must be in (-90, 90), got {self.chase_elevation_deg!r}"
            )
        if not -90.0 <= self.overview_elevation_deg < 0.0:
            raise ValueError(
                f"{own}.overview_elevation_deg must be in [-90, 0), "
                f"got {self.overview_elevation_deg!r}"
            )
        if not (math.isfinite(self.overview_margin) and self.overview_margin > 1.0):
            raise ValueError(f"{own}.overview_margin must be > 1, got {self.overview_margin!r}")
        if self.trail_frame not in TRAIL_FRAMES:
            raise ValueError(
                f"{own}.trail_frame must be one of {TRAIL_FRAMES}, got {self.trail_frame!r}"
            )
        for name in ("trail_segments", "ring_segments"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 3):
                raise ValueError(f"{own}.{name} must be an int >= 3, got {v!r}")


def check_log(log: Log) -> None:
    """ValueError unless ``log`` is a Log with the arrays rendering reads."""
    if not isinstance(log, Log):
        raise ValueError(f"log must be a standoff_mj.sim.log.Log, got {type(log).__name__}")
    if len(log) < 1:
        raise ValueError("log has no samples to render")
    for k in ("t", "uav_pos", "uav_quat", "target_pos", "target_yaw", "gimbal", "detections"):
        if k not in log.arrays:
            raise ValueError(f"log has no {k!r} array (needed to render)")


def check_view(view: str) -> None:
    """ValueError unless ``view`` is one of :data:`VIEWS`."""
    if view not in VIEWS:
        raise ValueError(f"view must be one of {VIEWS}, got {view!r}")


def check_views(views: Sequence[str]) -> tuple[str, ...]:
    """The views as a non-empty tuple of known names (a single name is allowed)."""
    if isinstance(views, str):
        views = (views,)
    views = tuple(views)
    if not views:
        raise ValueError("views must name at least one view")
    for v in views:
        check_view(v)
    return views
