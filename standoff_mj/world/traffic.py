"""Traffic as scenario data (``[[traffic]]``, one table per car; docs/vision.md, "Traffic").

A :class:`CarSpec` is one car: its paint and glass colours, its size, and its motion
(parked, or moving on one of the target's profiles of :mod:`standoff_mj.world.target`).
:func:`add_cars` adds the cars to a world's ``mujoco.MjSpec`` as mocap bodies shaped like
the target car (its geoms scaled to the car's size, with the car's own materials), so the
rendered camera sees them; :func:`standoff_mj.world.scenes.load_world` calls it and
:class:`standoff_mj.world.physics.Simulation` moves them on :meth:`CarSpec.build`.

This module imports no MuJoCo at load (a scenario is parsed without it): the world
functions take the spec and model they work on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from standoff_mj.params import key

__all__ = ["MOTIONS", "CarSpecError", "CarSpec", "car_name", "target_shape", "add_cars"]

Vec = tuple[float, float, float]

# motion -> the keys it uses besides position, lane and the looks (paint, glass, size).
MOTIONS: dict[str, tuple[str, ...]] = {
    "parked": ("yaw",),
    "constant_velocity": ("velocity",),
    "stop_and_go": ("velocity", "go_duration", "stop_duration", "accel"),
    "stop_and_turn": ("velocity", "stop_distance", "stop_duration", "new_heading", "accel"),
}
# The target's profile defaults (config/target.py) for the keys a car leaves unset.
_DEFAULTS = {
    "stop_and_go": {"go_duration": 30.0, "stop_duration": 15.0, "accel": 1.0},
    "stop_and_turn": {"stop_distance": 300.0, "stop_duration": 20.0,
                      "new_heading": 0.5 * math.pi, "accel": 1.0},
}  # fmt: skip
_OPTIONAL = ("yaw", "velocity", "go_duration", "stop_duration", "accel", "stop_distance",
             "new_heading")  # fmt: skip
# A car is a road vehicle: anything longer than an articulated lorry is a typo.
_MAX_SIZE_M = 30.0


class CarSpecError(ValueError):
    """A bad ``[[traffic]]`` key; ``key`` names it, so the scenario error reads
    ``traffic.2.velocity: ...``."""

    def __init__(self, key: str, msg: str) -> None:
        super().__init__(f"{key}: {msg}")
        self.key = key
        self.msg = msg


def _vec(name: str, value, n: int = 3) -> tuple[float, ...]:
    try:
        v = tuple(float(c) for c in value)
    except (TypeError, ValueError):
        raise CarSpecError(name, f"must be a list of {n} numbers, got {value!r}") from None
    if len(v) != n or not all(math.isfinite(c) for c in v):
        raise CarSpecError(name, f"must be {n} finite numbers, got {value!r}")
    return v


@dataclass(frozen=True)
class CarSpec:
    """One car of ``[[traffic]]``: world ENU [m, m/s, rad]; colours RGB in [0, 1]."""

    motion: str = field(
        default="parked",
        metadata=key("", "how it moves: " + ", ".join(MOTIONS) + " (the target's profiles)"),
    )
    position: Vec = field(
        default=(0.0, 0.0, 0.0),
        metadata=key("m, world ENU", "parked: where it stands; moving: where it is at t = 0"),
    )
    yaw: float | None = field(
        default=None, metadata=key("rad", "parked: its heading, from +x towards +y (unset: 0)")
    )
    velocity: Vec | None = field(
        default=None,
        metadata=key(
            "m/s, world ENU",
            "moving: its velocity (horizontal; the stop profiles: its norm the cruise speed, "
            "its direction the heading)",
        ),
    )
    go_duration: float | None = field(
        default=None, metadata=key("s", "stop_and_go: moving time per cycle (unset: 30)")
    )
    stop_duration: float | None = field(
        default=None,
        metadata=key("s", "stop_and_go: standstill per cycle (15); stop_and_turn: once (20)"),
    )
    accel: float | None = field(
        default=None, metadata=key("m/s^2", "stop profiles: braking and pull-away (unset: 1)")
    )
    stop_distance: float | None = field(
        default=None, metadata=key("m", "stop_and_turn: distance to the stop point (unset: 300)")
    )
    new_heading: float | None = field(
        default=None, metadata=key("rad", "stop_and_turn: heading after the stop (unset: pi/2)")
    )
    lane: float = field(
        default=0.0,
        metadata=key(
            "m",
            "lateral offset of its path from position, left of its heading (e.g. a car given "
            "the target's start and velocity with lane = 3.5 drives one lane to its left)",
        ),
    )
    paint: Vec | None = field(
        default=None, metadata=key("-", "body colour RGB in [0, 1] (unset: the target's paint)")
    )
    glass: Vec | None = field(
        default=None, metadata=key("-", "cabin colour RGB in [0, 1] (unset: the target's glass)")
    )
    size: Vec | None = field(
        default=None,
        metadata=key(
            "m", "length, width, height (unset: the target car's, 4.2 x 1.8 x 1.45 in the MJCF)"
        ),
    )

    def __post_init__(self) -> None:
        if self.motion not in MOTIONS:
            raise CarSpecError("motion", f"must be one of {', '.join(MOTIONS)}, "
                                         f"got {self.motion!r}")  # fmt: skip
        uses = MOTIONS[self.motion]
        for name in _OPTIONAL:
            if getattr(self, name) is not None and name not in uses:
                users = [m for m, keys in MOTIONS.items() if name in keys]
                raise CarSpecError(name, f"not used by motion = {self.motion!r} (its keys: "
                                         f"position, lane, {', '.join(uses)}); it is a key of "
                                         f"{', '.join(users)}")  # fmt: skip
        object.__setattr__(self, "position", _vec("position", self.position))
        for name in ("paint", "glass"):
            v = getattr(self, name)
            if v is not None:
                v = _vec(name, v)
                if not all(0.0 <= c <= 1.0 for c in v):
                    raise CarSpecError(name, f"RGB components must be in [0, 1], got {v!r}")
                object.__setattr__(self, name, v)
        if self.size is not None:
            v = _vec("size", self.size)
            if not all(0.0 < c <= _MAX_SIZE_M for c in v):
                raise CarSpecError("size", f"length, width, height must be in (0, {_MAX_SIZE_M:g}]"
                                           f" m, got {v!r}")  # fmt: skip
            object.__setattr__(self, "size", v)
        for name in ("yaw", "new_heading", "lane"):
            v = getattr(self, name)
            if v is not None and not (_real(v) and math.isfinite(v)):
                raise CarSpecError(name, f"must be a finite number, got {v!r}")
        for name in ("go_duration", "stop_duration", "accel", "stop_distance"):
            v = getattr(self, name)
            if v is not None and not (_real(v) and math.isfinite(v) and v >= 0):
                raise CarSpecError(name, f"must be a finite number >= 0, got {v!r}")
        if self.motion != "parked":
            if self.velocity is None:
                raise CarSpecError("velocity", f"required for motion = {self.motion!r}")
            v = _vec("velocity", self.velocity)
            if v[2] != 0.0:
                raise CarSpecError("velocity", f"a car drives on the ground: its z must be 0, "
                                               f"got {v!r}")  # fmt: skip
            if self.motion != "constant_velocity" and math.hypot(v[0], v[1]) == 0.0:
                raise CarSpecError("velocity", f"{self.motion} needs a non-zero velocity (its "
                                               "direction is the heading)")  # fmt: skip
            object.__setattr__(self, "velocity", v)
        # The profile's own checks (ramps that fit, a stop beyond the braking distance).
        try:
            self.build()
        except ValueError as exc:
            owner_field = str(exc).split(" ", 1)[0]
            name = owner_field.rpartition(".")[2]
            name = {"position0_w": "position", "speed": "velocity", "heading": "velocity"}.get(
                name, name
            )
            raise CarSpecError(name if name in _OPTIONAL else "motion", str(exc)) from None

    def to_table(self) -> dict:
        """Its ``[[traffic]]`` table: the keys set (unset ones left out), vectors as lists."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is not None:
                out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @property
    def heading(self) -> float:
        """Its heading at t = 0 [rad, from +x towards +y]: the yaw parked, else the velocity's."""
        if self.motion == "parked":
            return float(self.yaw or 0.0)
        v = self.velocity
        return math.atan2(v[1], v[0]) if v is not None else 0.0

    def _get(self, name: str) -> float:
        v = getattr(self, name)
        return float(_DEFAULTS[self.motion][name] if v is None else v)

    def build(self):
        """Its motion: a profile of :mod:`standoff_mj.world.target` (``state(t)``: body origin
        on the ground [m, world ENU], heading [rad]), the lane offset applied."""
        from standoff_mj.world import target as tg

        h = self.heading
        p = self.position
        # Left of the heading: (-sin h, cos h).
        p0 = (p[0] - self.lane * math.sin(h), p[1] + self.lane * math.cos(h), p[2])
        if self.motion == "parked":
            return tg.Stationary(p0, h)
        v = self.velocity
        if self.motion == "constant_velocity":
            return tg.ConstantVelocity(p0, v)
        speed = math.hypot(v[0], v[1])
        if self.motion == "stop_and_go":
            g = self._get
            return tg.StopAndGo(p0, h, speed, g("go_duration"), g("stop_duration"), g("accel"))
        g = self._get
        return tg.StopAndTurn(p0, h, speed, g("stop_distance"), g("stop_duration"),
                              g("new_heading"), g("accel"))  # fmt: skip


