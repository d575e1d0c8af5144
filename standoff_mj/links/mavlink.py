"""MAVLink 2 telemetry (pymavlink, common dialect) of a loop frame, for ground stations.

Per frame: ``GLOBAL_POSITION_INT``, ``ATTITUDE``, ``VFR_HUD`` of the UAV (true state) and
``ADSB_VEHICLE`` of the true target (a ground station such as QGroundControl draws ADS-B
traffic on its map, so both appear); once per simulated second (and on the first frame)
``HEARTBEAT`` (a quadrotor, armed, guided) and ``SYS_STATUS`` (no battery model: unknown).
Conventions are MAVLink's: position WGS-84 (degE7, mm), velocities NED [cm/s], attitude
roll/pitch/yaw of body FRD against NED [rad], body rates FRD [rad/s];
``GLOBAL_POSITION_INT.hdg`` [cdeg] and ``VFR_HUD.heading`` [deg] are that yaw from north,
clockwise, as the spec defines them (the heading, not the course over ground: that one
follows from ``vx``, ``vy``; no ``GPS_RAW_INT`` is sent);
``time_boot_ms`` is the simulated time [ms], so packets depend on the run only.
Heights are above the WGS-84 ellipsoid (no geoid model); ``relative_alt`` is above the
ground plane (``z``).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink2

from standoff_mj.frames import (
    enu_to_ned_vec,
    euler_zyx_from_quat,
    flu_to_frd_vec,
    quat_enu_flu_to_ned_frd,
)
from standoff_mj.links.geodetic import GeodeticOrigin, enu_to_geodetic
from standoff_mj.links.rotors import RotorDisplay
from standoff_mj.signals import Frame

__all__ = ["MavlinkEncoder", "FleetMavlinkEncoder", "DEFAULT_TARGET_ICAO"]

DEFAULT_TARGET_ICAO = 0x5D0001  # any 24-bit address; not a real aircraft's
_ADSB_FLAGS = (
    mavlink2.ADSB_FLAGS_VALID_COORDS
    | mavlink2.ADSB_FLAGS_VALID_ALTITUDE
    | mavlink2.ADSB_FLAGS_VALID_HEADING
    | mavlink2.ADSB_FLAGS_VALID_VELOCITY
    | mavlink2.ADSB_FLAGS_VALID_CALLSIGN
)
_BASE_MODE = (
    mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    | mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
    | mavlink2.MAV_MODE_FLAG_AUTO_ENABLED
)


def _cdeg(yaw: float) -> int:
    """A NED yaw [rad] (from north, clockwise) as a heading [cdeg, 0..35999]."""
    return int(round(math.degrees(yaw) * 100.0)) % 36000


def _i(x: float, lo: int, hi: int) -> int:
    """Round to an int within the field's range."""
    return max(lo, min(hi, int(round(x))))


