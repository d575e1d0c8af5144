"""The offboard endpoint (issue #28): a MAVLink client arms, takes off, flies offboard
setpoints, loses its stream, lands; pymavlink sends raw messages in lockstep here (type
masks, a stream that stops, bad messages), MAVSDK flies an orbit in test_offboard_mavsdk.

The run is a subprocess (`standoff-mj run --offboard ... --lockstep`): the client answers
every telemetry frame with one message, so the run is deterministic and every check is
on our own log.
"""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav2

from standoff_mj.links.offboard import (
    Mode,
    OffboardParams,
    VehicleCommander,
    parse_setpoint,
    px4_custom_mode,
)

ROOT = Path(__file__).resolve().parents[1]
STREAM_HZ = 10.0  # telemetry frames per simulated second (lockstep: one client message each)
HZ = int(STREAM_HZ)
IGN_POS, IGN_VEL, IGN_ACC = 0b111, 0b111 << 3, 0b111 << 6
IGN_YAW, IGN_RATE = 1 << 10, 1 << 11


class Client:
    """A raw pymavlink ground station on UDP: receives the vehicle's telemetry, sends one
    message per frame (lockstep)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.25)
        self.port = self.sock.getsockname()[1]
        self.mav = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.peer = None
        self.acks: list[tuple[int, int]] = []
        self.hb = None  # the newest HEARTBEAT
        self.lpos = None  # the newest LOCAL_POSITION_NED
        self.follow = None  # the newest FOLLOW_TARGET

    proc: subprocess.Popen | None = None  # the run: its exit ends the client's wait

    def frame(self) -> bool:
        """Read until a frame's last message (FOLLOW_TARGET); False when the run ended (its
        process exited) or sent nothing for 20 s."""
        waited = 0.0
        while True:
            try:
                data, self.peer = self.sock.recvfrom(65535)
            except TimeoutError:
                waited += self.sock.gettimeout()
                if (self.proc is not None and self.proc.poll() is not None) or waited >= 20.0:
                    return False
                continue
            for m in self.mav.parse_buffer(data) or []:
                kind = m.get_type()
                if kind == "HEARTBEAT":
                    self.hb = m
                elif kind == "COMMAND_ACK":
                    self.acks.append((m.command, m.result))
                elif kind == "LOCAL_POSITION_NED":
                    self.lpos = m
                elif kind == "FOLLOW_TARGET":
                    self.follow = m
                    return True

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.peer)
        self.mav.seq = (self.mav.seq + 1) % 256

    def raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.peer)

    def command(self, cmd: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(1, 1, cmd, 0, *p))

    def setpoint(self, mask: int, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), yaw=0.0,
                 rate=0.0, frame=mav2.MAV_FRAME_LOCAL_NED, sysid=1) -> None:  # fmt: skip
        self.send(self.mav.set_position_target_local_ned_encode(
            0, sysid, 1, frame, mask, *pos, *vel, 0.0, 0.0, 0.0, yaw, rate))  # fmt: skip

    def armed(self) -> bool:
        return bool(self.hb.base_mode & mav2.MAV_MODE_FLAG_SAFETY_ARMED)


def _script(c: Client) -> dict:
    """The flight, one message per frame; returns what the client saw at each phase."""
    seen: dict = {"phase_frames": {}}
    vel_only = IGN_POS | IGN_ACC | IGN_RATE  # velocity + yaw (MAVSDK's set_velocity_ned)
    pos_only = IGN_VEL | IGN_ACC | IGN_RATE
    hover = (0.0, 0.0, 0.0)
    n = 0

    def step(send) -> None:
        nonlocal n
        assert c.frame(), f"the run ended early, at frame {n}"
        n += 1
        send()

    def until(cond, send, limit: int, phase: str) -> None:
        for _ in range(limit):
            step(send)
            if cond():
                seen["phase_frames"][phase] = n
                return
        raise AssertionError(f"{phase}: not reached in {limit} frames")

    sp0 = lambda: c.setpoint(vel_only, vel=hover, yaw=0.0)  # noqa: E731
    step(lambda: c.command(mav2.MAV_CMD_DO_SET_MODE, 1, 6, 0))  # offboard before any setpoint
    step(sp0)
    step(lambda: c.command(mav2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, math.nan, math.nan, math.nan))
    step(lambda: c.command(mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    until(c.armed, sp0, 3 * HZ, "armed")  # the heartbeat: at the mode change
    step(lambda: c.command(mav2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, math.nan, math.nan, math.nan))
    hold = px4_custom_mode(Mode.HOLD)
    until(lambda: c.hb.custom_mode == hold and -c.lpos.z > 9.0, sp0, 40 * HZ, "took off")
    step(lambda: c.command(mav2.MAV_CMD_DO_SET_MODE, 1, 6, 0))  # now with a setpoint stream
    seen["offboard_at"] = n
    # Bad messages, none of which may change or stop the run: garbage and a setpoint for
    # another system (neither is a command: they ride along with the frame's message), then
    # one frame each (lockstep takes one command a frame): a frame we do not fly, a NaN
    # where the mask says use, a mask that uses nothing, a command we do not know.
    c.raw(b"\xfd\x09garbage-not-mavlink")
    c.setpoint(vel_only, vel=(5.0, 0.0, 0.0), sysid=7)
    step(lambda: c.setpoint(vel_only, vel=(1.0, 0.0, 0.0), frame=mav2.MAV_FRAME_BODY_FRD))
    step(lambda: c.setpoint(vel_only, vel=(math.nan, 0.0, 0.0)))
    step(lambda: c.setpoint(0xFFF))
    step(lambda: c.command(mav2.MAV_CMD_DO_SET_SERVO, 1, 1500))
    # Velocity + yaw: 3 m/s north, nose east (NED yaw pi/2 = ENU yaw 0), for 12 s.
    north = lambda: c.setpoint(vel_only, vel=(3.0, 0.0, 0.0), yaw=math.pi / 2)  # noqa: E731
    for _ in range(int(12 * STREAM_HZ)):
        step(north)
    seen["north_end"] = n
    # Position only: to 20 m east, 15 m up (NED z = -15) of the world origin's NED frame.
    p = (c.lpos.x, c.lpos.y + 20.0, -15.0)
    seen["position_sp"] = p
    go = lambda: c.setpoint(pos_only, pos=p, yaw=0.0)  # noqa: E731

    def settled() -> bool:  # within 0.3 m and slower than 0.1 m/s (not passing through)
        lp = c.lpos
        return math.dist((lp.x, lp.y, lp.z), p) < 0.3 and math.hypot(lp.vx, lp.vy, lp.vz) < 0.1

    until(settled, go, 40 * HZ, "at point")
    for _ in range(int(3 * STREAM_HZ)):
        step(go)
    seen["at_point_end"] = n
    # Yaw rate (yaw masked): 0.3 rad/s clockwise seen from above (NED), standing still.
    spin = lambda: c.setpoint(IGN_POS | IGN_ACC | IGN_YAW, rate=0.3)  # noqa: E731
    for _ in range(int(4 * STREAM_HZ)):
        step(spin)
    seen["spin_end"] = n
    # The stream stops (other messages keep the lockstep going): hold after 1 s.
    ask = lambda: c.command(mav2.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 1e5)  # noqa: E731
    until(lambda: c.hb.custom_mode == hold, ask, 5 * HZ, "stream lost")
    step(lambda: c.command(mav2.MAV_CMD_NAV_LAND))
    until(lambda: not c.armed(), ask, 60 * HZ, "landed and disarmed")
    while c.frame():  # to the end of the run
        ask()
    seen["acks"] = c.acks
    return seen


def _fly(out: Path) -> dict:
    """The script against a fresh lockstep run of paper-2d-static writing to ``out``."""
    c = Client()
    cmd = [sys.executable, "-m", "standoff_mj", "run", "paper-2d-static", "--set",
           "duration=80", "--set", "uav.position=[30.0, 0.0, 100.0]", "--no-plots",
           "--out", str(out), "--offboard", f"udp://127.0.0.1:{c.port}", "--lockstep",
           "--stream-hz", str(STREAM_HZ), "--lockstep-timeout", "5"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    c.proc = proc
    try:
        seen = _script(c)
        _, se = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    log = np.load(out / "log.npz")
    meta = json.loads(str(log["offboard"]))
    return {"seen": seen, "log": log, "meta": meta, "rc": proc.returncode, "stderr": se}


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    return _fly(tmp_path_factory.mktemp("offboard") / "run")


def test_the_run_ends_in_time_with_its_log(flight):
    # Lockstep: the run ends at its duration (80 s), never on a timeout (the client
    # answered every frame), and its log is saved.
    assert flight["log"]["t"][-1] == pytest.approx(80.0), flight["stderr"]
    assert flight["meta"]["lockstep_timeouts"] == 0, flight["stderr"]
    assert flight["rc"] in (0, 1), flight["stderr"]  # 1: not converged (nobody flew our law)


def test_offboard_needs_a_setpoint_stream_and_takeoff_needs_arming(flight):
    acks = flight["seen"]["acks"]
    set_mode = [r for c, r in acks if c == mav2.MAV_CMD_DO_SET_MODE]
    takeoff = [r for c, r in acks if c == mav2.MAV_CMD_NAV_TAKEOFF]
    # Offboard without setpoints, then with a stream: denied, accepted (PX4's rule).
    assert set_mode[:2] == [mav2.MAV_RESULT_DENIED, mav2.MAV_RESULT_ACCEPTED]
    assert takeoff == [mav2.MAV_RESULT_DENIED, mav2.MAV_RESULT_ACCEPTED]  # disarmed, armed
    assert (mav2.MAV_CMD_DO_SET_SERVO, mav2.MAV_RESULT_UNSUPPORTED) in acks
    assert (mav2.MAV_CMD_NAV_LAND, mav2.MAV_RESULT_ACCEPTED) in acks


def test_bad_messages_are_counted_and_change_nothing(flight):
    m = flight["meta"]
    v = m["vehicles"][0]
    # Three refused setpoints (body frame, NaN, all masked); the one for system 7 and the
    # garbage datagram are counted apart. None ended or changed the flight (next tests).
    assert v["setpoints_rejected"] == 3
    assert m["other_system"] == 1
    assert m["bad"] >= 1
    assert m["unsupported"] == 1


def _window(flight, f0, f1):
    """Log rows between client frames f0 and f1 (frame k is at t = (k - 1) / STREAM_HZ)."""
    t = flight["log"]["t"]
    return (t >= (f0 - 1) / STREAM_HZ) & (t <= (f1 - 1) / STREAM_HZ)


def test_takeoff_reaches_the_default_altitude_on_the_ground_start(flight):
    log, pf = flight["log"], flight["seen"]["phase_frames"]
    z = log["uav_pos"][:, 2]
    assert z[0] == pytest.approx(0.05, abs=1e-6)  # resting on the collision box
    # Before arming, the vehicle sits (disarmed: rotors cut): within 1 cm of rest.
    armed_at = (pf["armed"] - 1) / STREAM_HZ
    assert np.all(np.abs(z[log["t"] < armed_at] - 0.05) < 0.01)
    # 10 m above the ground (OffboardParams.takeoff_altitude), hold within 0.5 m.
    w = _window(flight, pf["took off"], flight["seen"]["offboard_at"])
    assert np.all(np.abs(z[w] - 10.05) < 0.5)


def test_velocity_setpoint_with_yaw_is_flown(flight):
    log, s = flight["log"], flight["seen"]
    # The last 2 s of the 12 s at 3 m/s north. Our velocity loop (PI, tuned for the
    # guidance) takes a step with ~8 % overshoot that decays with a ~3.3 s time constant
    # (measured: 0.25 m/s over at 4 s, 0.07 m/s at 8 s), so 0.1 m/s after 10 s is ~3x
    # what is left then; no wind, ideal sensors.
    w = _window(flight, s["north_end"] - 2 * HZ, s["north_end"])
    v = log["uav_vel"][w]
    assert np.all(np.abs(v[:, 1] - 3.0) < 0.1)  # ENU y = north
    assert np.all(np.abs(v[:, 0]) < 0.1)
    q = log["uav_quat"][w]
    yaw = np.arctan2(
        2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2)
    )
    assert np.all(np.abs(yaw) < math.radians(3))  # nose east: ENU yaw 0


def test_position_setpoint_is_reached_and_held(flight):
    log, s = flight["log"], flight["seen"]
    n, e, d = s["position_sp"]
    w = _window(flight, s["phase_frames"]["at point"], s["at_point_end"])
    p = log["uav_pos"][w]
    err = np.linalg.norm(p - np.array([e, n, -d]), axis=1)
    assert np.all(err < 0.3)  # the client's own arrival test, then held 3 s


def test_yaw_rate_setpoint_is_flown(flight):
    log, s = flight["log"], flight["seen"]
    # NED yaw rate +0.3 rad/s (clockwise from above) is ENU -0.3 rad/s about +z. The last
    # 2 s of the 4 s: the heading loop has settled (its step takes < 1 s); level hover, so
    # the body z rate is the yaw rate to cos(tilt) ~ 1 - 1e-4. Within 0.03 rad/s (10 %).
    w = _window(flight, s["spin_end"] - 2 * HZ, s["spin_end"])
    assert np.all(np.abs(log["uav_rate"][w, 2] + 0.3) < 0.03)
    assert np.all(np.linalg.norm(log["uav_vel"][w, :2], axis=1) < 0.2)  # standing still


def test_a_stream_that_stops_falls_back_to_hold(flight):
    log, s, m = flight["log"], flight["seen"], flight["meta"]
    events = m["vehicles"][0]["events"]
    assert any("setpoint stream lost" in e for e in events), events
    # The switch came 1 s (COM_OF_LOSS_T) after the last setpoint (received with frame
    # spin_end, at t = (frame - 1) / STREAM_HZ), at the next velocity-loop tick (50 Hz).
    t_last = (s["spin_end"] - 1) / STREAM_HZ
    t_lost = float(next(e for e in events if "stream lost" in e).split(" s:")[0])
    assert 1.0 < t_lost - t_last <= 1.0 + 1.0 / 50.0 + 1e-6
    # Then it holds where it was: within 0.2 m until the client's land command.
    t_land = float(next(e for e in events if "mode land" in e).split(" s:")[0])
    assert t_land > t_lost
    w = (log["t"] >= t_lost) & (log["t"] < t_land)
    p = log["uav_pos"][w]
    assert np.linalg.norm(p - p[0], axis=1).max() < 0.2


def test_land_touches_down_softly_and_disarms(flight):
    log, m = flight["log"], flight["meta"]
    events = m["vehicles"][0]["events"]
    assert any(e.endswith("disarmed") for e in events), events
    assert flight["log"]["uav_pos"][-1, 2] == pytest.approx(0.05, abs=0.01)
    # The descent at the land speed (0.7 m/s, MPC_LAND_SPEED): after the land command the
    # vehicle never sinks faster than 0.8 m/s (the velocity loop's overshoot of the step
    # from hover is under 0.1 m/s) and touches down at under 0.3 m/s (landed_speed).
    t = log["t"]
    land_at = float(next(e for e in events if "mode land" in e).split(" s:")[0])
    after = t >= land_at
    assert log["uav_vel"][after, 2].min() > -0.8
    touch = float(next(e for e in events if e.endswith("landed")).split(" s:")[0])
    i = int(np.searchsorted(t, touch))
    assert abs(log["uav_vel"][i, 2]) < 0.3


def test_lockstep_makes_the_run_deterministic(flight, tmp_path):
    # The same client against a second run: the logs are bit-identical.
    out = tmp_path / "again"
    _fly(out)
    a, b = flight["log"], np.load(out / "log.npz")
    for k in ("uav_pos", "uav_vel", "uav_quat", "rotor_cmd"):
        assert np.array_equal(a[k], b[k]), k


# ------------------------------------------------------------------ the rules, in process
def _cmd() -> VehicleCommander:
    return VehicleCommander(OffboardParams(), ground_z=0.05, yaw0=0.0)


def test_arming_in_the_air_is_denied_and_disarming_needs_force():
    c = _cmd()
    assert c.arm(0.0, True) is None
    c.takeoff(0.0, (0, 0, 0.05), math.nan, 0.0)
    c.command(0.1, (0.0, 0.0, 0.05))
    c.command(0.2, (0.0, 0.0, 5.0))  # in the air now
    assert not c.landed
    assert "force" in c.arm(0.3, False)
    assert c.arm(0.3, False, force=True) is None and not c.armed


def test_setpoint_parsing_honours_the_mask_and_converts_to_enu():
    m = mav2.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mav2.MAV_FRAME_LOCAL_NED, IGN_ACC | IGN_RATE, 1.0, 2.0, -3.0,
        4.0, 5.0, -6.0, 0, 0, 0, 0.0, 0.0)  # fmt: skip
    sp = parse_setpoint(m, 1.5)
    assert sp.position_w == (2.0, 1.0, 3.0) and sp.velocity_w == (5.0, 4.0, 6.0)
    assert sp.accel_w is None and sp.yaw_rate is None
    assert sp.yaw == pytest.approx(math.pi / 2)  # NED yaw 0 (north) = ENU +y
    partial = mav2.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mav2.MAV_FRAME_LOCAL_NED, 0b001 | IGN_VEL | IGN_ACC, 0, 0, 0, 0, 0, 0,
        0, 0, 0, 0.0, 0.0)  # fmt: skip
    assert "some axes" in parse_setpoint(partial, 0.0)


def test_a_silent_client_leaves_the_vehicle_on_the_ground(tmp_path):
    # Nobody answers: free-running, the vehicle stays disarmed and the run ends normally.
    out = tmp_path / "alone"
    r = subprocess.run(
        [sys.executable, "-m", "standoff_mj", "run", "paper-2d-static", "--set", "duration=2",
         "--no-plots", "--out", str(out), "--offboard", "udp://127.0.0.1:9"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode in (0, 1), r.stderr
    z = np.load(out / "log.npz")["uav_pos"][:, 2]
    assert np.all(np.abs(z - 0.05) < 0.01)


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--offboard", "tcp://127.0.0.1:5"], "udp://"),
        (["--lockstep"], "--offboard"),
        (["--offboard", "udp://127.0.0.1:5", "--lockstep", "--realtime"], "choose one"),
        (["--offboard", "udp://127.0.0.1:5", "--offboard-port", "70000"], "70000"),
        (["--offboard", "udp://127.0.0.1:5", "--lockstep-timeout", "-1"], "-1"),
    ],
)
def test_bad_offboard_flags_exit_2_naming_the_value(flags, needle, tmp_path):
    out = tmp_path / "never"
    r = subprocess.run([sys.executable, "-m", "standoff_mj", "run", "paper-2d-static",
                        "--out", str(out), *flags],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr
    assert not out.exists()


def test_a_fleet_is_one_system_per_vehicle(tmp_path):
    # coop-2d-moving, 3 vehicles: systems 1, 2, 3 each send their own heartbeat; a client
    # that arms and launches system 2 only flies vehicle 1, and the others stay on the
    # ground, disarmed, at their start offsets (0, -150 m) apart.
    out = tmp_path / "fleet"
    c = Client()
    cmd = [sys.executable, "-m", "standoff_mj", "run", "coop-2d-moving", "--set", "duration=9",
           "--no-plots", "--out", str(out), "--offboard", f"udp://127.0.0.1:{c.port}",
           "--lockstep", "--stream-hz", str(STREAM_HZ), "--lockstep-timeout", "5"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    heard: set[int] = set()
    try:
        n = 0
        while True:
            try:
                data, c.peer = c.sock.recvfrom(65535)
            except TimeoutError:
                if proc.poll() is not None:
                    break  # the run ended
                continue
            except OSError:
                break
            last = False
            for m in c.mav.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT":
                    heard.add(m.get_srcSystem())
                # The frame's last message: the last vehicle's FOLLOW_TARGET.
                last |= m.get_type() == "FOLLOW_TARGET" and m.get_srcSystem() == 3
            if not last:
                continue
            n += 1
            if n == 2:
                c.send(c.mav.command_long_encode(2, 1, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                 1, 0, 0, 0, 0, 0, 0))  # fmt: skip
            elif n == 3:
                c.send(c.mav.command_long_encode(2, 1, mav2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0,
                                                 0, math.nan, math.nan, math.nan))  # fmt: skip
            else:
                c.setpoint(IGN_POS | IGN_ACC | IGN_RATE, sysid=2)  # keeps the lockstep going
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert heard == {1, 2, 3}
    log = np.load(out / "log.npz")
    assert log["t"][-1] == pytest.approx(9.0), err
    z = log["fleet_pos"][:, :, 2]
    assert np.all(np.abs(z[:, [0, 2]] - 0.05) < 0.01)  # never armed: on the ground
    assert z[-1, 1] > 9.0  # took off at 1.5 m/s from ~0.3 s: at its 10 m by ~7 s
    y0 = log["fleet_pos"][0, :, 1]
    assert np.allclose(np.diff(y0), -150.0)  # on the ground at the start offsets


def test_lockstep_takes_one_command_a_frame_in_arrival_order():
    # Three messages arrive at once: a heartbeat (no command) and two setpoints. A lockstep
    # frame takes the heartbeat and the first setpoint; the second waits for the next
    # frame, whatever the timing of their arrival (the determinism test's premise).
    from standoff_mj.links import DEFAULT_ORIGIN
    from standoff_mj.links.offboard import OffboardEndpoint

    ep = OffboardEndpoint(("127.0.0.1", 9), ground_z=0.05, origin=DEFAULT_ORIGIN, lockstep=True)
    try:
        mav = mav2.MAVLink(None, srcSystem=255)
        hb = mav.heartbeat_encode(6, 8, 0, 0, 0)
        sp = [mav.set_position_target_local_ned_encode(0, 1, 1, 1, IGN_POS | IGN_ACC | IGN_RATE,
              0, 0, 0, float(k), 0, 0, 0, 0, 0, 0.0, 0.0) for k in (1, 2)]  # fmt: skip
        ep._inbox.extend([hb, *sp])
        assert ep._take(one_command=True) and ep.pending == 1
        assert ep.vehicles[0].commander.setpoint.velocity_w == (0.0, 1.0, 0.0)  # NED x = north
        assert ep._take(one_command=True) and ep.pending == 0
        assert ep.vehicles[0].commander.setpoint.velocity_w == (0.0, 2.0, 0.0)
        assert not ep._take(one_command=True)  # nothing left: the frame would wait
    finally:
        ep.close()