def _real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def car_name(i: int) -> str:
    """The MJCF body name of ``[[traffic]]`` entry ``i``: ``traffic{i}`` (materials
    ``traffic{i}_paint`` / ``_glass``)."""
    return f"traffic{i}"


def _target_geoms(model, target_body: str = "target"):
    """The target car's geoms of a compiled ``model``: ``[(type, pos, quat, size, material
    name)]`` in the body frame (orientation resolved by the compiler)."""
    import mujoco

    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, target_body)
    if b < 0:
        raise ValueError(f"model has no body named {target_body!r} (the car traffic copies)")
    out = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != b:
            continue
        mat = int(model.geom_matid[g])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MATERIAL, mat) if mat >= 0 else ""
        out.append((int(model.geom_type[g]), model.geom_pos[g].copy(), model.geom_quat[g].copy(),
                    model.geom_size[g].copy(), name))  # fmt: skip
    return out


def _material_of(model, geom: str, default: str) -> str:
    import mujoco

    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, geom)
    if g < 0 or model.geom_matid[g] < 0:
        return default
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MATERIAL, int(model.geom_matid[g]))


def target_shape(model, target_body: str = "target") -> Vec:
    """Length, width, height [m] of the target car of a compiled ``model``: the extent of its
    boxes (body and cabin; the wheels stick out 0.12 m a side) in the body frame, from the
    ground (z = 0) up: 4.2, 1.8, 1.45 for ``models/world.xml``'s car."""
    import mujoco
    import numpy as np

    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for typ, pos, quat, size, _ in _target_geoms(model, target_body):
        if typ != mujoco.mjtGeom.mjGEOM_BOX:
            continue
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, quat)
        half = np.abs(R.reshape(3, 3)) @ size
        lo = np.minimum(lo, pos - half)
        hi = np.maximum(hi, pos + half)
    if not np.all(np.isfinite(hi)):
        raise ValueError(f"body {target_body!r} has no box geoms to take the car's size from")
    return (float(hi[0] - lo[0]), float(hi[1] - lo[1]), float(hi[2]))


