"""Action modes: what a policy commands, its bounds in SI units, and the block that takes it.

Two modes (:data:`ACTION_MODES`), both entering our own loop, so the environment adds no
second copy of it:

* ``velocity``: the policy replaces guidance. Action ``[vx, vy, vz, yaw_rate]``: ground
  velocity, world ENU [m/s], and heading rate [rad/s] (+ from +x towards +y); with
  ``feedforward`` also ``[ax, ay, az]`` after them: an acceleration feed-forward, world
  ENU [m/s^2] (what our guidance law adds, the derivative of its command; without it the
  velocity loop's PI lags a turning command). :class:`ActionGuidance` is a
  :class:`standoff_mj.interfaces.Guidance` block that returns the action as a
  :class:`~standoff_mj.signals.VelocitySetpoint` at the velocity-loop rate (the yaw
  setpoint is the yaw rate integrated there, the rate itself the feed-forward); the
  cascade (velocity -> attitude -> rate -> mixer) flies it.
* ``attitude``: collective thrust and body rates into our rate loop. Action
  ``[thrust, p, q, r]``: collective thrust along body +z [N] and body rates, FLU [rad/s].
  :class:`ActionRateController` is a :class:`standoff_mj.interfaces.FlightController`
  whose inner loop is the cascade's own rate loop and mixer (``Cascade.update_rate``) on
  that setpoint; its velocity loop does nothing.

Bounds (:func:`action_bounds`), per component, inclusive:

==========  ==========================  ===========================================
component   bound                       from
==========  ==========================  ===========================================
vx, vy      +- horizontal_speed_max     :class:`VelocityLimits` (default 30 m/s)
vz          +- vertical_speed_max       :class:`VelocityLimits` (default 20 m/s)
yaw_rate    +- yaw rate limit           ``control.attitude.rate_max_yaw`` (1.5 rad/s)
ax, ay, az  +- accel_ff_max             :class:`VelocityLimits` (default 10 m/s^2)
thrust      [0, 4 x rotor max]          the MJCF rotors' ctrlrange (total, N)
p, q        +- roll/pitch rate limit    ``control.attitude.rate_max_rp`` (4 rad/s)
r           +- yaw rate limit           ``control.attitude.rate_max_yaw`` (1.5 rad/s)
==========  ==========================  ===========================================

An action outside them, of another shape or not finite is rejected by
:func:`check_action` with :class:`ActionError` naming the component, value and bound
(never clipped silently: a policy that leaves its box has a bug worth seeing).

Normalised actions (the Gymnasium environment's default space): each component in
[-1, 1], mapped linearly onto its bounds (-1 -> low, 0 -> the middle, +1 -> high) by
:func:`normalized_to_physical`; outside [-1, 1] it is clipped first, as Gymnasium's
``ClipAction`` wrapper does (a learner's Gaussian samples leave the box by design), so only
a wrong shape or a non-finite value is an :class:`ActionError` there. In the ``attitude``
mode the middle (0) is half the maximum thrust, not hover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from standoff_mj.control.cascade import Cascade
from standoff_mj.control.setpoints import RateSetpoint
from standoff_mj.frames import Quat, Vec3, wrap_angle
from standoff_mj.signals import VehicleState, VelocitySetpoint
from standoff_mj.validate import positive

__all__ = [
    "ACTION_MODES",
    "ActionError",
    "VelocityLimits",
    "ActionBounds",
    "action_bounds",
    "check_action",
    "normalized_to_physical",
    "physical_to_normalized",
    "ActionGuidance",
    "ActionRateController",
    "hover_action",
]

ACTION_MODES = ("velocity", "attitude")


class ActionError(ValueError):
    """An action outside its bounds, of the wrong shape or not finite (message names it)."""


@dataclass(frozen=True, slots=True)
class VelocityLimits:
    """Bounds of the ``velocity`` action. horizontal_speed_max: per axis vx, vy [m/s];
    vertical_speed_max: vz [m/s]; yaw_rate_max: [rad/s], ``None`` = the attitude loop's
    ``control.attitude.rate_max_yaw`` (a faster command could not be flown);
    accel_ff_max: per axis of the feed-forward [m/s^2] (10 ~ g tan 45 deg, the horizontal
    acceleration at the default tilt limit)."""

    horizontal_speed_max: float = 30.0
    vertical_speed_max: float = 20.0
    yaw_rate_max: float | None = None
    accel_ff_max: float = 10.0

    def __post_init__(self) -> None:
        positive("VelocityLimits", "horizontal_speed_max", self.horizontal_speed_max)
        positive("VelocityLimits", "vertical_speed_max", self.vertical_speed_max)
        if self.yaw_rate_max is not None:
            positive("VelocityLimits", "yaw_rate_max", self.yaw_rate_max)
        positive("VelocityLimits", "accel_ff_max", self.accel_ff_max)


@dataclass(frozen=True)
class ActionBounds:
    """Per-component bounds of one action mode. mode; names and units of the components;
    low, high: float64 arrays (inclusive) in those units."""

    mode: str
    names: tuple[str, ...]
    units: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray


def action_bounds(
    mode: str,
    scenario,
    rotor_thrust_max: float,
    limits: VelocityLimits | None = None,
    feedforward: bool = False,
) -> ActionBounds:
    """The :class:`ActionBounds` of ``mode`` for ``scenario`` (its attitude-loop rate limits)
    and a vehicle whose rotors give at most ``rotor_thrust_max`` [N] each (from the MJCF);
    ``feedforward``: the velocity action carries the acceleration feed-forward too."""
    if mode not in ACTION_MODES:
        raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {mode!r}")
    att = scenario.control.attitude
    if mode == "velocity":
        lim = limits if limits is not None else VelocityLimits()
        yr = lim.yaw_rate_max if lim.yaw_rate_max is not None else att.rate_max_yaw
        h, v, a = lim.horizontal_speed_max, lim.vertical_speed_max, lim.accel_ff_max
        names, units = ("vx", "vy", "vz", "yaw_rate"), ("m/s", "m/s", "m/s", "rad/s")
        high = [h, h, v, yr]
        if feedforward:
            names, units = names + ("ax", "ay", "az"), units + ("m/s^2",) * 3
            high += [a, a, a]
        hi = np.array(high, dtype=np.float64)
        return ActionBounds(mode, names, units, -hi, hi)
    if feedforward:
        raise ValueError("feedforward applies to the velocity action mode only")
    rp, ry = att.rate_max_rp, att.rate_max_yaw
    return ActionBounds(
        mode, ("thrust", "p", "q", "r"), ("N", "rad/s", "rad/s", "rad/s"),
        np.array([0.0, -rp, -rp, -ry]), np.array([4.0 * rotor_thrust_max, rp, rp, ry]),
    )  # fmt: skip


def check_action(action, bounds: ActionBounds) -> np.ndarray:
    """``action`` as a float64 array of the mode's shape; :class:`ActionError` naming the
    component, value and bound unless it is finite and inside ``bounds``."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ActionError(
            f"{bounds.mode} action must be {len(bounds.names)} numbers, got {action!r}"
        ) from exc
    n = len(bounds.names)
    if a.shape != (n,):
        raise ActionError(
            f"{bounds.mode} action must have shape ({n},) "
            f"[{', '.join(bounds.names)}], got shape {a.shape}"
        )
    bad = ~(np.isfinite(a) & (a >= bounds.low) & (a <= bounds.high))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ActionError(
            f"{bounds.mode} action {bounds.names[i]} = {a[i]!r} {bounds.units[i]} is outside "
            f"[{bounds.low[i]:g}, {bounds.high[i]:g}] {bounds.units[i]}"
        )
    return a


