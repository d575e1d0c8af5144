"""The offboard endpoint: each simulated vehicle a MAVLink 2 system that a companion program
(MAVSDK, pymavlink) or a ground station arms, flies and lands, with PX4's semantics.

Per vehicle ``i`` (system id ``sysid0 + i``, component 1, autopilot ``MAV_AUTOPILOT_PX4``):

- **Telemetry** at the stream rate: what ``--mavlink`` sends (``GLOBAL_POSITION_INT``,
  ``ATTITUDE``, ``VFR_HUD``, the true target as ``ADSB_VEHICLE``), plus
  ``LOCAL_POSITION_NED`` (origin: the world origin), ``EXTENDED_SYS_STATE`` (landed state)
  and ``FOLLOW_TARGET`` (the target *estimate* the vehicle's camera and filter hold:
  position, NED velocity, position variances [m^2]); once a second ``HEARTBEAT`` (PX4
  custom mode: main mode bits 16-23, sub mode 24-31; armed flag), ``SYS_STATUS``,
  ``HOME_POSITION``.
- **Commands** (``COMMAND_LONG``/``COMMAND_INT``, each answered by ``COMMAND_ACK``):
  ``MAV_CMD_COMPONENT_ARM_DISARM`` (arming on the ground only; disarming in the air only
  forced, param2 = 21196), ``MAV_CMD_NAV_TAKEOFF`` (param7: altitude [m AMSL of the
  origin's ellipsoid height]; NaN: :attr:`OffboardParams.takeoff_altitude` above the
  ground), ``MAV_CMD_NAV_LAND``, ``MAV_CMD_DO_SET_MODE`` (PX4 custom modes: offboard,
  hold/loiter, land, takeoff), ``MAV_CMD_REQUEST_MESSAGE`` (``AUTOPILOT_VERSION``),
  ``MAV_CMD_SET_MESSAGE_INTERVAL`` (accepted; every message goes at the stream rate).
  Anything else: ``MAV_RESULT_UNSUPPORTED``.
- **Offboard** (PX4's rules): the switch is refused unless setpoints arrive (the last
  within :attr:`OffboardParams.setpoint_timeout_s`); when they stop for longer, the
  vehicle falls back to hold at the point it reached. ``SET_POSITION_TARGET_LOCAL_NED``
  in ``MAV_FRAME_LOCAL_NED``: position, velocity, acceleration, yaw or yaw rate, the type
  mask honoured (position and velocity together: the velocity is a feed-forward).
  A malformed setpoint (another frame, a NaN where the mask says use, nothing to use) is
  ignored and counted (:attr:`VehicleCommander.rejected`), never a crash.

The vehicle starts disarmed on the ground below its scenario start (``--offboard``);
:class:`ArmingSwitch` cuts the rotors while disarmed and lets the health monitor accept
ground contact while disarmed, taking off or landing. Every mode change is an event
(:attr:`VehicleCommander.events`: time [s], text), written to the run's metadata.

Pacing: real time (the run's ``--realtime`` pacer, any speed), or lockstep: after each
telemetry frame the endpoint takes exactly one command or setpoint (with the non-command
messages before it, in arrival order; later ones wait for the next frames), waiting for it
up to ``lockstep_timeout_s`` of wall time, so which frame takes which message never
depends on the clock and a client that answers each frame makes the run deterministic.
Times of modes and timeouts are simulated time.
"""

from __future__ import annotations

import json
import math
import select
import socket
import time
from collections import deque
from dataclasses import dataclass, field, fields
from enum import Enum

from pymavlink.dialects.v20 import common as mavlink2

from standoff_mj.frames import enu_to_ned_vec, ned_to_enu, wrap_angle, yaw_from_quat
from standoff_mj.links.geodetic import GeodeticOrigin, enu_to_geodetic
from standoff_mj.links.mavlink import MavlinkEncoder
from standoff_mj.links.rotors import RotorDisplay
from standoff_mj.links.udp import parse_endpoint
from standoff_mj.signals import Frame, VelocitySetpoint
from standoff_mj.validate import positive

__all__ = [
    "OffboardParams",
    "Mode",
    "NedSetpoint",
    "VehicleCommander",
    "OffboardGuidance",
    "ArmingSwitch",
    "OffboardEndpoint",
    "parse_offboard_url",
    "px4_custom_mode",
]

# PX4's custom modes (px4_custom_mode.h): main mode, and AUTO's sub modes.
PX4_MAIN_POSCTL, PX4_MAIN_AUTO, PX4_MAIN_OFFBOARD = 3, 4, 6
PX4_SUB_READY, PX4_SUB_TAKEOFF, PX4_SUB_LOITER, PX4_SUB_LAND = 1, 2, 3, 6
FORCE_DISARM = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm in the air

