"""Scenarios: TOML files mapped onto frozen dataclasses, validated with the key path named.

A scenario holds everything a run needs; together with its seed it reproduces
the run bit for bit. Every key has a default (so a file names only what it
changes) and a documented unit. Unknown keys, wrong types and out-of-range
values raise :class:`ScenarioError` naming the key path and what is allowed.

Public key paths (used by scripts with ``--set``): ``duration`` [s], ``seed``,
``guidance.radius`` [m], ``guidance.height`` [m], ``guidance.speed`` [m/s],
``guidance.kappa``, ``guidance.direction`` (+1/-1), ``target.profile``, ``target.speed``
[m/s] (magnitude of the target's velocity, direction kept), ``wind.velocity``
[m/s, 3-vector]. Every key's unit and meaning are declared on its dataclass field
(:func:`standoff_mj.params.key`); :mod:`standoff_mj.config.keys` collects them
(``standoff-mj show`` prints them as comments, docs/scenario-keys.md lists them).
``[target]`` holds one profile's fields only (:mod:`standoff_mj.config.target`).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from standoff_mj import params
from standoff_mj.config.envelope import ENVELOPES, envelope_key, orbit_airspeed
from standoff_mj.config.realism import REAL, REALISMS
from standoff_mj.config.target import TARGET_PROFILES, ScenarioWarning, TargetSpec  # noqa: F401
from standoff_mj.control.cascade import ControlParams
from standoff_mj.estimation.ekf_params import EKFParams
from standoff_mj.estimation.initiation_params import InitiationParams
from standoff_mj.estimation.nav_params import NavParams
from standoff_mj.estimation.wind_observer_params import WindObserverSpec
from standoff_mj.faults.spec import FailsafeSpec, FaultSpec
from standoff_mj.guidance.law import GuidanceParams
from standoff_mj.guidance.search import SearchParams
from standoff_mj.sensing.camera import CameraParams
from standoff_mj.sensing.profiles import SensorsSpec, profile
from standoff_mj.world.street_layout import StreetLayout
from standoff_mj.world.traffic import CarSpec
from standoff_mj.world.wind_params import WindParams

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCENARIO_DIR = Path(__file__).resolve().parent / "presets"


class ScenarioError(ValueError):
    """A scenario key is unknown, of the wrong type or out of range (message names the key)."""


# ----------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class UavSpec:
    """Initial UAV state (``[uav]``)."""

    position: tuple[float, float, float] = field(
        default=(400.0, 400.0, 100.0),
        metadata=params.key("m, world ENU", "start position of the UAV"),
    )
    yaw: float = field(default=0.0, metadata=params.key("rad", "start heading, from +x towards +y"))
    velocity: tuple[float, float, float] = field(
        default=(0.0, 0.0, 0.0), metadata=params.key("m/s, world ENU", "start velocity")
    )


@dataclass(frozen=True)
class WindSpec(WindParams):
    """Wind (``[wind]``): :class:`standoff_mj.world.wind_params.WindParams`'s fields (one
    source; the world block takes this section as it is)."""


@dataclass(frozen=True)
class RotorsSpec:
    """Rotor model (``[rotors]``): ``force_lag`` flies models/quadrotor.xml, ``speed``
    models/quadrotor_rotors.xml (rotor-speed dynamics, rotor drag, inflow). The ``static``
    thrust map runs the still-air map speed = sqrt(T / kT), so thrust falls with inflow."""

    model: str = field(
        default="force_lag",
        metadata=params.key(
            "", "'force_lag' (thrust actuators, 30 ms lag) or 'speed' (rotor speed)"
        ),
    )
    thrust_map: str = field(
        default="inflow",
        metadata=params.key(
            "",
            "'inflow' (drive gives the commanded N at the axial airspeed), 'static', 'esc' "
            "(PX4's thrust-to-throttle map, ESC, motor, battery: world/power.py)",
        ),
    )
    battery_soc: float = field(
        default=1.0,
        metadata=params.key("", "start state of charge of the pack, (0, 1] (thrust_map 'esc')"),
    )
    thrust_model_factor: float | None = field(
        default=None,
        metadata=params.key(
            "", "PX4's THR_MDL_FAC, [0, 1] (thrust_map 'esc'; unset: the thrust-stand fit)"
        ),
    )
    tau_up: float | None = field(
        default=None,
        metadata=params.key("s", "spin-up time constant (speed model; unset: the MJCF's 0.0125)"),
    )
    tau_down: float | None = field(
        default=None,
        metadata=params.key("s", "spin-down time constant (speed model; unset: the MJCF's 0.025)"),
    )

    def __post_init__(self) -> None:
        if self.model not in ("force_lag", "speed"):
            _fail("rotors.model", f"must be 'force_lag' or 'speed', got {self.model!r}")
        if self.thrust_map not in ("inflow", "static", "esc"):
            _fail(
                "rotors.thrust_map",
                f"must be 'inflow', 'static' or 'esc', got {self.thrust_map!r}",
            )
        if self.thrust_map == "esc" and self.model != "speed":
            _fail("rotors.thrust_map", "'esc' needs rotors.model = 'speed'")
        b = self.battery_soc
        if not (_real(b) and math.isfinite(b) and 0.0 < b <= 1.0):
            _fail("rotors.battery_soc", f"must be a state of charge in (0, 1], got {b!r}")
        f = self.thrust_model_factor
        if f is not None and not (_real(f) and 0.0 <= f <= 1.0):
            _fail("rotors.thrust_model_factor", f"must be in [0, 1], got {f!r}")
        for name, default in (("battery_soc", 1.0), ("thrust_model_factor", None)):
            if getattr(self, name) != default and self.thrust_map != "esc":
                _fail(f"rotors.{name}", "applies to rotors.thrust_map = 'esc' only")
        for name in ("tau_up", "tau_down"):
            v = getattr(self, name)
            if v is not None and not (_real(v) and math.isfinite(v) and v > 0):
                _fail(f"rotors.{name}", f"must be a time constant > 0 s, got {v!r}")
            if v is not None and self.model != "speed":
                _fail(f"rotors.{name}", "applies to rotors.model = 'speed' only")


@dataclass(frozen=True)
class EstimationSpec:
    """Which target state guidance flies on (``[estimation]``)."""

    source: str = field(
        default="ekf",
        metadata=params.key("", "'ekf' (fly on the estimate) or 'truth' (reference runs)"),
    )

    def __post_init__(self) -> None:
        if self.source not in ("ekf", "truth"):
            _fail("estimation.source", f"must be 'ekf' or 'truth', got {self.source!r}")


@dataclass(frozen=True)
class WorldSpec:
    """The world flown in (``[world]``; scenes: :mod:`standoff_mj.world.scenes`)."""

    scene: str = field(
        default="default",
        metadata=params.key(
            "", "'default' (ground, target) or 'street' (buildings, look-alike cars)"
        ),
    )
    scene_cars: bool = field(
        default=True,
        metadata=params.key(
            "", "keep the scene's shipped look-alike cars (street: 3); false: only [[traffic]]"
        ),
    )
    building_colors: tuple[tuple[float, float, float], ...] = field(
        default=(),
        metadata=params.key(
            "RGB in [0, 1]",
            "the buildings' colours, in turn over the scene's buildings (empty: the file's)",
        ),
    )
    street: StreetLayout = field(default_factory=StreetLayout)

    def __post_init__(self) -> None:
        from standoff_mj.world.scenes import SCENES

        if self.scene not in SCENES:
            _fail("world.scene", f"must be one of {', '.join(SCENES)}, got {self.scene!r}")
        if not isinstance(self.scene_cars, bool):
            _fail("world.scene_cars", f"must be true or false, got {self.scene_cars!r}")
        for i, c in enumerate(self.building_colors):
            if len(c) != 3 or not all(_real(v) and 0.0 <= v <= 1.0 for v in c):
                _fail(f"world.building_colors.{i}", f"must be 3 numbers in [0, 1], got {c!r}")
        if self.street.active and self.scene != "street":
            _fail("world.street.seed", f"draws the street's buildings: needs world.scene = "
                  f"'street', got {self.scene!r}")  # fmt: skip


@dataclass(frozen=True)
class NavigationSpec(NavParams):
    """What own state the vehicle flies on (``[navigation]``): the truth, or the GNSS/INS
    navigator of :mod:`standoff_mj.estimation.nav` on the ``[sensors]`` figures, whose
    settings are the :class:`NavParams` fields."""

    source: str = field(
        default="truth",
        metadata=params.key(
            "", "'truth' (fly on the true own state) or 'estimate' (GNSS/INS navigator)"
        ),
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.source not in ("truth", "estimate"):
            _fail("navigation.source", f"must be 'truth' or 'estimate', got {self.source!r}")


@dataclass(frozen=True)
class KinematicSpec:
    """The kinematic models of the paper's section 4 (``[kinematic]``)."""

    model: str = field(
        default="point_mass",
        metadata=params.key("", "'point_mass' or 'unicycle' (paper section 4)"),
    )
    w_max: float = field(default=0.1, metadata=params.key("rad/s", "unicycle turn-rate limit"))
    k1: float = field(default=0.5, metadata=params.key("1/s", "unicycle heading gain"))
    dt: float = field(default=0.01, metadata=params.key("s", "kinematic integration step"))

    def __post_init__(self) -> None:
        if self.model not in ("point_mass", "unicycle"):
            _fail("kinematic.model", f"must be 'point_mass' or 'unicycle', got {self.model!r}")
        for name in ("w_max", "k1", "dt"):
            v = getattr(self, name)
            if not (_real(v) and math.isfinite(v) and v > 0):
                _fail(f"kinematic.{name}", f"must be > 0, got {v!r}")