class MavlinkEncoder:
    """Frame -> the MAVLink 2 packets of one telemetry tick (see the module docstring).

    origin: the world origin on the globe; rotors: for the VFR_HUD throttle (None: 0 %);
    sysid, compid: the sender's system and component ids [1, 255];
    target_icao: the target's ADS-B address (24 bit); target_callsign: up to 8 characters.
    """

    def __init__(
        self,
        origin: GeodeticOrigin,
        rotors: RotorDisplay | None = None,
        sysid: int = 1,
        compid: int = mavlink2.MAV_COMP_ID_AUTOPILOT1,
        target_icao: int = DEFAULT_TARGET_ICAO,
        target_callsign: str = "TARGET",
    ) -> None:
        for name, value in (("sysid", sysid), ("compid", compid)):
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 255:
                raise ValueError(f"MavlinkEncoder.{name} must be an integer in [1, 255], "
                                 f"got {value!r}")  # fmt: skip
        if not 0 <= target_icao < 1 << 24:
            raise ValueError(f"MavlinkEncoder.target_icao must be 24-bit, got {target_icao!r}")
        if len(target_callsign) > 8 or not target_callsign.isascii():
            raise ValueError(f"MavlinkEncoder.target_callsign: at most 8 ASCII characters, "
                             f"got {target_callsign!r}")  # fmt: skip
        self.origin, self.rotors = origin, rotors
        self.sysid, self.compid = sysid, compid
        self.target_icao, self.target_callsign = target_icao, target_callsign
        self.reset()

    def reset(self) -> None:
        """Restart the sequence numbers and the heartbeat clock."""
        self._mav = mavlink2.MAVLink(None, srcSystem=self.sysid, srcComponent=self.compid)
        self._next_heartbeat = -math.inf

    def encode(self, frame: Frame) -> list[bytes]:
        """The packets of ``frame``, one MAVLink message each (one UDP datagram each)."""
        mav = self._mav
        msgs = []
        t = frame.t
        ms = _i(t * 1000.0, 0, 2**32 - 1)
        if t >= self._next_heartbeat:
            self._next_heartbeat = math.floor(t) + 1.0
            msgs += self.status_messages(frame)
        v = frame.vehicle
        lat, lon, alt = enu_to_geodetic(self.origin, v.position_w)
        vn, ve, vd = enu_to_ned_vec(v.velocity_w)
        roll, pitch, yaw = euler_zyx_from_quat(quat_enu_flu_to_ned_frd(v.quat_wb))
        # The spec's hdg is the heading (yaw), not the course: a hovering quadrotor has a
        # heading but no course, and a crabbing one a course that is not its heading.
        hdg = _cdeg(yaw)
        p, q, r = flu_to_frd_vec(v.rate_b)
        i32 = (-(2**31), 2**31 - 1)
        i16 = (-(2**15), 2**15 - 1)
        msgs.append(
            mav.global_position_int_encode(
                ms,
                _i(lat * 1e7, *i32),
                _i(lon * 1e7, *i32),
                _i(alt * 1e3, *i32),
                _i(v.position_w[2] * 1e3, *i32),
                _i(vn * 100.0, *i16),
                _i(ve * 100.0, *i16),
                _i(vd * 100.0, *i16),
                hdg,
            )  # fmt: skip
        )
        msgs.append(mav.attitude_encode(ms, roll, pitch, yaw, p, q, r))
        ground = math.hypot(vn, ve)
        thrusts = frame.rotor_thrusts
        throttle = self.rotors.throttle(thrusts) if self.rotors is not None and thrusts else 0.0
        heading_deg = (hdg + 50) // 100 % 360  # the same heading, rounded to whole degrees
        airspeed = math.sqrt(vn * vn + ve * ve + vd * vd)  # no air data: the ground speed
        msgs.append(
            mav.vfr_hud_encode(
                airspeed, ground, heading_deg, _i(throttle * 100.0, 0, 100), alt, -vd
            )
        )
        ts = frame.target
        tlat, tlon, talt = enu_to_geodetic(self.origin, ts.position_w)
        tn, te, td = enu_to_ned_vec(ts.velocity_w)
        msgs.append(
            mav.adsb_vehicle_encode(
                self.target_icao,
                _i(tlat * 1e7, *i32),
                _i(tlon * 1e7, *i32),
                mavlink2.ADSB_ALTITUDE_TYPE_GEOMETRIC,
                _i(talt * 1e3, *i32),
                _i(math.degrees(0.5 * math.pi - ts.yaw) * 100.0, -(2**31), 2**31) % 36000,
                _i(math.hypot(tn, te) * 100.0, 0, 65535),
                _i(-td * 100.0, *i16),
                self.target_callsign.encode("ascii"),
                mavlink2.ADSB_EMITTER_TYPE_SERVICE_SURFACE,
                0,
                _ADSB_FLAGS,
                0,
            )  # fmt: skip
        )
        msgs += self.more_messages(frame, ms)
        return self.pack(msgs)

    def pack(self, msgs: list) -> list[bytes]:
        """The wire bytes of ``msgs`` (MAVLink message objects), one packet each, numbered
        in this sender's sequence."""
        mav = self._mav
        out = []
        for m in msgs:
            out.append(m.pack(mav))
            mav.seq = (mav.seq + 1) % 256  # what MAVLink.send does after packing
        return out

    def status_messages(self, frame: Frame) -> list:
        """The once-a-second messages: ``HEARTBEAT`` (a quadrotor, armed, guided) and
        ``SYS_STATUS``. A subclass with modes (the offboard endpoint) says its own."""
        mav = self._mav
        hb = mav.heartbeat_encode(
            mavlink2.MAV_TYPE_QUADROTOR,
            mavlink2.MAV_AUTOPILOT_GENERIC,
            _BASE_MODE,
            0,
            mavlink2.MAV_STATE_ACTIVE,
        )
        # No battery model: voltage UINT16_MAX, current and remaining -1 (unknown).
        return [hb, mav.sys_status_encode(0, 0, 0, 0, 65535, -1, -1, 0, 0, 0, 0, 0, 0)]

    def more_messages(self, frame: Frame, time_boot_ms: int) -> list:
        """Further messages of every tick (none here; the offboard endpoint adds its own)."""
        return []


class FleetMavlinkEncoder:
    """Every vehicle of a fleet as its own MAVLink system: vehicle ``i`` is
    :class:`MavlinkEncoder` with system id ``sysid + i`` (its own sequence and heartbeat);
    the target goes out once, with vehicle 0's packets. One vehicle: exactly
    :class:`MavlinkEncoder`'s packets."""

    def __init__(self, n: int, origin: GeodeticOrigin, rotors: RotorDisplay | None = None,
                 sysid: int = 1, compid: int = 1) -> None:  # fmt: skip
        if not 1 <= n or sysid + n - 1 > 255:
            raise ValueError(f"FleetMavlinkEncoder: {n} vehicles from system id {sysid} pass 255")
        self.encoders = [MavlinkEncoder(origin, rotors, sysid + i, compid) for i in range(n)]

    def reset(self) -> None:
        for e in self.encoders:
            e.reset()

    def encode(self, frame: Frame) -> list[bytes]:
        """Vehicle 0's packets (a single frame)."""
        return self.encoders[0].encode(frame)

    def encode_fleet(self, frames) -> list[bytes]:
        """The packets of every vehicle's frame, in vehicle order; the target's ADS-B only
        in vehicle 0's (the others would repeat it under their own system ids)."""
        out = self.encoders[0].encode(frames[0])
        for e, fr in zip(self.encoders[1:], frames[1:], strict=False):
            out += [p for p in e.encode(fr) if not _is_adsb(p)]
        return out


def _is_adsb(packet: bytes) -> bool:
    """Whether a MAVLink 2 packet is ADSB_VEHICLE (message id in bytes 7-9)."""
    return int.from_bytes(packet[7:10], "little") == mavlink2.MAVLINK_MSG_ID_ADSB_VEHICLE