# SET_POSITION_TARGET_LOCAL_NED type_mask bits (POSITION_TARGET_TYPEMASK): set = ignore.
_IGNORE_POS, _IGNORE_VEL, _IGNORE_ACC = 0b111, 0b111 << 3, 0b111 << 6
_FORCE, _IGNORE_YAW, _IGNORE_YAW_RATE = 1 << 9, 1 << 10, 1 << 11


class Mode(Enum):
    """What the vehicle flies (PX4's names): hold (loiter), takeoff, offboard, land."""

    HOLD = "hold"
    TAKEOFF = "takeoff"
    OFFBOARD = "offboard"
    LAND = "land"


def px4_custom_mode(mode: Mode) -> int:
    """The HEARTBEAT ``custom_mode`` of ``mode``: PX4's main mode << 16 | sub mode << 24."""
    main, sub = {
        Mode.HOLD: (PX4_MAIN_AUTO, PX4_SUB_LOITER),
        Mode.TAKEOFF: (PX4_MAIN_AUTO, PX4_SUB_TAKEOFF),
        Mode.OFFBOARD: (PX4_MAIN_OFFBOARD, 0),
        Mode.LAND: (PX4_MAIN_AUTO, PX4_SUB_LAND),
    }[mode]
    return main << 16 | sub << 24


@dataclass(frozen=True)
class OffboardParams:
    """The endpoint's flight rules (PX4's parameter of the same role in brackets).

    takeoff_altitude: climb for a takeoff without an altitude [m above the ground]
    (MIS_TAKEOFF_ALT); takeoff_speed, land_speed [m/s] (MPC_TKO_SPEED, MPC_LAND_SPEED);
    setpoint_timeout_s: offboard setpoints older than this end offboard [s, simulated]
    (COM_OF_LOSS_T); position_gain_xy, position_gain_z [1/s]: position error -> velocity
    (MPC_XY_P, MPC_Z_P: 0.95 and 1.0 there; ours are lower because our velocity loop,
    tuned for the guidance, is slower than PX4's: with 0.95 a 20 m step overshoots by
    0.9 m and rings); speed_max_xy, speed_max_z [m/s]: bounds of the position-hold
    velocity (MPC_XY_CRUISE, MPC_Z_VEL_MAX_UP); disarm_after_land_s: auto-disarm [s]
    (COM_DISARM_LAND); landed_height: a vehicle this close to its ground height [m] and
    slower than ``landed_speed`` [m/s] vertically is landed.
    """

    takeoff_altitude: float = 10.0
    takeoff_speed: float = 1.5
    land_speed: float = 0.7
    setpoint_timeout_s: float = 1.0
    position_gain_xy: float = 0.5
    position_gain_z: float = 0.8
    speed_max_xy: float = 5.0
    speed_max_z: float = 3.0
    disarm_after_land_s: float = 2.0
    landed_height: float = 0.15
    landed_speed: float = 0.3

    def __post_init__(self) -> None:
        for name in ("takeoff_altitude", "takeoff_speed", "land_speed", "setpoint_timeout_s",
                     "position_gain_xy", "position_gain_z", "speed_max_xy", "speed_max_z",
                     "disarm_after_land_s", "landed_height", "landed_speed"):  # fmt: skip
            positive("OffboardParams", name, getattr(self, name))


@dataclass(frozen=True)
class NedSetpoint:
    """One offboard setpoint, world ENU (converted from the message's local NED).

    position_w [m], velocity_w [m/s], accel_w [m/s^2]: each ``None`` where the mask says
    ignore; yaw [rad, from +x towards +y] and yaw_rate [rad/s, about +z up]: ``None``
    likewise. t: simulated time of arrival [s].
    """

    t: float
    position_w: tuple[float, float, float] | None
    velocity_w: tuple[float, float, float] | None
    accel_w: tuple[float, float, float] | None
    yaw: float | None
    yaw_rate: float | None


def _enu(n: float, e: float, d: float) -> tuple[float, float, float]:
    x, y, z = ned_to_enu((n, e, d))
    return (float(x), float(y), float(z))