@dataclass(frozen=True)
class VehicleSpec:
    """The fleet (``[vehicles]``, docs/cooperative.md). Vehicle i also starts raised by
    i * altitude_step; a dropped vehicle's camera fails and it leaves the ring."""

    count: int = field(
        default=1,
        metadata=params.key("", "number of quadrotors in the world (1: a single vehicle)"),
    )
    altitude_step: float = field(
        default=10.0,
        metadata=params.key("m", "vehicle i flies altitude (2-D) / height (3-D) + i * step"),
    )
    start_offset: tuple[float, float, float] = field(
        default=(0.0, -150.0, 0.0),
        metadata=params.key("m, world ENU", "vehicle i starts at uav.position + i * offset"),
    )
    drop_index: int = field(
        default=-1,
        metadata=params.key("", "vehicle whose camera fails and leaves the ring (-1: none)"),
    )
    drop_time: float = field(
        default=math.inf, metadata=params.key("s", "when vehicles.drop_index drops out")
    )

    def __post_init__(self) -> None:
        n = self.count
        if isinstance(n, bool) or not isinstance(n, int) or not (1 <= n <= 16):
            _fail("vehicles.count", f"must be an integer in [1, 16], got {n!r}")
        if not (_real(self.altitude_step) and math.isfinite(self.altitude_step)
                and self.altitude_step >= 0):  # fmt: skip
            _fail("vehicles.altitude_step", f"must be >= 0 m, got {self.altitude_step!r}")
        if not all(_real(x) and math.isfinite(x) for x in self.start_offset):
            _fail("vehicles.start_offset", f"must be finite, got {self.start_offset!r}")
        d = self.drop_index
        if isinstance(d, bool) or not isinstance(d, int) or not (-1 <= d < n):
            _fail("vehicles.drop_index", f"must be -1 (none) or in [0, {n - 1}], got {d!r}")
        if not (_real(self.drop_time) and self.drop_time > 0):  # inf: never
            _fail("vehicles.drop_time", f"must be > 0 s, got {self.drop_time!r}")