def add_cars(spec, model, cars, target_body: str = "target") -> list[str]:
    """Add ``cars`` (:class:`CarSpec`) to ``spec`` (a ``mujoco.MjSpec`` of a world whose
    compiled form is ``model``) as mocap bodies ``traffic{i}`` at their t = 0 pose: each a
    copy of the target car's geoms (``model``'s ``target_body``) scaled per axis to the car's
    size, the paint geoms with the car's paint, the glass with its glass (own materials;
    the target's materials where unset), other materials (tyres) kept; no contacts (as all
    scenery: the flight physics is that of the scene without them). Returns the body
    names."""
    import mujoco
    import numpy as np

    geoms = _target_geoms(model, target_body)
    base = np.array(target_shape(model, target_body))
    # The materials the colour detector reads as the target's (sensing/detector.py).
    paint_mat = _material_of(model, f"{target_body}_body", geoms[0][4])
    glass_mat = _material_of(model, f"{target_body}_cabin", paint_mat)
    names = []
    for i, car in enumerate(cars):
        name = car_name(i)
        mats = {}
        for role, src, rgb in (("paint", paint_mat, car.paint), ("glass", glass_mat, car.glass)):
            if rgb is None:
                mats[src] = src
            else:
                spec.add_material(name=f"{name}_{role}", rgba=[*rgb, 1.0])
                mats[src] = f"{name}_{role}"
        scale = np.ones(3) if car.size is None else np.array(car.size) / base
        st = car.build().state(0.0)
        h = st.yaw
        body = spec.worldbody.add_body(
            name=name, mocap=True, pos=list(st.position_w),
            quat=[math.cos(0.5 * h), 0.0, 0.0, math.sin(0.5 * h)],
        )  # fmt: skip
        for typ, pos, quat, size, mat in geoms:
            R = np.empty(9)
            mujoco.mju_quat2Mat(R, quat)
            # The body-axis scale seen along the geom's own axes (exact for the axis-aligned
            # and quarter-turned geoms of a car).
            ls = np.abs(R.reshape(3, 3)).T @ scale
            size = size.copy()
            if typ == mujoco.mjtGeom.mjGEOM_BOX:
                size = size * ls
            elif typ == mujoco.mjtGeom.mjGEOM_CYLINDER:
                size[0] *= scale[2]  # a wheel: its radius with the height, on the ground
                size[1] *= ls[2]
            else:
                size = size * float(np.min(ls))
            body.add_geom(
                type=mujoco.mjtGeom(typ), pos=list(pos * scale), quat=list(quat),
                size=list(size), material=mats.get(mat, mat), contype=0, conaffinity=0,
            )  # fmt: skip
        names.append(name)
    return names