def parse_setpoint(msg, t: float) -> NedSetpoint | str:
    """A ``SET_POSITION_TARGET_LOCAL_NED`` as a :class:`NedSetpoint`, or the reason it is
    refused (a string): another frame than ``MAV_FRAME_LOCAL_NED``, the force flag, a
    non-finite used field, or nothing used. Yaw: NED (from north, clockwise) -> ENU."""
    if msg.coordinate_frame != mavlink2.MAV_FRAME_LOCAL_NED:
        return f"coordinate_frame {msg.coordinate_frame} (only MAV_FRAME_LOCAL_NED = 1)"
    mask = msg.type_mask
    if mask & _FORCE:
        return "the force flag (bit 10) is not supported"
    parts = {}
    for name, bits, vals in (
        ("position", _IGNORE_POS, (msg.x, msg.y, msg.z)),
        ("velocity", _IGNORE_VEL, (msg.vx, msg.vy, msg.vz)),
        ("acceleration", _IGNORE_ACC, (msg.afx, msg.afy, msg.afz)),
    ):
        used = mask & bits
        if used == bits:
            parts[name] = None
        elif used:  # PX4 takes all three axes of a vector or none
            return f"{name}: some axes masked (type_mask {mask:#06x}); mask all or none"
        elif not all(math.isfinite(v) for v in vals):
            return f"{name} is not finite: {vals}"
        else:
            parts[name] = _enu(*vals)
    yaw = None if mask & _IGNORE_YAW else msg.yaw
    rate = None if mask & _IGNORE_YAW_RATE else msg.yaw_rate
    for name, v in (("yaw", yaw), ("yaw_rate", rate)):
        if v is not None and not math.isfinite(v):
            return f"{name} is not finite: {v}"
    if all(v is None for v in (*parts.values(), yaw, rate)):
        return f"nothing to fly (type_mask {mask:#06x} ignores every field)"
    return NedSetpoint(
        t,
        parts["position"],
        parts["velocity"],
        parts["acceleration"],
        None if yaw is None else wrap_angle(0.5 * math.pi - yaw),
        None if rate is None else -rate,
    )


def _clip_norm(v: tuple[float, float], vmax: float) -> tuple[float, float]:
    n = math.hypot(*v)
    return v if n <= vmax else (v[0] * vmax / n, v[1] * vmax / n)