@dataclass(frozen=True)
class CoopSpec:
    """Cooperation of a fleet (``[coop]``, vehicles.count > 1; docs/cooperative.md).

    The speed law: v_i = sat(v0 + gain (e_i - e_{i-1})) within v0 (1 +- speed_band), e_i the
    orbit-phase error. ``ci`` fusion: covariance intersection of the vehicles' estimates.
    """

    spacing: str | float = field(
        default="equal",
        metadata=params.key("rad", "'equal' (2 pi / N) or the orbit-phase gap between neighbours"),
    )
    gain: float = field(
        default=4.0,
        metadata=params.key("m/s per rad", "speed per phase-gap error, v = v0 + k (e_i - e_i-1)"),
    )
    speed_band: float = field(default=0.2, metadata=params.key("-", "speeds within v0 (1 +- band)"))
    fusion: str = field(
        default="none",
        metadata=params.key("", "'none' (own EKF each), 'central' (one EKF, all detections), 'ci'"),
    )
    comm_rate_hz: float = field(
        default=10.0, metadata=params.key("Hz", "rate of coordination and fusion messages")
    )
    latency_s: float = field(default=0.1, metadata=params.key("s", "latency of every message"))
    loss_probability: float = field(
        default=0.0, metadata=params.key("-", "probability that a message is lost")
    )
    min_separation: float = field(
        default=5.0, metadata=params.key("m", "runs whose vehicles come closer are flagged")
    )

    def __post_init__(self) -> None:
        sp = self.spacing
        if isinstance(sp, str):
            if sp != "equal":
                _fail("coop.spacing", f'must be "equal" or a number of radians, got {sp!r}')
        elif not (_real(sp) and math.isfinite(sp) and sp > 0):
            _fail("coop.spacing", f"must be > 0 rad, got {sp!r}")
        for name in ("gain", "comm_rate_hz"):
            x = getattr(self, name)
            if not (_real(x) and math.isfinite(x) and x > 0):
                _fail(f"coop.{name}", f"must be > 0, got {x!r}")
        if not (_real(self.speed_band) and 0.0 < self.speed_band < 1.0):
            _fail("coop.speed_band", f"must be in (0, 1), got {self.speed_band!r}")
        if self.fusion not in ("none", "central", "ci"):
            _fail("coop.fusion", f"must be 'none', 'central' or 'ci', got {self.fusion!r}")
        if not (_real(self.latency_s) and math.isfinite(self.latency_s) and self.latency_s >= 0):
            _fail("coop.latency_s", f"must be >= 0 s, got {self.latency_s!r}")
        if not (_real(self.loss_probability) and 0.0 <= self.loss_probability < 1.0):
            _fail("coop.loss_probability", f"must be in [0, 1), got {self.loss_probability!r}")
        m = self.min_separation
        if not (_real(m) and math.isfinite(m) and m >= 0):
            _fail("coop.min_separation", f"must be >= 0 m, got {m!r}")


@dataclass(frozen=True)
class OutputSpec:
    """What a run writes besides its log (``[output]``)."""

    log_hz: float = field(
        default=25.0, metadata=params.key("Hz", "log rate (a whole divisor of the physics rate)")
    )
    video: bool = field(default=False, metadata=params.key("", "render a composite mp4"))
    plots: bool = field(default=False, metadata=params.key("", "write the figure set"))
    video_fps: float = field(default=20.0, metadata=params.key("Hz", "video frame rate"))
    time_lapse: float = field(
        default=8.0, metadata=params.key("-", "simulated seconds per video second")
    )
    video_width: int = field(default=960, metadata=params.key("px", "video width (even)"))
    video_height: int = field(default=360, metadata=params.key("px", "video height (even)"))
    video_vehicle: int = field(
        default=0, metadata=params.key("", "the fleet vehicle the chase and onboard views follow")
    )

    def __post_init__(self) -> None:
        for name in ("log_hz", "video_fps", "time_lapse"):
            v = getattr(self, name)
            if not (_real(v) and math.isfinite(v) and v > 0):
                _fail(f"output.{name}", f"must be > 0, got {v!r}")
        for name in ("video_width", "video_height"):
            v = getattr(self, name)
            if not (_real(v) and 16 <= v <= 4096) or v % 2:
                _fail(
                    f"output.{name}", f"must be an even number of pixels in [16, 4096], got {v!r}"
                )