def normalized_to_physical(u, bounds: ActionBounds) -> np.ndarray:
    """Normalised action ``u`` (components in [-1, 1]; outside: clipped) -> the physical
    action in ``bounds.units``, float64, by the linear map -1 -> low, +1 -> high.
    :class:`ActionError` for the wrong shape or a non-finite component (clipping would hide
    a NaN or an infinity)."""
    n = len(bounds.names)
    try:
        u = np.asarray(u, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ActionError(f"normalised {bounds.mode} action must be {n} numbers, "
                          f"got {u!r}") from exc  # fmt: skip
    if u.shape != (n,):
        raise ActionError(
            f"normalised {bounds.mode} action must have shape ({n},) "
            f"[{', '.join(bounds.names)}], got shape {u.shape}"
        )
    bad = ~np.isfinite(u)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ActionError(f"normalised {bounds.mode} action {bounds.names[i]} = {u[i]!r} "
                          "is not finite")  # fmt: skip
    mid, half = 0.5 * (bounds.low + bounds.high), 0.5 * (bounds.high - bounds.low)
    # The outer clip keeps rounding from leaving the inclusive bounds check_action applies.
    return np.clip(mid + half * np.clip(u, -1.0, 1.0), bounds.low, bounds.high)


def physical_to_normalized(action, bounds: ActionBounds) -> np.ndarray:
    """Inverse of :func:`normalized_to_physical` (not clipped): the physical action
    [``bounds.units``] -> float64 in [-1, 1] where it is inside ``bounds``."""
    mid, half = 0.5 * (bounds.low + bounds.high), 0.5 * (bounds.high - bounds.low)
    return (np.asarray(action, dtype=np.float64) - mid) / half


class ActionGuidance:
    """Guidance block of the ``velocity`` mode: returns the policy's last action.

    ``set_action(velocity_w, yaw_rate, accel_ff_w)`` [m/s world ENU, rad/s, m/s^2 world
    ENU]; ``update`` (called by the loop at the velocity-loop rate, period ``dt`` [s])
    advances the yaw setpoint by ``yaw_rate dt`` and returns
    ``VelocitySetpoint(velocity_w, accel_ff_w, yaw, yaw_rate)``. ``yaw0`` [rad]: the yaw
    setpoint after :meth:`reset` (the vehicle's start heading). ``speed`` [m/s]: what a
    fleet's phase coordinator asks this vehicle to fly (set by it, NaN outside a fleet);
    the policy may read it, the block never flies it.
    """

    rate_hz = None  # with the velocity loop: one task, as our GuidanceLaw
    speed = math.nan

    def __init__(self, dt: float, yaw0: float) -> None:
        positive("ActionGuidance", "dt", dt)
        self.dt = float(dt)
        self.yaw0 = float(yaw0)
        self.reset()

    def reset(self) -> None:
        """Hover (zero velocity, yaw rate and feed-forward) at the start heading."""
        self._v: Vec3 = (0.0, 0.0, 0.0)
        self._a: Vec3 = (0.0, 0.0, 0.0)
        self._yaw_rate = 0.0
        self._yaw = self.yaw0

    def set_action(
        self, velocity_w: Vec3, yaw_rate: float, accel_ff_w: Vec3 = (0.0, 0.0, 0.0)
    ) -> None:
        """The command flown from the next velocity-loop tick on."""
        self._v = (float(velocity_w[0]), float(velocity_w[1]), float(velocity_w[2]))
        self._a = (float(accel_ff_w[0]), float(accel_ff_w[1]), float(accel_ff_w[2]))
        self._yaw_rate = float(yaw_rate)

    def update(self, uav_pos_w, target_pos_w, target_vel_w) -> VelocitySetpoint:
        """The action as a setpoint (inputs unused: the policy already saw them)."""
        self._yaw = wrap_angle(self._yaw + self._yaw_rate * self.dt)
        return VelocitySetpoint(self._v, self._a, self._yaw, self._yaw_rate)


class ActionRateController:
    """Flight controller of the ``attitude`` mode: the cascade's rate loop and mixer on the
    policy's collective thrust [N] and body rates [rad/s, FLU].

    ``cascade``: ours (:meth:`Cascade.for_simulation`), whose ``rate`` and ``mixer`` run
    unchanged (``Cascade.update_rate``); its velocity and attitude loops are not used.
    Starts at hover thrust and zero rates (:meth:`reset`).
    """

    log_columns = {"rotor_cmd": (4,)}

    def __init__(self, cascade: Cascade) -> None:
        self._c = cascade

    @property
    def velocity_rate_hz(self) -> float:
        """The cascade's velocity-loop rate [Hz] (the loop still ticks it; it does nothing)."""
        return self._c.velocity_rate_hz

    @property
    def inner_rate_hz(self) -> float:
        """The rate loop's rate [Hz] (``control.rate_hz``)."""
        return self._c.inner_rate_hz

    def reset(self, yaw: float = 0.0) -> None:
        """The cascade's reset: hover thrust, zero rate setpoint, integrators cleared."""
        self._c.reset(yaw)

    def set_action(self, thrust: float, rate_b: Vec3) -> None:
        """Collective thrust [N] and body-rate setpoint [rad/s, FLU] from the next tick on."""
        self._c.rate_sp = RateSetpoint(
            (float(rate_b[0]), float(rate_b[1]), float(rate_b[2])), float(thrust)
        )

    def update_velocity(self, state: VehicleState, setpoint: VelocitySetpoint) -> None:
        """Nothing: the policy is the outer loop."""
        return None

    def update_inner(self, quat_wb: Quat, rate_b: Vec3) -> tuple[float, float, float, float]:
        """Rate loop and mixer: rotor thrusts [N]."""
        return self._c.update_rate(rate_b)

    @property
    def rotor_thrusts(self) -> tuple[float, float, float, float]:
        """Latest rotor thrust commands [N]."""
        return self._c.rotor_thrusts

    def log_row(self, t: float) -> tuple[float, float, float, float]:
        """Latest rotor thrust commands [N] for the log."""
        return self._c.rotor_thrusts


def hover_action(bounds: ActionBounds, hover_thrust: float) -> np.ndarray:
    """The action that holds hover in ``bounds.mode``: zero velocity and yaw rate, or hover
    thrust [N] (= m g) and zero rates."""
    if bounds.mode == "velocity":
        return np.zeros(len(bounds.names))
    return np.array([hover_thrust, 0.0, 0.0, 0.0])