class VehicleCommander:
    """One vehicle's modes, arming and setpoints (no sockets: the endpoint feeds it).

    ground_z: the height [m, world] of the vehicle's centre of mass resting on the ground;
    yaw0 [rad]: its heading at the start. :meth:`command` is what the velocity loop flies.
    """

    def __init__(self, params: OffboardParams, ground_z: float, yaw0: float) -> None:
        self.params, self.ground_z, self.yaw0 = params, ground_z, yaw0
        self.reset()

    def reset(self) -> None:
        """Disarmed, landed, in hold, no setpoint."""
        self.armed = False
        self.mode = Mode.HOLD
        self.landed = True
        self.setpoint: NedSetpoint | None = None
        self.hold_w: tuple[float, float, float] | None = None
        self.takeoff_z = self.ground_z
        self.yaw_sp = self.yaw0
        self.events: list[tuple[float, str]] = []
        self.rejected = 0
        self.accepted = 0
        self._t_sp = -math.inf
        self._landed_since: float | None = 0.0
        self._t_yaw: float | None = None  # the last offboard tick (yaw-rate integration)
        self._last: tuple[float, tuple[float, float, float]] | None = None
        self.arm_count = 0  # how often it was armed (the arming switch resets the loops)

    # -------------------------------------------------------------- state
    def _event(self, t: float, text: str) -> None:
        self.events.append((round(t, 6), text))

    def _set_mode(self, t: float, mode: Mode, why: str) -> None:
        if mode is not self.mode:
            self.mode = mode
            self._event(t, f"mode {mode.value} ({why})")

    def _hold_here(self, t: float, pos) -> None:
        self.hold_w = tuple(pos)  # type: ignore[assignment]
        self._set_mode(t, Mode.HOLD, "hold")

    @property
    def may_touch_ground(self) -> bool:
        """Disarmed, or taking off, or landing, or landed: ground contact is no crash."""
        return not self.armed or self.mode in (Mode.TAKEOFF, Mode.LAND) or self.landed

    def setpoint_fresh(self, t: float) -> bool:
        """Whether the newest setpoint is within the timeout at ``t`` [s]."""
        return t - self._t_sp <= self.params.setpoint_timeout_s

    # -------------------------------------------------------------- commands
    def arm(self, t: float, arm: bool, force: bool = False) -> str | None:
        """Arm or disarm; returns None (accepted) or the reason it is denied."""
        if arm:
            if self.armed:
                return None
            if not self.landed:
                return "arming is allowed on the ground only"
            self.armed, self.arm_count = True, self.arm_count + 1
            self._landed_since = t
            self._event(t, "armed")
            return None
        if not self.armed:
            return None
        if not self.landed and not force:
            return f"in the air: disarm needs the force code param2 = {FORCE_DISARM}"
        self.armed = False
        self._event(t, "disarmed" + ("" if self.landed else " in the air (forced)"))
        self._set_mode(t, Mode.HOLD, "disarmed")
        return None

    def takeoff(self, t: float, pos, altitude_amsl: float, origin_alt: float) -> str | None:
        """Climb to ``altitude_amsl`` [m, ellipsoid height] (NaN: the default altitude
        above the ground) above ``pos`` [m, world]; needs arming."""
        if not self.armed:
            return "not armed"
        if math.isfinite(altitude_amsl):
            z = altitude_amsl - origin_alt
        else:
            z = self.ground_z + self.params.takeoff_altitude
        if z <= self.ground_z + self.params.landed_height:
            return f"takeoff altitude {altitude_amsl} m is not above the ground"
        self.takeoff_z = z
        self.hold_w = (pos[0], pos[1], z)
        self._set_mode(t, Mode.TAKEOFF, f"to {z - self.ground_z:.1f} m above the ground")
        return None

    def land(self, t: float, pos) -> str | None:
        """Descend at the land speed where it is, then disarm."""
        if not self.armed:
            return "not armed"
        self.hold_w = tuple(pos)  # type: ignore[assignment]
        self._set_mode(t, Mode.LAND, "land")
        return None

    def set_mode(self, t: float, base: int, main: int, sub: int, pos) -> str | None:
        """``MAV_CMD_DO_SET_MODE`` with PX4 custom modes."""
        if not _int(base) & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return f"base mode {base}: only custom modes (flag 1) are known"
        main, sub = _int(main), _int(sub)
        if main == PX4_MAIN_OFFBOARD:
            if not self.setpoint_fresh(t):
                return "no setpoint stream: send setpoints before switching to offboard"
            if not self.armed:
                return "not armed"
            self._set_mode(t, Mode.OFFBOARD, "client")
            return None
        if main in (PX4_MAIN_AUTO, PX4_MAIN_POSCTL) and sub in (0, PX4_SUB_LOITER, PX4_SUB_READY):
            self._hold_here(t, pos)
            return None
        if main == PX4_MAIN_AUTO and sub == PX4_SUB_LAND:
            return self.land(t, pos)
        if main == PX4_MAIN_AUTO and sub == PX4_SUB_TAKEOFF:
            return self.takeoff(t, pos, math.nan, 0.0)
        return f"custom mode {main}/{sub} is not supported"

    def on_setpoint(self, sp: NedSetpoint | str) -> None:
        """Take a parsed setpoint (or count a refused one)."""
        if isinstance(sp, str):
            self.rejected += 1
            return
        self.accepted += 1
        self.setpoint, self._t_sp = sp, sp.t

    # -------------------------------------------------------------- flying
    def command(self, t: float, pos) -> VelocitySetpoint:
        """The velocity setpoint at ``t`` [s] for the vehicle at ``pos`` [m, world ENU]:
        mode transitions first (takeoff reached, landed, setpoint stream lost)."""
        p = self.params
        vz_meas = 0.0
        if self._last is not None and t > self._last[0]:
            vz_meas = (pos[2] - self._last[1][2]) / (t - self._last[0])
        self._last = (t, tuple(pos))
        low = pos[2] - self.ground_z < p.landed_height and abs(vz_meas) < p.landed_speed
        was = self.landed
        self.landed = low and self.mode is not Mode.TAKEOFF or (low and not self.armed)
        if self.landed and not was:
            self._event(t, "landed")
        elif was and not self.landed:
            self._event(t, "in the air")
        if self.mode is Mode.OFFBOARD and not self.setpoint_fresh(t):
            self._event(t, f"setpoint stream lost for {p.setpoint_timeout_s:g} s")
            self._hold_here(t, pos)
        if self.mode is Mode.TAKEOFF and pos[2] >= self.takeoff_z - 0.5:
            self._hold_here(t, (self.hold_w[0], self.hold_w[1], self.takeoff_z))
        if self.mode is Mode.LAND and self.landed:
            if self._landed_since is None:
                self._landed_since = t
            if t - self._landed_since >= p.disarm_after_land_s:
                self.arm(t, False)
        elif not self.landed:
            self._landed_since = None
        if not self.armed:
            return VelocitySetpoint((0.0, 0.0, 0.0), yaw=self.yaw_sp)
        if self.mode is Mode.OFFBOARD:
            return self._offboard(t, pos)
        h = self.hold_w if self.hold_w is not None else tuple(pos)
        vx, vy = self._to_point(pos, h)
        if self.mode is Mode.TAKEOFF:
            vz = min(p.takeoff_speed, max(-p.land_speed, p.position_gain_z * (h[2] - pos[2])))
        elif self.mode is Mode.LAND:
            vz = -p.land_speed
        else:
            vz = min(p.speed_max_z, max(-p.speed_max_z, p.position_gain_z * (h[2] - pos[2])))
        return VelocitySetpoint((vx, vy, vz), yaw=self.yaw_sp)

    def _to_point(self, pos, h) -> tuple[float, float]:
        p = self.params
        v = (p.position_gain_xy * (h[0] - pos[0]), p.position_gain_xy * (h[1] - pos[1]))
        return _clip_norm(v, p.speed_max_xy)

    def _offboard(self, t: float, pos) -> VelocitySetpoint:
        sp, p = self.setpoint, self.params
        assert sp is not None  # offboard is entered with a fresh setpoint only
        v = [0.0, 0.0, 0.0] if sp.velocity_w is None else list(sp.velocity_w)
        if sp.position_w is not None:  # P on position, the velocity as feed-forward
            vx, vy = self._to_point(pos, sp.position_w)
            v[0] += vx
            v[1] += vy
            v[2] += p.position_gain_z * (sp.position_w[2] - pos[2])
        if sp.yaw is not None:
            self.yaw_sp = sp.yaw
        elif sp.yaw_rate is not None:
            dt = 0.0 if self._t_yaw is None else t - self._t_yaw
            self.yaw_sp = wrap_angle(self.yaw_sp + sp.yaw_rate * dt)
        self._t_yaw = t
        acc = (0.0, 0.0, 0.0) if sp.accel_w is None else sp.accel_w
        rate_ff = 0.0 if sp.yaw is not None or sp.yaw_rate is None else sp.yaw_rate
        return VelocitySetpoint(tuple(v), acc, self.yaw_sp, rate_ff)  # type: ignore[arg-type]