@dataclass(frozen=True)
class Scenario:
    """A complete run description: the top-level keys and one field per section; every
    key's unit and meaning are its field's declaration (docs/scenario-keys.md)."""

    name: str = field(
        default="custom",
        metadata=params.key("", "scenario name (default output folder, plot titles)"),
    )
    description: str = field(default="", metadata=params.key("", "one-line description"))
    duration: float = field(default=400.0, metadata=params.key("s", "simulated time"))
    seed: int = field(
        default=0,
        metadata=params.key("", "random seed: the same seed gives the same run, bit for bit"),
    )
    model: str = field(
        default="6dof",
        metadata=params.key("", "'6dof' (MuJoCo quadrotor) or 'kinematic' (the paper's models)"),
    )
    realism: str = field(
        default="paper",
        metadata=params.key(
            "", "'paper' (as written) or 'real' (every real-vehicle model on; config/realism.py)"
        ),
    )
    uav: UavSpec = field(default_factory=UavSpec)
    guidance: GuidanceParams = field(default_factory=GuidanceParams)
    control: ControlParams = field(default_factory=ControlParams)
    target: TargetSpec = field(default_factory=TargetSpec)
    camera: CameraParams = field(default_factory=CameraParams)
    ekf: EKFParams = field(default_factory=EKFParams)
    initiation: InitiationParams = field(default_factory=InitiationParams)
    search: SearchParams = field(default_factory=SearchParams)
    estimation: EstimationSpec = field(default_factory=EstimationSpec)
    sensors: SensorsSpec = field(default_factory=SensorsSpec)
    navigation: NavigationSpec = field(default_factory=NavigationSpec)
    wind: WindSpec = field(default_factory=WindSpec)
    wind_observer: WindObserverSpec = field(default_factory=WindObserverSpec)
    world: WorldSpec = field(default_factory=WorldSpec)
    rotors: RotorsSpec = field(default_factory=RotorsSpec)
    kinematic: KinematicSpec = field(default_factory=KinematicSpec)
    output: OutputSpec = field(default_factory=OutputSpec)
    vehicles: VehicleSpec = field(default_factory=VehicleSpec)
    coop: CoopSpec = field(default_factory=CoopSpec)
    failsafe: FailsafeSpec = field(default_factory=FailsafeSpec)
    faults: tuple[FaultSpec, ...] = field(
        default=(),
        metadata=params.key(
            "", "faults in flight: [[faults]] tables, one per fault (docs/faults.md)"
        ),  # fmt: skip
    )
    traffic: tuple[CarSpec, ...] = field(
        default=(),
        metadata=params.key(
            "",
            "cars besides the target: [[traffic]] tables, one per car, added to the "
            "scene's own (docs/vision.md, Traffic)",
        ),  # fmt: skip
    )

    def __post_init__(self) -> None:
        _check(self)

    def ekf_params(self) -> EKFParams:
        """The target EKF's parameters (``[ekf]``), an unset measurement noise filled in
        with the detector's own (``[camera]``: the model detector's keys, the rendered
        one's measured figures at its render size)."""
        return self.ekf.resolved(self.camera)


