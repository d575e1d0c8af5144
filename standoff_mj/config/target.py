"""The ``[target]`` table: one profile, and only that profile's own fields.

``profile`` picks the motion; the table then holds the fields of that profile alone
(plus ``cue_error``, common to all). A field of another profile is an error naming the
profile it belongs to. Files written by ``standoff-mj show`` before profiles had tables
of their own (every field of every profile, ``speed = -1.0`` as "not set") still load
and mean the same run: those leftover fields, at their old default values, are dropped
with a warning.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from standoff_mj import params

__all__ = [
    "TARGET_PROFILES",
    "TargetSpec",
    "StationaryTarget",
    "ConstantVelocityTarget",
    "CircleTarget",
    "STurnTarget",
    "StopAndGoTarget",
    "StopAndTurnTarget",
    "RandomAccelerationTarget",
    "ScenarioWarning",
]


class ScenarioWarning(UserWarning):
    """A scenario loaded, but a key was dropped, moved or is suspicious (message names it)."""


Vec = tuple[float, float, float]

# One declaration per [target] key: the table is flat, so a key that several profiles
# share (position, speed, stop_duration ...) means one thing, written once.
_POSITION = params.key("m, world ENU", "start position (circle: the centre)")
_VELOCITY = params.key("m/s, world ENU", "velocity (constant_velocity; random: at t = 0)")
_SPEED = params.key("m/s", "speed (constant_velocity: rescales velocity)")
_HEADING = params.key("rad", "heading, from +x towards +y")
_TURN_RADIUS = params.key("m", "circle radius")
_TURN_DIRECTION = params.key("", "+1 counter-clockwise, -1 clockwise")
_AMPLITUDE = params.key("rad", "S-turn heading swing")
_PERIOD = params.key("s", "S-turn period")
_GO_DURATION = params.key("s", "moving time per stop-and-go cycle")
_STOP_DURATION = params.key("s", "standstill (stop-and-go: per cycle; stop-and-turn: once)")
_ACCEL = params.key("m/s^2", "stop-and-go ramp / stop-and-turn braking and pull-away accel")
_STOP_DISTANCE = params.key("m", "stop-and-turn: distance along heading to the stop point")
_NEW_HEADING = params.key("rad", "stop-and-turn: heading after the stop")
_INTENSITY = params.key("m^2/s^3", "random acceleration PSD per axis")
_SAMPLE_DT = params.key("s", "random acceleration sample spacing")
_NOISE_AXES = params.key("", "random acceleration on 2 (horizontal) or 3 axes")


@dataclass(frozen=True)
class StationaryTarget:
    """position [m, world ENU]: where the target stands."""

    position: Vec = field(default=(0.0, 0.0, 0.0), metadata=_POSITION)

    def build(self, rng, duration):
        from standoff_mj.world import target as tg

        return tg.Stationary(self.position)

    def max_speed(self) -> float:
        return 0.0


@dataclass(frozen=True)
class ConstantVelocityTarget:
    """position [m, world ENU] at t = 0; velocity [m/s, world ENU]. ``target.speed = V``
    (in a file or ``--set``) rescales ``velocity`` to V m/s, keeping its direction."""

    position: Vec = field(default=(0.0, 0.0, 0.0), metadata=_POSITION)
    velocity: Vec = field(default=(0.0, 0.0, 0.0), metadata=_VELOCITY)

    def build(self, rng, duration):
        from standoff_mj.world import target as tg

        return tg.ConstantVelocity(self.position, self.velocity)

    def max_speed(self) -> float:
        return math.sqrt(sum(v * v for v in self.velocity))


@dataclass(frozen=True)
class CircleTarget:
    """position: circle centre [m, world ENU]; turn_radius [m]; speed [m/s] (required);
    turn_direction: +1 counter-clockwise, -1 clockwise (seen from above)."""

    speed: float = field(metadata=_SPEED)
    position: Vec = field(default=(0.0, 0.0, 0.0), metadata=_POSITION)
    turn_radius: float = field(default=150.0, metadata=_TURN_RADIUS)
    turn_direction: int = field(default=1, metadata=_TURN_DIRECTION)

    def build(self, rng, duration):
        from standoff_mj.world import target as tg

        return tg.CircleTurn(self.position, self.turn_radius, self.speed, self.turn_direction, 0.0)

    def max_speed(self) -> float:
        return self.speed


@dataclass(frozen=True)
class STurnTarget:
    """position [m] at t = 0; speed [m/s] (required); heading: mean heading [rad];
    amplitude: heading swing [rad]; period [s] of the swing."""

    speed: float = field(metadata=_SPEED)
    position: Vec = field(default=(0.0, 0.0, 0.0), metadata=_POSITION)
    heading: float = field(default=0.0, metadata=_HEADING)
    amplitude: float = field(default=0.6, metadata=_AMPLITUDE)
    period: float = field(default=60.0, metadata=_PERIOD)

    def build(self, rng, duration):
        from standoff_mj.world import target as tg

        return tg.STurn(self.position, self.speed, self.heading, self.amplitude, self.period)

    def max_speed(self) -> float:
        return self.speed


@dataclass(frozen=True)
class StopAndGoTarget:
    """position [m] at t = 0; heading [rad]; speed: cruise speed [m/s] (required);
    go_duration, stop_duration [s] per cycle; accel: ramp acceleration [m/s^2]."""

    speed: float = field(metadata=_SPEED)
    position: Vec = field(default=(0.0, 0.0, 0.0), metadata=_POSITION)
    heading: float = field(default=0.0, metadata=_HEADING)
    go_duration: float = field(default=30.0, metadata=_GO_DURATION)
    stop_duration: float = field(default=15.0, metadata=_STOP_DURATION)
    accel: float = field(default=1.0, metadata=_ACCEL)

    def build(self, rng, duration):
        from standoff_mj.world import target as tg

        return tg.StopAndGo(
            self.position, self.heading, self.speed, self.go_duration, self.stop_duration,
            self.accel,
        )  # fmt: skip

    def max_speed(self) -> float:
        return self.speed


@dataclass(frozen=True)
class StopAndTurnTarget:
    """position [m] at t = 0, moving at speed [m/s] (required) along heading [rad];
    stop_distance [m] to the stop point; stop_duration [s] standing; new_heading [rad]
    after it; accel [m/s^2] braking and pulling away (lost-and-found)."""

    speed: float = field(metadata=_SPEED)
    position: Vec = field(default=(0.0, 0.0, 0.0), metadata=_POSITION)
    heading: float = field(default=0.0, metadata=_HEADING)
    stop_distance: float = field(default=300.0, metadata=_STOP_DISTANCE)
    stop_duration: float = field(default=20.0, metadata=_STOP_DURATION)
    new_heading: float = field(default=1.5707963267948966, metadata=_NEW_HEADING)
    accel: float = field(default=1.0, metadata=_ACCEL)

    def build(self, rng, duration):
        from standoff_mj.world import target as tg

        return tg.StopAndTurn(
            self.position, self.heading, self.speed, self.stop_distance, self.stop_duration,
            self.new_heading, self.accel,
        )  # fmt: skip

    def max_speed(self) -> float:
        return self.speed


@dataclass(frozen=True)
class RandomAccelerationTarget:
    """The EKF's own process model, one realisation per seed: position [m] and velocity
    [m/s] at t = 0; intensity: white-acceleration PSD q per axis [m^2/s^3]; sample_dt [s];
    noise_axes: 2 (horizontal) or 3. Its speed has no bound: ``max_speed`` is the start
    speed plus three sigma of the velocity random walk over the run."""

    position: Vec = field(default=(0.0, 0.0, 0.0), metadata=_POSITION)
    velocity: Vec = field(default=(0.0, 0.0, 0.0), metadata=_VELOCITY)
    intensity: float = field(default=0.05, metadata=_INTENSITY)
    sample_dt: float = field(default=0.1, metadata=_SAMPLE_DT)
    noise_axes: int = field(default=2, metadata=_NOISE_AXES)

    def build(self, rng, duration):
        from standoff_mj.world import target as tg

        if rng is None:
            raise ValueError("target: the random_acceleration profile needs a random generator")
        return tg.RandomAcceleration(
            self.position, self.velocity, self.intensity, self.sample_dt, max(duration, 1.0),
            rng, self.noise_axes,
        )  # fmt: skip

    def max_speed(self, duration: float = 400.0) -> float:
        v0 = math.sqrt(sum(v * v for v in self.velocity))
        return v0 + 3.0 * math.sqrt(self.intensity * duration)


TARGET_PROFILES: dict[str, type] = {
    "stationary": StationaryTarget,
    "constant_velocity": ConstantVelocityTarget,
    "circle": CircleTarget,
    "s_turn": STurnTarget,
    "stop_and_go": StopAndGoTarget,
    "stop_and_turn": StopAndTurnTarget,
    "random_acceleration": RandomAccelerationTarget,
}

# The flat table of the first round: every field of every profile, with these defaults.
_LEGACY_DEFAULTS: dict[str, Any] = {
    "position": [0.0, 0.0, 0.0],
    "velocity": [0.0, 0.0, 0.0],
    "speed": -1.0,
    "heading": 0.0,
    "turn_radius": 150.0,
    "turn_direction": 1,
    "amplitude": 0.6,
    "period": 60.0,
    "go_duration": 30.0,
    "stop_duration": 15.0,
    "accel": 1.0,
}


def _fields(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


@dataclass(frozen=True)
class TargetSpec:
    """Target motion (``[target]``).

    profile: one of :data:`TARGET_PROFILES`; motion: that profile's parameters (the
    table's other keys); cue_error [m]: standard deviation of the hand-off position error
    per axis (the prior the gimbal points at before the first detection). Fields of the
    motion read through: ``spec.speed``, ``spec.position``.
    """

    profile: str = field(default="stationary", metadata=params.key("", ", ".join(TARGET_PROFILES)))
    motion: Any = field(default_factory=StationaryTarget)
    cue_error: float = field(
        default=10.0, metadata=params.key("m", "1-sigma per axis of the hand-off position error")
    )

    def __getattr__(self, name: str):
        motion = self.__dict__.get("motion")
        if motion is not None and name in _fields(type(motion)):
            return getattr(motion, name)
        raise AttributeError(name)

    def max_speed(self, duration: float = 400.0) -> float:
        """Largest speed the profile reaches [m/s]."""
        m = self.motion
        if isinstance(m, RandomAccelerationTarget):
            return m.max_speed(duration)
        return m.max_speed()

    def build(self, rng: np.random.Generator | None = None, duration: float = 400.0):
        """The motion profile object (``state(t) -> TargetState``); ``rng`` feeds a random
        profile, ``duration`` [s] is the span it realises."""
        return self.motion.build(rng, duration)

    # ------------------------------------------------------------------ TOML mapping
    def to_flat(self) -> dict:
        """The ``[target]`` table: profile, the profile's fields, cue_error."""
        out: dict[str, Any] = {"profile": self.profile}
        for f in dataclasses.fields(self.motion):
            v = getattr(self.motion, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        out["cue_error"] = self.cue_error
        return out

    @classmethod
    def from_flat(cls, data: dict, coerce, fail, path: str = "target") -> TargetSpec:
        """Parse a ``[target]`` table. ``coerce(path, type, value)`` checks one value,
        ``fail(path, msg)`` raises the scenario error."""
        data = dict(data)
        profile = data.pop("profile", "stationary")
        if profile not in TARGET_PROFILES:
            fail(f"{path}.profile", f"must be one of {', '.join(TARGET_PROFILES)}, got {profile!r}")
        cue_error = coerce(f"{path}.cue_error", float, data.pop("cue_error", 10.0))
        if cue_error < 0:
            fail(f"{path}.cue_error", f"must be >= 0 m, got {cue_error!r}")
        mcls = TARGET_PROFILES[profile]
        own = _fields(mcls)
        hints = {f.name: f.type for f in dataclasses.fields(mcls)}
        types = {"Vec": tuple[float, float, float], "float": float, "int": int}
        speed = None
        dropped = []
        kwargs = {}
        for key, value in data.items():
            kp = f"{path}.{key}"
            if key in own:
                kwargs[key] = coerce(kp, types[hints[key]], value)
            elif profile == "constant_velocity" and key == "speed":
                speed = coerce(kp, float, value)
                if speed < 0:
                    if speed == -1.0:  # the old "not set" placeholder
                        dropped.append(key)
                        speed = None
                    else:
                        fail(kp, f"must be >= 0 m/s, got {speed!r}")
            elif key in _LEGACY_DEFAULTS and value == _LEGACY_DEFAULTS[key]:
                dropped.append(key)
            else:
                owners = [n for n, c in TARGET_PROFILES.items() if key in _fields(c)]
                if owners:
                    fail(kp, f"not a field of profile {profile!r} (its fields: "
                             f"{', '.join(own)}); it belongs to {', '.join(owners)}")  # fmt: skip
                fail(kp, f"unknown key (allowed for profile {profile!r}: "
                         f"{', '.join(['profile', *own, 'cue_error'])})")  # fmt: skip
        if dropped:
            warnings.warn(
                f"{path}: ignored {', '.join(dropped)} (fields of other target profiles at "
                f"their old default values, as older 'standoff-mj show' output wrote them); "
                f"profile {profile!r} uses only: {', '.join(own)}",
                ScenarioWarning,
                stacklevel=2,
            )
        missing = [
            f.name
            for f in dataclasses.fields(mcls)
            if f.name not in kwargs and f.default is dataclasses.MISSING
        ]
        if missing:
            fail(f"{path}.{missing[0]}", f"required for profile {profile!r}")
        try:
            motion = mcls(**kwargs)
        except (TypeError, ValueError) as exc:
            fail(path, str(exc))
        if speed is not None:
            v = motion.velocity
            n = math.sqrt(sum(c * c for c in v))
            if n == 0 and speed > 0:
                fail(f"{path}.speed", "target.speed > 0 needs a non-zero target.velocity direction")
            if n > 0:
                motion = dataclasses.replace(motion, velocity=tuple(c * speed / n for c in v))
        for name in ("speed", "turn_radius", "period", "go_duration", "accel", "intensity",
                     "sample_dt", "stop_distance"):  # fmt: skip
            v = getattr(motion, name, None)
            if v is not None and not (math.isfinite(v) and v >= 0):
                fail(f"{path}.{name}", f"must be a finite number >= 0, got {v!r}")
        # The profile's own checks (ranges, consistency) run on a trial build.
        try:
            motion.build(np.random.default_rng(0), 1.0)
        except ValueError as exc:
            fail(path, " ".join(str(exc).split()))
        return cls(profile, motion, cue_error)