class OffboardGuidance:
    """The :class:`standoff_mj.interfaces.Guidance` of an offboard vehicle: what its
    :class:`VehicleCommander` says, in place of our guidance law (the target estimate it
    is given is the client's business: it goes out in the telemetry).

    clock: simulated time [s] (the vehicle's ``Simulation``). ``speed`` [m/s] exists for a
    fleet's phase coordinator and changes nothing (the client flies the vehicle).
    """

    rate_hz = None  # with the velocity loop

    def __init__(self, commander: VehicleCommander, clock) -> None:
        self.commander, self._clock = commander, clock
        self.speed = 0.0

    def reset(self) -> None:
        """The commander is reset by the endpoint (it outlives a run's blocks)."""

    def update(self, uav_pos_w, target_pos_w, target_vel_w) -> VelocitySetpoint:
        return self.commander.command(self._clock(), uav_pos_w)


class ArmingSwitch:
    """A :class:`standoff_mj.interfaces.FlightController` around ``inner`` that cuts the
    rotors (zero thrust [N]) while the commander is disarmed and restarts the loops (their
    integrators) at each arming; ``may_touch_ground`` tells the health monitor."""

    def __init__(self, inner, commander: VehicleCommander) -> None:
        self.inner, self.commander = inner, commander
        self.velocity_rate_hz = inner.velocity_rate_hz
        self.inner_rate_hz = inner.inner_rate_hz
        self._arms = 0
        if hasattr(inner, "log_columns"):
            self.log_columns = inner.log_columns
            self.log_row = inner.log_row

    @property
    def may_touch_ground(self) -> bool:
        return self.commander.may_touch_ground

    def __getattr__(self, name: str):
        # set_wind_estimate and the like reach the wrapped cascade (bind_inner is our own).
        return getattr(self.__dict__["inner"], name)

    def bind_inner(self, quat_wb, rate_b, out, kt):
        """The wrapped cascade's compiled inner tick (``FlightController.bind_inner``),
        followed by the switch: the rotors' ``ctrl`` zeroed while disarmed. None where the
        cascade has no fast path."""
        bind = getattr(self.inner, "bind_inner", None)
        tick = bind(quat_wb, rate_b, out, kt) if bind is not None else None
        if tick is None:
            return None
        commander = self.commander

        def switched() -> None:
            tick()
            if not commander.armed:
                out[:] = 0.0

        return switched

    def reset(self, yaw: float) -> None:
        self._arms = self.commander.arm_count
        self.inner.reset(yaw)

    def update_velocity(self, state, setpoint):
        if self.commander.arm_count != self._arms:  # armed again: no stale integrators
            self._arms = self.commander.arm_count
            self.inner.reset(yaw_from_quat(state.quat_wb))
        return self.inner.update_velocity(state, setpoint)

    def update_inner(self, quat_wb, rate_b):
        thrusts = self.inner.update_inner(quat_wb, rate_b)
        if not self.commander.armed:
            return (0.0, 0.0, 0.0, 0.0)
        return thrusts