def _real(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _fail(path: str, msg: str) -> typing.NoReturn:
    raise ScenarioError(f"{path}: {msg}")


def _check(s: Scenario) -> None:
    """Cross-field checks that no single section can make."""
    if not (isinstance(s.duration, (int, float)) and math.isfinite(s.duration) and s.duration > 0):
        _fail("duration", f"must be > 0 s, got {s.duration!r}")
    if isinstance(s.seed, bool) or not isinstance(s.seed, int) or s.seed < 0:
        _fail("seed", f"must be an integer >= 0, got {s.seed!r}")
    if s.model not in ("6dof", "kinematic"):
        _fail("model", f"must be '6dof' or 'kinematic', got {s.model!r}")
    if s.realism not in REALISMS:
        _fail("realism", f"must be one of {', '.join(map(repr, REALISMS))}, got {s.realism!r}")
    _check_faults(s)
    if s.traffic and s.model != "6dof":
        _fail("traffic", f"cars are bodies of the MuJoCo world: need model = '6dof', "
                         f"got {s.model!r}")  # fmt: skip
    if s.target.profile not in TARGET_PROFILES:
        _fail(
            "target.profile",
            f"must be one of {', '.join(TARGET_PROFILES)}, got {s.target.profile!r}",
        )
    vt = s.target.max_speed(s.duration)
    if vt >= s.guidance.speed:
        _fail(
            "target.speed",
            f"target speed {vt:.6g} m/s must be below guidance.speed {s.guidance.speed:.6g} m/s "
            "(eq. 29 has no positive root otherwise)",
        )
    if s.ekf.dim != s.guidance.dimension:
        _fail(
            "ekf.dim",
            f"must equal guidance.dimension ({s.guidance.dimension}): a {s.ekf.dim}-D filter "
            f"cannot serve {s.guidance.dimension}-D guidance, got {s.ekf.dim}",
        )
    if s.camera.detector == "rendered" and s.model == "kinematic":
        _fail(
            "camera.detector", "'rendered' needs model = '6dof' (the kinematic model has no camera)"
        )
    if s.camera.detector == "rendered" and s.camera.finder == "learned":
        _check_finder(s.camera)
    if s.ekf.pose_model == "navigator" and s.navigation.source != "estimate":
        _fail(
            "ekf.pose_model",
            "'navigator' needs navigation.source = 'estimate' (the detections carry its "
            f"error model), got navigation.source = {s.navigation.source!r}",
        )
    _warn_unmodelled_pose(s)
    _warn_envelope(s)
    _warn_target_class(s)
    if s.search.enabled and s.search.max_radius_m < s.guidance.radius:
        _fail(
            "search.max_radius_m",
            f"must be >= guidance.radius = {s.guidance.radius!r} m, got {s.search.max_radius_m!r}",
        )
    if (s.search.enabled or s.initiation.enabled) and s.estimation.source != "ekf":
        key = "search.enabled" if s.search.enabled else "initiation.enabled"
        _fail(key, "needs estimation.source = 'ekf' (a truth-fed run never loses the target)")
    _check_fleet(s, vt)
    o = s.output
    if not (0 <= o.video_vehicle < s.vehicles.count) or isinstance(o.video_vehicle, bool):
        _fail(
            "output.video_vehicle",
            f"must be a vehicle index in [0, vehicles.count = {s.vehicles.count}), "
            f"got {o.video_vehicle!r}",
        )
    if s.uav.position[2] <= 0:
        _fail(
            "uav.position", f"the UAV must start above the ground (z > 0), got {s.uav.position!r}"
        )


def _warn_target_class(s: Scenario) -> None:
    """A ScenarioWarning when the target drives faster than the loss handling's speed
    figures: ``initiation.max_speed_m_s`` (the fastest plausible target: the initiation
    refuses its chains as too fast) and ``search.grow_m_s`` (the search region's growth: it
    is outrun). The vision audit's 8 m/s car was lost for good on the defaults (6 and 4
    m/s) with no word. Growing the search at the class's top speed by default was measured
    and not taken: on lost-and-found (4 m/s) it slowed the reacquisition from ~13 to ~43 s
    (a spiral over a region growing 1.5x faster) and lost 2 of 20 seeds."""
    if not (s.initiation.enabled or s.search.enabled):
        return
    vt = s.target.max_speed(s.duration)
    slow = []
    if s.initiation.enabled and vt > s.initiation.max_speed_m_s:
        slow.append(f"initiation.max_speed_m_s = {s.initiation.max_speed_m_s!r}")
    if s.search.enabled and vt > s.search.grow_m_s:
        slow.append(f"search.grow_m_s = {s.search.grow_m_s!r}")
    if slow:
        warnings.warn(
            f"target: it reaches {vt:.3g} m/s, faster than {' and '.join(slow)}: a lost track "
            "is not found again; raise them to the target's top speed",
            ScenarioWarning,
            stacklevel=3,
        )


def _warn_envelope(s: Scenario) -> None:
    """A ScenarioWarning when the orbit's airspeed (``guidance.speed`` plus the mean wind at
    the flight altitude) exceeds what the vehicle holds on its rotor model
    (:data:`standoff_mj.config.envelope.ENVELOPES`, flown by benchmarks/envelope.py): the
    vehicle then flies slower than eq. 29's correction assumes and the standoff degrades
    (paper-2d-moving-real on the rotor-speed model in a 4.2 m/s wind: 297 s to settle, 4.1 m
    RMS)."""
    if s.model != "6dof":
        return
    name = envelope_key(s.rotors)
    env = ENVELOPES[name]
    g = s.guidance
    alt = g.altitude if g.dimension == 2 else g.height + s.target.position[2]
    # With the wind term the field flies v0 of airspeed all round (GuidanceParams.wind).
    need = g.speed if g.wind == "observer" else orbit_airspeed(g.speed, s.wind, alt)
    if need > env.airspeed_m_s:
        warnings.warn(
            f"guidance.speed: {g.speed!r} m/s plus the mean wind at {alt:.4g} m is an airspeed "
            f"of {need:.3g} m/s, above the {env.airspeed_m_s:g} m/s the vehicle holds on "
            f"the {name!r} rotor model ({env.limit}; docs/rotors-and-air.md, 'The envelope'): "
            "it will fly slower than the guidance assumes",
            ScenarioWarning,
            stacklevel=3,
        )


def _check_finder(camera) -> None:
    """The learned finder's weights exist and its runtime imports (bad input, not a crash
    half-way into a run)."""
    import importlib.util
    from pathlib import Path

    from standoff_mj.sensing.learned import default_weights

    path = Path(camera.finder_weights) if camera.finder_weights else default_weights()
    if not path.is_file():
        _fail("camera.finder_weights", f"no such ONNX file: {str(path)!r}")
    if importlib.util.find_spec("onnxruntime") is None:
        _fail(
            "camera.finder",
            "'learned' needs onnxruntime (pip install onnxruntime, or the 'learned' extra)",
        )


def _warn_unmodelled_pose(s: Scenario) -> None:
    """A ScenarioWarning when the camera's pose is wrong (a navigator's estimate, a
    misaligned gimbal) but the target filter takes it as exact (no ``ekf.pose_*`` state).

    Why it matters: the ground error of a pose error grows with range over the sine of the
    grazing angle; at 500 m from 100 m up a 3.5 mrad misalignment puts the target ~9 m off,
    while the filter's 1 px (0.4 mrad) says ~1 m, so it confirms a velocity it has not
    seen and gates the target out (coop-street-real without pose states: vehicle 0's first
    track learned -6 m/s from 0.6 s of detections of a car driving +4 m/s, then gated every
    later one out)."""
    if s.estimation.source != "ekf" or s.ekf.pose_states:
        return
    why = []
    if s.navigation.source == "estimate":
        why.append("navigation.source = 'estimate' (the navigator's position and attitude errors)")
    if s.sensors.gimbal.misalignment_rad > 0.0:
        why.append(f"sensors.gimbal.misalignment_rad = {s.sensors.gimbal.misalignment_rad!r}")
    if why:
        warnings.warn(
            f"ekf: the camera pose is not exact ({'; '.join(why)}) but every ekf.pose_* is 0, "
            "so the target filter takes it as exact and becomes overconfident at range; set "
            "ekf.pose_model = 'navigator' and the pose_* figures as paper-2d-moving-real does "
            "(docs/sensors-and-navigation.md)",
            ScenarioWarning,
            stacklevel=3,
        )


def _check_faults(s: Scenario) -> None:
    """``[[faults]]`` against the rest: a vehicle that exists, a 6-DOF run, the block the
    fault breaks flown (a camera, a navigator)."""
    n = s.vehicles.count
    for i, f in enumerate(s.faults):
        p = f"faults.{i}"
        if f.vehicle >= n:
            _fail(f"{p}.vehicle", f"vehicle {f.vehicle} does not exist (vehicles.count = {n})")
        if s.model != "6dof":
            _fail(f"{p}.kind", f"{f.kind}: faults need the 6-DOF model, got model {s.model!r}")
        if f.start >= s.duration:
            _fail(f"{p}.start", f"{f.start!r} s is not before the run's end "
                                f"(duration = {s.duration!r} s)")  # fmt: skip
        if f.kind.startswith(("gnss", "imu", "mag")) and s.navigation.source != "estimate":
            _fail(f"{p}.kind", f"{f.kind} needs a navigator: set navigation.source = "
                               "'estimate' (the vehicle flies on the truth otherwise)")  # fmt: skip
        if f.kind == "wind_gust" and n > 1 and f.vehicle != -1:
            _fail(f"{p}.vehicle", "a wind_gust hits every vehicle (the wind is one field): "
                                  "set vehicle = -1")  # fmt: skip
        if f.kind.startswith("link") and n < 2:
            _fail(f"{p}.kind", f"{f.kind} is a fleet's fault: needs vehicles.count >= 2")
        if f.kind == "battery_low" and s.rotors.thrust_map != "esc":
            _fail(f"{p}.kind", "battery_low needs the battery: rotors.model = 'speed' and "
                               "rotors.thrust_map = 'esc'")  # fmt: skip
        if f.kind.startswith(("camera", "gimbal")) and s.estimation.source == "truth":
            _fail(f"{p}.kind", f"{f.kind} needs the camera: estimation.source = 'truth' "
                               "flies no camera")  # fmt: skip


def _check_fleet(s: Scenario, vt: float) -> None:
    """The ``[vehicles]`` and ``[coop]`` rules that involve other sections."""
    v, c = s.vehicles, s.coop
    n = v.count
    if not isinstance(c.spacing, str) and (n - 1) * c.spacing >= 2.0 * math.pi:
        _fail(
            "coop.spacing",
            f"{c.spacing!r} rad cannot fit {n} vehicles on the circle ((count - 1) * spacing = "
            f"{(n - 1) * c.spacing:.4g} rad must be below 2 pi)",
        )
    if n > 1 and s.guidance.speed * (1.0 - c.speed_band) <= vt:
        _fail(
            "coop.speed_band",
            f"{c.speed_band!r} lets the speed fall to {s.guidance.speed * (1 - c.speed_band):.6g}"
            f" m/s, at or below the target's {vt:.6g} m/s (eq. 29 has no root there)",
        )
    if n > 1 and s.model == "6dof" and s.estimation.source != "ekf" and c.fusion != "none":
        _fail("coop.fusion", "fuses camera estimates: needs estimation.source = 'ekf'")


# ----------------------------------------------------------------------------- mapping
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _coerce(path: str, typ, value):
    """Check/convert one TOML value to the field type ``typ``; raise naming ``path``."""
    origin = typing.get_origin(typ)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(typ) if a is not type(None)]
        if len(args) == 1:  # ``X | None``: a key that may be unset
            return _coerce(path, args[0], value)
        # e.g. coop.spacing: str | float, a word or a number.
        if isinstance(value, str) and str in args:
            return value
        if float in args and isinstance(value, (int, float)) and not isinstance(value, bool):
            return _coerce(path, float, value)
        names = " or ".join("a string" if a is str else "a number" for a in args)
        _fail(path, f"must be {names}, got {type(value).__name__} {value!r}")
    if dataclasses.is_dataclass(typ):
        if not isinstance(value, dict):
            _fail(path, f"must be a table, got {type(value).__name__} {value!r}")
        return from_dict(typ, value, path)
    if origin is tuple and len(typing.get_args(typ)) == 2 and typing.get_args(typ)[1] is ...:
        item = typing.get_args(typ)[0]  # a list of tables ([[faults]])
        if not isinstance(value, (list, tuple)):
            _fail(path, f"must be a list of tables, got {type(value).__name__} {value!r}")
        return tuple(_coerce(f"{path}.{i}", item, v) for i, v in enumerate(value))
    if origin is tuple:
        args = typing.get_args(typ)
        if not isinstance(value, (list, tuple)):
            _fail(path, f"must be a list of {len(args)} numbers, got {value!r}")
        if len(value) != len(args):
            _fail(path, f"must have {len(args)} elements, got {len(value)}: {value!r}")
        pairs = enumerate(zip(args, value, strict=True))
        return tuple(_coerce(f"{path}[{i}]", a, v) for i, (a, v) in pairs)
    if typ is bool:
        if not isinstance(value, bool):
            _fail(path, f"must be true or false, got {value!r}")
        return value
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            _fail(path, f"must be an integer, got {type(value).__name__} {value!r}")
        return value
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(path, f"must be a number, got {type(value).__name__} {value!r}")
        value = float(value)
        if math.isnan(value):  # inf is legal TOML and means "no limit" for some keys
            _fail(path, f"must be a number, got {value!r}")
        return value
    if typ is str:
        if not isinstance(value, str):
            _fail(path, f"must be a string, got {type(value).__name__} {value!r}")
        return value
    return value


