"""Target loss and search: orbit the prediction while it is good, then search, then reacquire.

:class:`SearchGuidance` is a :class:`standoff_mj.interfaces.Guidance` around our
:class:`standoff_mj.guidance.law.GuidanceLaw`. The guidance contract passes the target's
position and velocity only, so it is given the estimator (constructor injection) and reads
``estimator.estimate()`` (status, covariance, time) on every update. Phases (logged as
``search_phase``):

* ``0`` track: the track is "tracking" (or truth-fed): the law on the loop's inputs.
* ``1`` hold: coasting or lost (or searching from the cue) while the horizontal 1-sigma
  (the larger of x and y; from the cue: grown by ``grow_m_s`` per second since the start,
  the cue's std stays put while the target drives on) is <= ``hold_std_m``: the law keeps
  orbiting the predicted position (the loop's inputs: the estimate's constant-velocity
  extrapolation).
* ``2`` search: the uncertainty has grown past ``hold_std_m``: the centre is frozen at the
  prediction of that instant (a stopped target's estimate would drive on without it), the
  UAV orbits it at ``radius + expand_m_s * t_search`` (an expanding orbit, up to
  ``max_radius_m``) and the gimbal scans the region around it (:class:`ScanningSensor`)
  out to ``k_sigma * sigma_entry + grow_m_s * t_search`` (at most ``max_region_m``).

Back to track as soon as the estimator reports "tracking" (a detection confirmed and fused).

:class:`ScanningSensor` wraps the gimbal camera: in the search phase it aims the camera at
an Archimedean spiral over the search region (ring spacing ``scan_spacing_m``, the aim
moving ``scan_speed_m_s`` on the ground) instead of the loop's aim point, so the camera's
own results are unchanged otherwise; while the estimator holds a candidate awaiting
confirmation (``estimator.tentative``, :mod:`standoff_mj.estimation.initiation`) it looks at
that candidate instead (the confirmation needs several frames of it). It also logs
``target_los`` (1 if the line of sight from the camera to the true target centre is clear,
0 if blocked: the truth the time-to-reacquire metric needs; never read by the loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from standoff_mj.guidance.law import GuidanceLaw
from standoff_mj.params import key
from standoff_mj.signals import Detection, TrackStatus, VehicleState, VelocitySetpoint
from standoff_mj.validate import non_negative, positive
from standoff_mj.world.roads import nearest_road, road_chords

__all__ = ["SearchParams", "SearchGuidance", "ScanningSensor", "TRACK", "HOLD", "SEARCH"]

TRACK, HOLD, SEARCH = 0, 1, 2


@dataclass(frozen=True, slots=True)
class SearchParams:
    """Loss handling and search (``[search]``).

    enabled: wrap guidance in :class:`SearchGuidance` and the camera in
    :class:`ScanningSensor`. hold_std_m: largest horizontal 1-sigma [m] > 0 at which the UAV
    keeps orbiting the prediction. k_sigma [-] > 0 and grow_m_s [m/s] >= 0: the scanned
    region's radius at and after the start of the search; max_region_m [m] > 0 caps it.
    expand_m_s [m/s] >= 0: growth of the orbit radius while searching; max_radius_m [m]
    caps it (>= guidance.radius). scan_spacing_m [m] > 0: spiral ring spacing (about half
    the camera's ground footprint across). scan_speed_m_s [m/s] > 0: speed of the aim point
    on the ground (slow enough that a target stays in view for the confirmation frames).
    """

    enabled: bool = field(
        default=False,
        metadata=key("", "orbit the prediction, then search with the gimbal scanning"),
    )
    hold_std_m: float = field(
        default=15.0, metadata=key("m", "orbit the prediction while its horizontal 1-sigma <= this")
    )
    k_sigma: float = field(
        default=3.0, metadata=key("-", "scanned region radius at the search start, in 1-sigma")
    )
    grow_m_s: float = field(
        default=4.0,
        metadata=key(
            "m/s",
            "growth of the scanned region (and of the cue's sigma); below the target's speed "
            "it is outrun (named at load)",
        ),
    )
    max_region_m: float = field(default=250.0, metadata=key("m", "largest scanned region radius"))
    expand_m_s: float = field(
        default=1.0, metadata=key("m/s", "growth of the orbit radius while searching")
    )
    max_radius_m: float = field(
        default=300.0, metadata=key("m", "largest search orbit radius (>= guidance.radius)")
    )
    scan_spacing_m: float = field(
        default=40.0, metadata=key("m", "ring spacing of the gimbal's spiral scan")
    )
    scan_speed_m_s: float = field(
        default=300.0, metadata=key("m/s", "ground speed of the gimbal's aim point while scanning")
    )
    pattern: str = field(
        default="spiral",
        metadata=key(
            "",
            "'spiral' over the region; 'road': back and forth along the scene's roads inside "
            "it (a car is on one; the spiral where none crosses it)",
        ),
    )

    def __post_init__(self) -> None:
        own = "search"
        if self.pattern not in ("spiral", "road"):
            raise ValueError(f"search.pattern must be 'spiral' or 'road', got {self.pattern!r}")
        for name in ("hold_std_m", "k_sigma", "max_region_m", "max_radius_m",
                     "scan_spacing_m", "scan_speed_m_s"):  # fmt: skip
            positive(own, name, getattr(self, name))
        for name in ("grow_m_s", "expand_m_s"):
            non_negative(own, name, getattr(self, name))


class SearchGuidance:
    """The Guidance contract with loss handling (see the module docstring).

    law: the guidance law flown in every phase (its radius is the standoff; the search
    orbit uses a copy with the expanded radius). estimator: the Estimator whose
    ``estimate()`` is read. params: :class:`SearchParams`.
    """

    log_columns = {"search_phase": ()}

    def __init__(self, law: GuidanceLaw, estimator: Any, params: SearchParams) -> None:
        if params.max_radius_m < law.params.radius:
            raise ValueError(
                f"search.max_radius_m must be >= guidance.radius = {law.params.radius!r} m, "
                f"got {params.max_radius_m!r}"
            )
        self.law = law
        self.estimator = estimator
        self.params = params

        self._replace = replace
        self.reset()

    @property
    def rate_hz(self) -> float | None:
        """The law's rate (None: with the velocity loop)."""
        return getattr(self.law, "rate_hz", None)

    @property
    def speed(self) -> float:
        """The commanded speed v0 [m/s] of the law (and of the search orbit's copy): a
        fleet's phase coordinator sets it."""
        return self.law.speed

    @speed.setter
    def speed(self, v: float) -> None:
        self.law.speed = v
        if self._orbit_law is not None:
            self._orbit_law.speed = v

    def reset(self) -> None:
        """Back to the track phase; the law's state too."""
        self.law.reset()
        self.phase = TRACK
        self._centre: tuple[float, float, float] | None = None
        self._t_entry = math.nan
        self._sigma_entry = math.nan
        self._t = math.nan
        self._t0 = math.nan
        self._sigma = math.nan
        self._orbit_law: GuidanceLaw | None = None
        self._orbit_radius = math.nan
        self._wind_w = None

    def set_wind_estimate(self, wind_w) -> None:
        """The wind estimate [m/s, world] for the law and the search orbit (used with
        ``guidance.wind = "observer"``, :meth:`GuidanceLaw.set_wind_estimate`)."""
        self._wind_w = wind_w
        self.law.set_wind_estimate(wind_w)
        if self._orbit_law is not None:
            self._orbit_law.set_wind_estimate(wind_w)

    def _phase(self) -> int:
        e = self.estimator.estimate()
        self._t = e.t
        st = e.status
        if st == TrackStatus.TRACKING or st == TrackStatus.TRUTH:
            self._centre = None
            return TRACK
        sigma = max(e.std[0], e.std[1])
        if st == TrackStatus.SEARCHING:
            # The cue's std stays put while the target drives on: grow it with time.
            if not math.isfinite(self._t0):
                self._t0 = e.t
            sigma = math.hypot(sigma, self.params.grow_m_s * (e.t - self._t0))
        self._sigma = sigma
        if self._centre is not None:
            return SEARCH  # stays until the track is back
        if sigma <= self.params.hold_std_m:
            return HOLD
        return SEARCH

    def update(self, uav_pos_w, target_pos_w, target_vel_w) -> VelocitySetpoint:
        """Velocity setpoint [m/s, world ENU]: the law on the prediction (track, hold) or on
        the frozen search centre, at rest, with the expanded orbit radius (search)."""
        phase = self._phase()
        if phase == SEARCH and self._centre is None:
            e = self.estimator.estimate()
            self._centre = (float(target_pos_w[0]), float(target_pos_w[1]),
                            float(target_pos_w[2]))  # fmt: skip
            self._t_entry = e.t
            self._sigma_entry = self._sigma
        self.phase = phase
        if phase != SEARCH:
            return self.law.update(uav_pos_w, target_pos_w, target_vel_w)
        p = self.params
        base = self.law.params.radius
        radius = min(base + p.expand_m_s * self.elapsed, p.max_radius_m)
        if self._orbit_law is None or radius != self._orbit_radius:
            if self._orbit_law is None:
                self._orbit_law = GuidanceLaw(self._replace(self.law.params, radius=radius))
                self._orbit_law.speed = self.law.speed  # the coordinated speed in a fleet
                if self._wind_w is not None:
                    self._orbit_law.set_wind_estimate(self._wind_w)
            else:  # keep its yaw memory: only the radius changes
                self._orbit_law.params = self._replace(self.law.params, radius=radius)
            self._orbit_radius = radius
        return self._orbit_law.update(uav_pos_w, self._centre, (0.0, 0.0, 0.0))

    @property
    def orbit_law(self) -> GuidanceLaw | None:
        """The search orbit's law: a copy of ``law`` about the search centre at the expanded
        radius (None until the first search phase since reset)."""
        return self._orbit_law

    @property
    def elapsed(self) -> float:
        """Time in the search phase [s] (0 outside it), on the estimate's clock."""
        if self._centre is None or not math.isfinite(self._t - self._t_entry):
            return 0.0
        return max(0.0, self._t - self._t_entry)

    def search_region(self) -> tuple[tuple[float, float, float], float] | None:
        """(centre [m, world ENU], radius [m]) of the region to scan, or None (no search)."""
        if self.phase != SEARCH or self._centre is None:
            return None
        p = self.params
        r = p.k_sigma * self._sigma_entry + p.grow_m_s * self.elapsed
        return self._centre, min(r, p.max_region_m)

    def log_row(self, t: float) -> tuple[float]:
        """The phase code: 0 track, 1 hold, 2 search."""
        return (float(self.phase),)


class ScanningSensor:
    """A Sensor around the gimbal camera that scans the search region (module docstring).

    camera: the Sensor (``Camera`` or ``RenderedCamera``; its ``gimbal`` log column is kept).
    search: the :class:`SearchGuidance` whose region is scanned. params: :class:`SearchParams`.
    line_of_sight: optional ``los(cam_pos_w, target_w) -> bool`` for the ``target_los`` log
    column (NaN without it). center_dz: height of the aim point above the search centre [m]
    (the target centre's).
    """

    def __init__(
        self,
        camera: Any,
        search: SearchGuidance,
        params: SearchParams,
        line_of_sight: Any = None,
        center_dz: float = 0.0,
        roads=(),
    ) -> None:
        self.camera = camera
        # Road centrelines (x0, y0, x1, y1) [m, world ENU] for pattern = "road".
        self.roads = tuple(tuple(float(v) for v in r) for r in roads)
        self.search = search
        self.params = params
        self.line_of_sight = line_of_sight
        self.center_dz = float(center_dz)
        cols = dict(getattr(camera, "log_columns", {}))
        cols["target_los"] = ()
        self.log_columns = cols
        self._cam_row = camera.log_row if "gimbal" in cols else None
        self.reset()

    @property
    def rate_hz(self) -> float:
        """The camera's rate [Hz]."""
        return self.camera.rate_hz

    def reset(self) -> None:
        """The camera's reset; the spiral starts over."""
        self.camera.reset()
        self._theta = 0.0
        self._s, self._dir = 0.0, 1.0  # the road sweep's arc length [m] and direction
        self._t_last: float | None = None
        self._los = math.nan

    def scan_aim(self, t: float, region) -> tuple[float, float, float]:
        """Next aim point over ``region`` = (centre, radius) [m, world ENU]: along the roads
        inside it (``pattern = "road"``, where one crosses it), else the spiral."""
        (cx, cy, cz), radius = region
        p = self.params
        dt = 0.0 if self._t_last is None else max(0.0, t - self._t_last)
        if p.pattern == "road":
            # The road the track was on: the one nearest the search centre (a car keeps to
            # its road; another road in reach is where a look-alike drives).
            chords = road_chords(nearest_road(self.roads, (cx, cy)), (cx, cy), radius)
            if chords:
                x, y = self._road_aim(chords, p.scan_speed_m_s * dt)
                return (x, y, cz + self.center_dz)
        a = p.scan_spacing_m / (2.0 * math.pi)  # rho = a theta
        rho = a * self._theta
        self._theta += p.scan_speed_m_s * dt / max(rho, p.scan_spacing_m)
        rho = a * self._theta
        if rho > radius:
            self._theta, rho = 0.0, 0.0
        th = self._theta
        return (cx + rho * math.cos(th), cy + rho * math.sin(th), cz + self.center_dz)

    def _road_aim(self, chords, step: float) -> tuple[float, float]:
        """The aim ``step`` [m] further along the chords (end to end, back and forth)."""
        lengths = [math.hypot(c[2] - c[0], c[3] - c[1]) for c in chords]
        total = sum(lengths)
        s = self._s + self._dir * step
        while s < 0.0 or s > total:  # bounce at either end
            if s > total:
                s, self._dir = 2.0 * total - s, -1.0
            else:
                s, self._dir = -s, 1.0
        self._s = s
        for c, n in zip(chords, lengths, strict=True):
            if s <= n or c is chords[-1]:
                f = s / n if n > 0.0 else 0.0
                return (c[0] + f * (c[2] - c[0]), c[1] + f * (c[3] - c[1]))
            s -= n
        return (chords[-1][2], chords[-1][3])

    def capture(self, t: float, vehicle: VehicleState, aim_w, target_center_w) -> Detection | None:
        """The camera's capture, aimed at the scan while searching (the loop's aim else)."""
        region = self.search.search_region()
        if region is not None:
            # Look again at a candidate awaiting confirmation (the estimator's, if it has
            # one); the spiral otherwise.
            tent = getattr(self.search.estimator, "tentative", None)
            if tent is not None:
                aim_w = (tent[0], tent[1], region[0][2] + self.center_dz)
            else:
                aim_w = self.scan_aim(t, region)
        else:
            self._theta = 0.0
            self._s, self._dir = 0.0, 1.0
        self._t_last = t
        det = self.camera.capture(t, vehicle, aim_w, target_center_w)
        los = self.line_of_sight
        if los is not None:
            self._los = 1.0 if los(self.camera.cam_pos_w, target_center_w) else 0.0
        return det

    def log_row(self, t: float) -> tuple[float, ...]:
        """The camera's columns (gimbal), then ``target_los``."""
        head = self._cam_row(t) if self._cam_row is not None else ()
        return (*head, self._los)

    def __getattr__(self, name: str):
        # Everything else (gimbal, intrinsics, close, counters) is the camera's.
        if name == "camera":
            raise AttributeError(name)
        return getattr(self.camera, name)