def parse_offboard_url(text: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` (or ``udpout://``, or bare ``HOST:PORT``): where the client
    listens (MAVSDK's ``udpin://0.0.0.0:PORT``); ValueError naming a bad value."""

    rest = text
    for scheme in ("udp://", "udpout://"):
        if text.startswith(scheme):
            rest = text[len(scheme) :]
            break
    else:
        if "://" in text:
            raise ValueError(f"offboard URL {text!r}: only udp://HOST:PORT is supported")
    return parse_endpoint(rest)


@dataclass
class _Vehicle:
    commander: VehicleCommander
    encoder: MavlinkEncoder
    said: tuple = ()  # (mode, armed) of the last heartbeat


class _Encoder(MavlinkEncoder):
    """The telemetry of one offboard vehicle: --mavlink's, with PX4 modes and more."""

    def __init__(self, commander: VehicleCommander, origin, rotors, sysid: int) -> None:
        self.commander = commander
        super().__init__(origin, rotors, sysid)

    def status_messages(self, frame: Frame) -> list:
        c, mav = self.commander, self._mav
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if c.armed:
            base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        if c.mode is Mode.OFFBOARD:
            base |= mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
        state = mavlink2.MAV_STATE_ACTIVE if c.armed else mavlink2.MAV_STATE_STANDBY
        hb = mav.heartbeat_encode(
            mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, base,
            px4_custom_mode(c.mode), state,
        )  # fmt: skip
        lat, lon, alt = enu_to_geodetic(self.origin, (0.0, 0.0, c.ground_z))
        home = mav.home_position_encode(
            int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1e3)),
            0.0, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
        )  # fmt: skip
        # No battery model: voltage UINT16_MAX, current and remaining -1 (unknown).
        st = mav.sys_status_encode(0, 0, 0, 0, 65535, -1, -1, 0, 0, 0, 0, 0, 0)
        return [hb, st, home]

    def more_messages(self, frame: Frame, ms: int) -> list:
        c, mav, v = self.commander, self._mav, frame.vehicle
        n, e, d = enu_to_ned_vec(v.position_w)
        vn, ve, vd = enu_to_ned_vec(v.velocity_w)
        if c.landed and not c.armed:
            landed = mavlink2.MAV_LANDED_STATE_ON_GROUND
        elif c.mode is Mode.TAKEOFF:
            landed = mavlink2.MAV_LANDED_STATE_TAKEOFF
        elif c.mode is Mode.LAND:
            landed = mavlink2.MAV_LANDED_STATE_LANDING
        else:
            landed = (mavlink2.MAV_LANDED_STATE_ON_GROUND if c.landed
                      else mavlink2.MAV_LANDED_STATE_IN_AIR)  # fmt: skip
        est = frame.estimate
        lat, lon, alt = enu_to_geodetic(self.origin, frame.target_est_w)
        en, ee, ed = enu_to_ned_vec(est.velocity_w)
        sx, sy, sz = est.std[0], est.std[1], est.std[2]
        caps = 0b011  # position and velocity
        follow = mav.follow_target_encode(
            int(round(frame.t * 1e3)), caps, int(round(lat * 1e7)), int(round(lon * 1e7)),
            float(alt), (en, ee, ed), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
            (sy * sy, sx * sx, sz * sz), 0,
        )  # fmt: skip
        return [
            mav.local_position_ned_encode(ms, n, e, d, vn, ve, vd),
            mav.extended_sys_state_encode(mavlink2.MAV_VTOL_STATE_MC, landed),
            follow,
        ]


class OffboardEndpoint:
    """The MAVLink side of every offboard vehicle: one UDP socket, one system per vehicle.

    client: (host, port) the client listens on; bind: (host, port) to receive on (port 0:
    any free one, :attr:`local_port`); n_vehicles; ground_z [m]: the resting height of the
    centre of mass; yaw0 [rad]; rate_hz: telemetry rate [Hz of simulated time]; origin;
    sysid0: vehicle 0's system id; lockstep, lockstep_timeout_s [s of wall time]: see the
    module docstring. Use :meth:`wrap` as ``build_rollout(..., wrap=endpoint.wrap)`` and
    pass the endpoint as an observer.
    """

    def __init__(
        self,
        client: tuple[str, int],
        n_vehicles: int = 1,
        *,
        ground_z: float,
        yaw0: float = 0.0,
        rate_hz: float = 50.0,
        origin: GeodeticOrigin,
        rotors: RotorDisplay | None = None,
        params: OffboardParams | None = None,
        sysid0: int = 1,
        bind: tuple[str, int] = ("0.0.0.0", 0),
        lockstep: bool = False,
        lockstep_timeout_s: float = 1.0,
    ) -> None:
        positive("OffboardEndpoint", "rate_hz", rate_hz)
        positive("OffboardEndpoint", "lockstep_timeout_s", lockstep_timeout_s)
        if not 1 <= sysid0 <= 256 - n_vehicles:
            raise ValueError(f"OffboardEndpoint: sysid0 {sysid0} leaves no id for "
                             f"{n_vehicles} vehicles in [1, 255]")  # fmt: skip
        self.params = params or OffboardParams()
        self.client, self.rate_hz, self.origin = client, rate_hz, origin
        self.lockstep, self.lockstep_timeout_s = lockstep, lockstep_timeout_s
        self.sysid0 = sysid0
        self.vehicles = [
            _Vehicle(c := VehicleCommander(self.params, ground_z, yaw0),
                     _Encoder(c, origin, rotors, sysid0 + i))
            for i in range(n_vehicles)
        ]  # fmt: skip
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(bind)
        self._sock.setblocking(False)
        self.stats = _Stats()
        self._t = 0.0
        self._hb_wall = -math.inf
        self._inbox: deque = deque()  # parsed messages not yet taken (lockstep: one a frame)

    @property
    def local_port(self) -> int:
        """The UDP port the endpoint receives on."""
        return self._sock.getsockname()[1]

    @property
    def pending(self) -> int:
        """Messages received and not yet handled (in lockstep: those left for later frames)."""
        return len(self._inbox)

    def wrap(self) -> dict:
        """``build_rollout``'s ``wrap``: each vehicle's guidance from its commander, its
        controller behind an :class:`ArmingSwitch`."""
        cmd = [v.commander for v in self.vehicles]

        def guidance(i, block, sim):
            return OffboardGuidance(cmd[i], lambda d=sim.data: d.time)

        def controller(i, block, sim):
            return ArmingSwitch(block, cmd[i])

        return {"guidance": guidance, "controller": controller}

    # -------------------------------------------------------------- observer
    def reset(self) -> None:
        for v in self.vehicles:
            v.commander.reset()
            v.encoder.reset()
            v.said = ()
        self.stats = _Stats()
        self._inbox.clear()

    def observe(self, frame: Frame) -> None:
        self.observe_fleet([frame])

    def observe_fleet(self, frames) -> None:
        """Send each vehicle's telemetry, then take what arrived (in lockstep: wait for a
        command first)."""
        self._t = frames[0].t
        for v, fr in zip(self.vehicles, frames, strict=True):
            now = (v.commander.mode, v.commander.armed)
            if now != v.said:  # a mode change in flight (stream lost, landed): say it now
                v.said = now
                v.encoder._next_heartbeat = -math.inf
            self._send(v.encoder.encode(fr))
        self.stats.frames += 1
        self._frames = frames
        if self.lockstep:
            # Exactly one command per frame, in arrival order (more wait for the next
            # frames): which frame takes which message cannot depend on the wall clock.
            t0 = time.monotonic()
            deadline = t0 + self.lockstep_timeout_s
            while not self._take(one_command=True):
                now = time.monotonic()
                left = deadline - now
                if left <= 0:
                    self.stats.lockstep_timeouts += 1
                    break
                if now - t0 >= 0.5:  # a slow client only: a prompt one sees no wall time
                    self._keep_alive()
                select.select([self._sock], [], [], min(left, 0.2))
                self._receive()
        else:
            self._receive()
            self._take(one_command=False)

    def _take(self, one_command: bool) -> bool:
        """Handle the received messages in order (up to and including the first command
        with ``one_command``); True if a command was handled."""
        inbox, took = self._inbox, False
        while inbox and not (one_command and took):
            m = inbox.popleft()
            try:
                took |= self._handle(m)
            except Exception:  # noqa: BLE001 - a message we cannot take is counted
                self.stats.bad += 1
        return took

    def _keep_alive(self) -> None:
        """A heartbeat a wall second while a lockstep frame waits (a client drops a silent
        system); never sent to a client that answers within 0.5 s, so its run stays
        deterministic."""
        now = time.monotonic()
        if now - self._hb_wall >= 1.0 and self._frames is not None:
            self._hb_wall = now
            for v, fr in zip(self.vehicles, self._frames, strict=True):
                self._send(v.encoder.pack(v.encoder.status_messages(fr)))

    _frames = None

    def _send(self, packets: list[bytes]) -> None:
        for p in packets:
            try:
                self._sock.sendto(p, self.client)
                self.stats.sent += 1
            except OSError:  # nobody listening yet (ICMP refused): the run goes on
                self.stats.send_errors += 1

    # -------------------------------------------------------------- receiving
    def _receive(self) -> None:
        while True:
            try:
                data, _ = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. ECONNREFUSED reported for an earlier datagram
                continue
            # Each datagram on its own: a truncated packet must not swallow the next one.
            parser = mavlink2.MAVLink(None, srcSystem=255, srcComponent=0)
            parser.robust_parsing = True
            try:
                msgs = parser.parse_buffer(data) or []
            except Exception:  # noqa: BLE001 - a malformed datagram is counted, never fatal
                self.stats.bad += 1
                continue
            if parser.buf_len() > 0:  # bytes left over: a truncated or garbage packet
                self.stats.bad += 1
            self._inbox.extend(msgs)

    def _vehicle(self, sysid: int) -> tuple[int, _Vehicle] | None:
        i = sysid - self.sysid0
        return (i, self.vehicles[i]) if 0 <= i < len(self.vehicles) else None

    def _handle(self, m) -> bool:
        """Take one message; True if it was a command or setpoint for one of ours."""
        kind = m.get_type()
        if kind == "BAD_DATA":
            self.stats.bad += 1
            return False
        self.stats.received += 1
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            hit = self._vehicle(m.target_system)
            if hit is None:
                self.stats.other_system += 1
                return False
            self.stats.commands += 1
            hit[1].commander.on_setpoint(parse_setpoint(m, self._t))
            return True
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return self._command(m)
        return False

    def _command(self, m) -> bool:
        targets = (range(len(self.vehicles)) if m.target_system == 0
                   else [h[0]] if (h := self._vehicle(m.target_system)) else [])  # fmt: skip
        if not targets:
            self.stats.other_system += 1
            return False
        self.stats.commands += 1
        for i in targets:
            v = self.vehicles[i]
            mode = (v.commander.mode, v.commander.armed)
            result = self._run_command(i, m)
            ack = v.encoder._mav.command_ack_encode(
                m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
            )
            self._send(v.encoder.pack([ack]))
            if (v.commander.mode, v.commander.armed) != mode and self._frames:
                # A heartbeat now, not at the next second: the client sees its mode change.
                self._send(v.encoder.pack(v.encoder.status_messages(self._frames[i])))
        return True

    def _run_command(self, i: int, m) -> int:
        v, c = self.vehicles[i], self.vehicles[i].commander
        t = self._t
        pos = self._frames[i].vehicle.position_w if self._frames else (0.0, 0.0, c.ground_z)
        cmd = m.command
        ok, denied = mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_DENIED
        if cmd == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            why = c.arm(t, m.param1 >= 0.5, force=_int(m.param2) == FORCE_DISARM)
        elif cmd == mavlink2.MAV_CMD_NAV_TAKEOFF:
            alt = m.param7 if m.get_type() == "COMMAND_LONG" else m.z  # COMMAND_INT: z
            why = c.takeoff(t, pos, float(alt), self.origin.alt_m)
        elif cmd == mavlink2.MAV_CMD_NAV_LAND:
            why = c.land(t, pos)
        elif cmd == mavlink2.MAV_CMD_DO_SET_MODE:
            why = c.set_mode(t, m.param1, m.param2, m.param3, pos)
        elif cmd == mavlink2.MAV_CMD_REQUEST_MESSAGE and _int(m.param1) == (
            mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        ):
            self._send(v.encoder.pack([self._version(v)]))
            why = None
        elif cmd == mavlink2.MAV_CMD_REQUEST_MESSAGE and _int(m.param1) == (
            mavlink2.MAVLINK_MSG_ID_HOME_POSITION
        ):
            if self._frames:
                self._send(v.encoder.pack(v.encoder.status_messages(self._frames[i])))
            why = None
        elif cmd == mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send(v.encoder.pack([self._version(v)]))
            why = None
        elif cmd == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            why = None  # every message already goes at the stream rate
        else:
            self.stats.unsupported += 1
            self.stats.unsupported_ids.add(int(cmd))
            return mavlink2.MAV_RESULT_UNSUPPORTED
        if why is not None:
            c._event(t, f"command {cmd} denied: {why}")
            return denied
        return ok

    @staticmethod
    def _version(v: _Vehicle):
        caps = (mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)  # fmt: skip
        return v.encoder._mav.autopilot_version_encode(
            caps, 0, 0, 0, 0, bytes(8), bytes(8), bytes(8), 0, 0, v.encoder.sysid, bytes(18)
        )

    # -------------------------------------------------------------- results
    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

    def report(self) -> dict:
        """The counters and every vehicle's events (mode changes, denied commands)."""
        out = self.stats.as_dict()
        out["vehicles"] = [
            {
                "sysid": v.encoder.sysid,
                "events": [f"{t:.3f} s: {text}" for t, text in v.commander.events],
                "setpoints_accepted": v.commander.accepted,
                "setpoints_rejected": v.commander.rejected,
            }
            for v in self.vehicles
        ]
        return out

    def meta(self) -> dict:
        """The run's metadata entry ``offboard``: :meth:`report` as a JSON string."""

        return {"offboard": json.dumps(self.report())}


def _int(x: float) -> int:
    """A MAVLink float parameter as an integer (-1 where it is NaN or infinite: unused)."""
    return int(x) if math.isfinite(x) else -1


@dataclass
class _Stats:
    """The endpoint's counters (datagrams, messages, commands)."""

    frames: int = 0
    sent: int = 0
    send_errors: int = 0
    received: int = 0
    commands: int = 0
    bad: int = 0
    unsupported: int = 0
    other_system: int = 0
    lockstep_timeouts: int = 0
    unsupported_ids: set = field(default_factory=set)

    def as_dict(self) -> dict:
        """The counters, and the unsupported command ids as a sorted list (JSON)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "unsupported_ids"}
        out["unsupported_commands"] = sorted(self.unsupported_ids)
        return out


def resting_height(model, body: str = "quadrotor") -> float:
    """Height [m] of ``body``'s origin (its centre of mass) when it rests level on the
    ground plane z = 0: the lowest point of its colliding geoms (their bounding boxes, in
    the body frame, level) below the origin. The MJCF is the source of the geometry."""
    import mujoco

    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if b < 0:
        raise ValueError(f"resting_height: no body {body!r} in the model")
    low = math.inf
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != b or not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        # geom_aabb: centre (3) and half-sizes (3) in the geom's frame, which is level here.
        c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        low = min(low, float(model.geom_pos[g, 2] + c[2] - h[2]))
    if not math.isfinite(low):
        raise ValueError(f"resting_height: body {body!r} has no colliding geom")
    return -low