# Keys that moved to the section of the block they wire: old path -> new path. A file or an
# override with the old one still loads, with a ScenarioWarning naming the new one.
MOVED_KEYS = {
    "control.velocity.wind_estimate": "wind_observer.source",
    "control.velocity.wind_time_constant": "wind_observer.time_constant",
}


def _moved(old: str, new: str) -> None:
    warnings.warn(f"{old} is now {new} (the old key still loads)", ScenarioWarning,
                  stacklevel=4)  # fmt: skip


def _move_keys(data: dict) -> dict:
    """``data`` (a scenario's nested dict) with :data:`MOVED_KEYS`' old keys at their new
    paths; an old and a new key both set to different values is an error naming both."""
    out = data
    for old, new in MOVED_KEYS.items():
        *po, ko = old.split(".")
        node = data
        for part in po:
            node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, dict) or ko not in node:
            continue
        if out is data:  # copy the tables on the way, never the caller's
            out = _copy_tables(data)
        src = out
        for part in po:
            src = src[part]
        value = src.pop(ko)
        *pn, kn = new.split(".")
        dst = out
        for part in pn:
            sub = dst.setdefault(part, {})
            if not isinstance(sub, dict):
                _fail(part, f"must be a table, got {type(sub).__name__} {sub!r}")
            dst = sub
        if kn in dst and dst[kn] != value:
            _fail(old, f"{value!r} and {new} = {dst[kn]!r} both set (the key moved to {new})")
        dst[kn] = value
        _moved(old, new)
    return out


def _copy_tables(d):
    return {k: _copy_tables(v) for k, v in d.items()} if isinstance(d, dict) else d


def _put(data: dict, key: str, value: object, keep: bool) -> None:
    """Set the dotted ``key`` of the nested dict ``data`` to ``value`` (``keep``: only where
    it is not set), making its sections; a section that is not a table is left for
    from_dict to name."""
    *head, last = key.split(".")
    node = data
    for part in head:
        if not isinstance(node.get(part, {}), dict):
            return
        node = node.setdefault(part, {})
    if keep:
        node.setdefault(last, value)
    else:
        node[last] = value


def _with_realism(data: dict) -> dict:
    """``data`` with :data:`~standoff_mj.config.realism.REAL`'s keys filled in where it
    sets ``realism = "real"`` and does not name them itself."""
    if data.get("realism") != "real":
        return data
    out = _copy_tables(data)
    for key, (value, _why) in REAL.items():
        _put(out, key, value, keep=True)
    return out


def _realism_defaults() -> dict[str, object]:
    """:data:`REAL`'s keys at their defaults (what ``realism = "paper"`` puts back)."""
    d = to_dict(Scenario())
    out = {}
    for key in REAL:
        node = d
        for part in key.split("."):
            node = node[part]
        out[key] = node
    return out


def from_dict(cls, data: dict, path: str = ""):
    """Build the dataclass ``cls`` from a nested dict, rejecting unknown keys."""
    if cls is Scenario:
        data = _with_realism(_move_keys(data))
    if cls is TargetSpec:
        return TargetSpec.from_flat(data, _coerce, _fail, path)
    if cls is SensorsSpec:
        # The profile's figures, then the keys the file names.
        name = data.get("profile", SensorsSpec.profile)
        try:
            base = profile(name)
        except ValueError as exc:
            _fail(f"{path}.profile", str(exc).removeprefix("sensors.profile "))
        return _overlay(base, {k: v for k, v in data.items() if k != "profile"}, path)
    if cls is Scenario and isinstance(data.get("ekf"), dict) and "dim" not in data["ekf"]:
        # ekf.dim follows guidance.dimension unless set.
        g = data.get("guidance")
        dim = g.get("dimension", 2) if isinstance(g, dict) else 2
        data = {**data, "ekf": {**data["ekf"], "dim": dim}}
    elif cls is Scenario and "ekf" not in data:
        g = data.get("guidance")
        dim = g.get("dimension", 2) if isinstance(g, dict) else 2
        data = {**data, "ekf": {"dim": dim}}
    hints = _hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    kwargs = {}
    for key, value in data.items():
        kp = f"{path}.{key}" if path else key
        if key not in names:
            _fail(kp, f"unknown key (allowed here: {', '.join(names)})")
        kwargs[key] = _coerce(kp, hints[key], value)
    try:
        return cls(**kwargs)
    except ScenarioError:
        raise
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        if path and msg.startswith(f"{path}."):  # already names the key path
            raise ScenarioError(msg) from None
        if getattr(exc, "key", None) in names:  # names its own key (CarSpecError)
            _fail(f"{path}.{exc.key}" if path else exc.key, exc.msg)
        _fail(path or cls.__name__, msg)


def _overlay(base, data: dict, path: str):
    """``base`` (a dataclass instance) with the keys of ``data`` replaced, recursively."""
    hints = _hints(type(base))
    names = [f.name for f in dataclasses.fields(base) if f.init]
    changes = {}
    for key, value in data.items():
        kp = f"{path}.{key}"
        if key not in names:
            _fail(kp, f"unknown key (allowed here: {', '.join(names)})")
        sub = getattr(base, key)
        if dataclasses.is_dataclass(sub):
            if not isinstance(value, dict):
                _fail(kp, f"must be a table, got {type(value).__name__} {value!r}")
            changes[key] = _overlay(sub, value, kp)
        else:
            changes[key] = _coerce(kp, hints[key], value)
    try:
        return dataclasses.replace(base, **changes)
    except (ValueError, TypeError) as exc:
        # "GyroSpec.noise_density must be ..." -> "sensors.gyro.noise_density: must be ..."
        owner, _, rest = str(exc).partition(" ")
        field_name = owner.rpartition(".")[2]
        if field_name in names:
            _fail(f"{path}.{field_name}", rest)
        _fail(path, str(exc))


def to_dict(obj) -> dict:
    """Nested plain dict of a scenario (tuples as lists), the inverse of :func:`from_dict`.

    ``[target]`` is flat (profile, its fields, cue_error); ``ekf.dim`` is left out while it
    equals ``guidance.dimension`` (so it keeps following it).
    """
    if isinstance(obj, TargetSpec):
        return obj.to_flat()
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if v is None:
            continue  # an unset optional key (TOML has no null): it keeps its default
        if dataclasses.is_dataclass(v):
            out[f.name] = to_dict(v)
        elif isinstance(v, tuple) and v and dataclasses.is_dataclass(v[0]):
            out[f.name] = [to_dict(x) for x in v]  # a list of tables
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    if isinstance(obj, Scenario) and obj.ekf.dim == obj.guidance.dimension:
        del out["ekf"]["dim"]
    return out


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # repr round-trips a float exactly
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):  # tuples: the items of a list of vectors
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def to_toml(s: Scenario, comments: bool = False) -> str:
    """The fully resolved scenario as TOML text (reads back to an equal scenario).

    comments: end every line with ``# [unit] meaning`` (:mod:`standoff_mj.config.keys`).
    """
    from standoff_mj.config.keys import comment

    lines: list[str] = []

    def is_tables(v) -> bool:
        return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)

    def table(d: dict, prefix: str) -> None:
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict) and not is_tables(v)}
        subs = {k: v for k, v in d.items() if isinstance(v, dict)}
        arrays = {k: v for k, v in d.items() if is_tables(v)}
        if prefix:
            lines.append(f"\n[{prefix}]")
        for k, v in scalars.items():
            line = f"{k} = {_toml_value(v)}"
            c = comment(f"{prefix}.{k}" if prefix else k) if comments else ""
            lines.append(f"{line}  {c}" if c else line)
        if comments and prefix == "ekf" and "dim" not in scalars:
            lines.append(f"# dim = ...  {comment('ekf.dim')}")
        if comments and prefix == "rotors":
            for k in ("tau_up", "tau_down", "thrust_model_factor"):
                if k not in scalars:
                    lines.append(f"# {k} = ...  {comment('rotors.' + k)}")
        for k, v in subs.items():
            table(v, f"{prefix}.{k}" if prefix else k)
        for k, items in arrays.items():  # [[faults]]: after every table
            for item in items:
                lines.append(f"\n[[{k}]]")
                for kk, vv in item.items():
                    line = f"{kk} = {_toml_value(vv)}"
                    c = comment(f"{k}[].{kk}") if comments else ""
                    lines.append(f"{line}  {c}" if c else line)

    table(to_dict(s), "")
    return "\n".join(lines).lstrip("\n") + "\n"


def parse_toml(text: str, source: str = "<string>") -> Scenario:
    """Parse scenario TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from exc
    return from_dict(Scenario, data)


def list_presets() -> list[str]:
    """Names of the scenarios shipped with the package."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name, or a TOML file by path."""
    p = Path(name_or_path)
    if not p.suffix and (SCENARIO_DIR / f"{name_or_path}.toml").is_file():
        p = SCENARIO_DIR / f"{name_or_path}.toml"
    if not p.is_file():
        raise ScenarioError(
            f"scenario {str(name_or_path)!r}: no such file or preset "
            f"(presets: {', '.join(list_presets())})"
        )
    return parse_toml(p.read_text(), str(p))


_UNSET_OK = ("ekf.dim",)  # follows guidance.dimension; fields defaulting to None: derived
_FAULT_KEYS = tuple(f.name for f in dataclasses.fields(FaultSpec))
_LISTS = {"faults": _FAULT_KEYS, "traffic": tuple(f.name for f in dataclasses.fields(CarSpec))}


def may_be_unset(key: str) -> bool:
    """True for a key path a scenario's dict may leave out and ``--set``/``--grid`` may still
    set: ``[target]``'s keys (the profile judges them), ``ekf.dim`` and the optional (unset)
    keys."""
    parts = key.split(".")
    if parts[0] in _LISTS and len(parts) == 3 and parts[1].isdigit():
        return parts[2] in _LISTS[parts[0]]  # an entry's key it leaves at its default
    return (parts[0] == "target" and len(parts) == 2) or key in _UNSET_OK or _unset_default(parts)


def _unset_default(parts: list[str]) -> bool:
    """Whether the key path names a field whose default is None (left out of the dict)."""
    cls = Scenario
    for i, part in enumerate(parts):
        if not dataclasses.is_dataclass(cls):
            return False
        f = {x.name: x for x in dataclasses.fields(cls)}.get(part)
        if f is None:
            return False
        if i == len(parts) - 1:
            return f.default is None
        cls = _hints(cls)[part]
    return False


def apply_overrides(
    s: Scenario, overrides: typing.Iterable[str], label: str = "override"
) -> Scenario:
    """Apply ``key.path=value`` strings (values parsed as TOML: 3, 2.5, true, [0, 5, 0], "x").

    ``label`` names them in errors: ``override`` from Python (``load_scenario``), ``--set``
    from the command line.
    """
    data = to_dict(s)
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"{label} {item!r}: expected key.path=value")
        key, raw = item.split("=", 1)
        key = key.strip()
        if key in MOVED_KEYS:
            _moved(key, MOVED_KEYS[key])
            key = MOVED_KEYS[key]
        if not key or any(not part for part in key.split(".")):
            raise ScenarioError(f"{label} {item!r}: malformed key path {key!r}")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()  # a bare word: keep it as a string and let type checks judge
        node = data
        parts = key.split(".")
        for i, part in enumerate(parts[:-1]):
            if isinstance(node, list):  # faults.0.start: an index into a list of tables
                if not part.isdigit() or int(part) >= len(node):
                    raise ScenarioError(f"{'.'.join(parts[: i + 1])}: no such entry in "
                                        f"{label} {item!r} ({len(node)} entries)")  # fmt: skip
                node = node[int(part)]
                continue
            if part in _LISTS and i == 0 and part not in node:
                node[part] = []
            if not isinstance(node.get(part), (dict, list)):
                raise ScenarioError(
                    f"{'.'.join(parts[: i + 1])}: unknown section in {label} {item!r}"
                )
            node = node[part]
        if isinstance(node, list):
            raise ScenarioError(f"{key}: a list of tables; set one entry's key, e.g. "
                                f"{key}.0.start, or {key} = [{{...}}]")  # fmt: skip
        if parts[-1] not in node and not may_be_unset(key):
            raise ScenarioError(
                f"{key}: unknown key in {label} {item!r} (allowed here: {', '.join(node)})"
            )
        if key == "realism" and value != node.get("realism") and value in REALISMS:
            # Every REAL key to its realism's value (later items of the list still win).
            table = {k: v for k, (v, _) in REAL.items()} if value == "real" else _realism_defaults()
            for k, v in table.items():
                if k == "sensors.profile":  # the profile's figures, as for --set below
                    data["sensors"] = to_dict(profile(v))
                else:
                    _put(data, k, v, keep=False)
        if key == "sensors.profile" and value != node.get("profile"):
            # Another profile: its figures, not the old profile's.
            try:
                node = data["sensors"] = to_dict(profile(value))
            except ValueError:
                node = data["sensors"] = {"profile": value}  # from_dict names the key
        if key == "target.profile" and value != node.get("profile"):
            # Another profile: keep what all profiles share, drop the old one's fields.
            node = data["target"] = {
                k: v for k, v in node.items() if k in ("profile", "position", "cue_error")
            }
        node[parts[-1]] = value
    return from_dict(Scenario, data)
