"""Live links (issue 17): what we send, decoded by third-party parsers only
(flightgear-python's FDM v24 structure, pymavlink's MAVLink 2 parser), against log.npz;
the stream never changes a run; replay sends the live run's packets; real-time pacing;
bad input exits 2."""

import math
import select
import socket
import threading
import time
from contextlib import contextmanager

import numpy as np
import pytest
from flightgear_python.fdm_v24 import fdm_struct
from pymavlink.dialects.v20 import common as mavlink2

from standoff_mj import build_rollout, frames
from standoff_mj.app import cli
from standoff_mj.links import (
    DEFAULT_ORIGIN,
    FlightGearEncoder,
    GeodeticOrigin,
    Link,
    LinkObserver,
    MavlinkEncoder,
    RealTimePacer,
    RotorDisplay,
    UdpSender,
    fdm_packet,
    parse_endpoint,
)
from standoff_mj.links.geodetic import enu_to_geodetic, geodetic_to_enu
from standoff_mj.sim.log import Log

FT = 0.3048
PRESET = "stop-and-go"  # a 6-DOF preset without a kinematic section (camera + EKF)
ORIGIN = GeodeticOrigin(47.3769, 8.5417, 408.0)  # not the default: the option is used


# ----------------------------------------------------------------------------- helpers
class _Recorder:
    def __init__(self):
        self.packets = []

    def send(self, data):
        self.packets.append(bytes(data))
        return True


@contextmanager
def _receivers(n):
    """n UDP sockets on 127.0.0.1 (ephemeral ports), drained by a thread into lists."""
    socks = []
    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)  # capped by the kernel
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        socks.append(s)
    got = {s: [] for s in socks}
    stop = threading.Event()

    def drain():
        while not stop.is_set():
            ready, _, _ = select.select(socks, [], [], 0.05)
            for s in ready:
                for _ in range(10000):  # bounded: at most this many per wake-up
                    try:
                        got[s].append(s.recv(65535))
                    except BlockingIOError:
                        break

    th = threading.Thread(target=drain, daemon=True)
    th.start()
    try:
        yield [s.getsockname()[1] for s in socks], [got[s] for s in socks]
    finally:
        time.sleep(0.2)  # loopback delivery is immediate; let the thread drain the rest
        stop.set()
        th.join(timeout=5.0)
        for s in socks:
            s.close()


def _mav_decode(packets):
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = False
    out = []
    for p in packets:
        msgs = mav.parse_buffer(p)
        assert msgs is not None and len(msgs) == 1  # one message per datagram
        out.append(msgs[0])
    return out


def _quat_angle(q1, q2):
    """Rotation angle [rad] between two unit quaternions."""
    d = abs(float(np.dot(q1, q2)))
    return 2.0 * math.acos(min(1.0, d))


def _enu_quat_from_ned_euler(roll, pitch, yaw):
    return frames.quat_ned_frd_to_enu_flu(frames.quat_from_euler_zyx(roll, pitch, yaw))


# ----------------------------------------------------------------------------- conventions
def test_attitude_conventions_against_hand_derived_cases():
    # Level, nose east (ENU yaw 0): heading 90 deg in NED.
    r, p, y = frames.euler_zyx_from_quat(frames.quat_enu_flu_to_ned_frd((1.0, 0, 0, 0)))
    assert (r, p) == pytest.approx((0.0, 0.0), abs=1e-12) and y == pytest.approx(math.pi / 2)
    # Nose north (ENU yaw 90 deg): heading 0.
    q = frames.quat_from_yaw(math.pi / 2)
    assert frames.euler_zyx_from_quat(frames.quat_enu_flu_to_ned_frd(q)) == pytest.approx(
        (0.0, 0.0, 0.0), abs=1e-12
    )
    # A negative rotation about the body left axis lifts the nose: NED pitch > 0.
    a = 0.2
    q = (math.cos(-a / 2), 0.0, math.sin(-a / 2), 0.0)
    assert frames.euler_zyx_from_quat(frames.quat_enu_flu_to_ned_frd(q))[1] == pytest.approx(a)
    # A positive rotation about body forward raises the left side: right roll, NED roll > 0.
    q = (math.cos(a / 2), math.sin(a / 2), 0.0, 0.0)
    assert frames.euler_zyx_from_quat(frames.quat_enu_flu_to_ned_frd(q))[0] == pytest.approx(a)
    # Euler round trip, and ENU<->NED attitude round trip.
    q = frames.quat_from_euler_zyx(0.3, -0.4, 2.5)
    assert frames.euler_zyx_from_quat(q) == pytest.approx((0.3, -0.4, 2.5), abs=1e-12)
    q_wb = frames.mat_to_quat(frames.quat_to_mat(frames.quat_from_euler_zyx(0.1, 0.2, -1.0)))
    back = frames.quat_ned_frd_to_enu_flu(frames.quat_enu_flu_to_ned_frd(q_wb))
    assert _quat_angle(back, q_wb) < 1e-12
    # FLU yaw rate +0.1 (turning left, from above CCW) = heading rate -0.1 at level.
    rates = frames.euler_rates_from_body_rates(0.0, 0.0, frames.flu_to_frd_vec((0, 0, 0.1)))
    assert rates == pytest.approx((0.0, 0.0, -0.1))
    # At 90 deg roll a body pitch rate q turns the heading: psi_dot = q sin(phi) / cos(theta).
    assert frames.euler_rates_from_body_rates(math.pi / 2, 0.0, (0.0, 0.2, 0.0)) == (
        pytest.approx((0.0, 0.0, 0.2), abs=1e-12)
    )


def test_geodetic_origin_validation_and_meridian_arc():
    with pytest.raises(ValueError, match="91"):
        GeodeticOrigin(91.0, 0.0)
    with pytest.raises(ValueError, match="-181"):
        GeodeticOrigin(0.0, -181.0)
    with pytest.raises(ValueError, match="outside"):
        GeodeticOrigin.parse("-90.5,0,0")
    assert GeodeticOrigin.parse("10,20") == GeodeticOrigin(10.0, 20.0, 0.0)
    # 1 km north of a point on the equator: the meridional radius of curvature there is
    # M = a (1 - e^2) (WGS-84), so the latitude is 1000 / M rad (to second order in 1/M).
    a, f = 6378137.0, 1 / 298.257223563
    m = a * (1 - f * (2 - f))
    lat, lon, h = enu_to_geodetic(GeodeticOrigin(0.0, 10.0, 0.0), (0.0, 1000.0, 0.0))
    assert lat == pytest.approx(math.degrees(1000.0 / m), rel=1e-6)
    assert lon == pytest.approx(10.0, abs=1e-12)
    # Round trip: far below 0.1 m (pymap3d's exact transforms in double precision).
    p = np.array([[-700.0, 250.0, 103.0], [1e4, -2e4, 5.0]])
    back = geodetic_to_enu(ORIGIN, *enu_to_geodetic(ORIGIN, p))
    assert np.abs(back - p).max() < 1e-6


# ----------------------------------------------------------------------------- packets
def test_fdm_packet_decodes_with_flightgear_python_v24():
    # Level, nose north, 10 m/s north and 2 m/s up, yaw rate +0.1 rad/s (FLU).
    q = frames.quat_from_yaw(math.pi / 2)
    pkt = fdm_packet(ORIGIN, (0.0, 0.0, 50.0), (0.0, 10.0, 2.0), q, (0.0, 0.0, 0.1), (6000.0,) * 4)
    assert len(pkt) == 408 == fdm_struct.sizeof()
    d = fdm_struct.parse(pkt)  # Const(24) in the structure: a wrong version raises
    assert d.version == 24
    assert math.degrees(d.lat_rad) == pytest.approx(ORIGIN.lat_deg, abs=1e-9)
    assert math.degrees(d.lon_rad) == pytest.approx(ORIGIN.lon_deg, abs=1e-9)
    assert d.alt_m == pytest.approx(ORIGIN.alt_m + 50.0, abs=1e-6)
    assert d.agl_m == pytest.approx(50.0)
    # float32 fields: 1e-6 relative is ~8 float32 ulps.
    assert (d.phi_rad, d.theta_rad, d.psi_rad) == pytest.approx((0, 0, 0), abs=1e-7)
    assert d.psidot_rad_per_s == pytest.approx(-0.1, rel=1e-6)
    assert d.v_north_ft_per_s == pytest.approx(10.0 / FT, rel=1e-6)
    assert d.v_east_ft_per_s == pytest.approx(0.0, abs=1e-5)
    assert d.v_down_ft_per_s == pytest.approx(-2.0 / FT, rel=1e-6)
    assert d.climb_rate_ft_per_s == pytest.approx(2.0 / FT, rel=1e-6)
    # Body FRD: forward 10 m/s, down -2 m/s.
    assert (d.v_body_u, d.v_body_v, d.v_body_w) == pytest.approx(
        (10.0 / FT, 0.0, -2.0 / FT), rel=1e-6, abs=1e-5
    )
    assert d.num_engines == 4 and list(d.rpm) == [6000.0] * 4
    assert all(s == "running" for s in d.eng_state)


def test_mavlink_packets_decode_with_pymavlink_and_carry_the_ids(scenario):
    s = scenario(PRESET, "duration=1")
    rec = _Recorder()
    enc = MavlinkEncoder(ORIGIN, RotorDisplay(12.5), sysid=42, compid=191)
    build_rollout(s, observers=[LinkObserver(25.0, [Link(enc, rec)])]).run()
    assert all(p[0] == 0xFD for p in rec.packets)  # MAVLink 2 magic
    msgs = _mav_decode(rec.packets)
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in msgs} == {(42, 191)}
    names = [m.get_type() for m in msgs]
    # 25 frames in 1 s; heartbeat + status on the first frame (once per simulated second).
    assert names.count("HEARTBEAT") == 1 and names.count("SYS_STATUS") == 1
    for k in ("GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "ADSB_VEHICLE"):
        assert names.count(k) == 25, k
    hb = next(m for m in msgs if m.get_type() == "HEARTBEAT")
    assert hb.type == mavlink2.MAV_TYPE_QUADROTOR
    seqs = [m.get_seq() for m in msgs]
    assert seqs == [i % 256 for i in range(len(msgs))]  # no gaps
    with pytest.raises(ValueError, match="256"):
        MavlinkEncoder(ORIGIN, sysid=256)


def test_mavlink_heading_is_the_attitude_yaw_not_the_course(scenario):
    """GLOBAL_POSITION_INT.hdg and VFR_HUD.heading are the heading (yaw) per the common
    message set, on a run whose course is undefined (hovering start) or differs from the
    yaw (paper-2d-moving crabs towards its orbit: up to 25 deg in the first 3 s)."""
    s = scenario("paper-2d-moving", "duration=3")
    rec = _Recorder()
    build_rollout(s, observers=[LinkObserver(25.0, [Link(MavlinkEncoder(ORIGIN), rec)])]).run()
    msgs = _mav_decode(rec.packets)
    gpi = [m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]
    hud = [m for m in msgs if m.get_type() == "VFR_HUD"]
    yaw = np.degrees([m.yaw for m in msgs if m.get_type() == "ATTITUDE"]) % 360.0
    assert len(gpi) == len(hud) == len(yaw) == 75

    def off(deg, ref=yaw):
        return np.abs((np.asarray(deg) - ref + 180.0) % 360.0 - 180.0)

    vn, ve = (np.array([[m.vx, m.vy] for m in gpi]) / 100.0).T
    moving = np.hypot(vn, ve) > 1.0
    # The run tells heading from course: at rest at the start (yaw 225 deg), and a course
    # (what hdg carried before) off the yaw by more than 10 deg while moving.
    assert np.hypot(vn[0], ve[0]) == 0.0 and yaw[0] == pytest.approx(225.0, abs=1e-4)
    assert off(np.degrees(np.arctan2(ve, vn))[moving], yaw[moving]).max() > 10.0
    hdg = np.array([m.hdg for m in gpi])
    assert hdg.min() >= 0 and hdg.max() <= 35999  # 65535 (unknown) is never needed
    # cdeg rounding 0.005 deg; float32 ATTITUDE.yaw ~1e-5 deg: 1e-4 deg of margin.
    assert off(hdg / 100.0).max() <= 0.005 + 1e-4
    # VFR_HUD.heading: that heading rounded to whole degrees (0.5 deg after the 0.005).
    assert off([m.heading for m in hud]).max() <= 0.5 + 0.005 + 1e-4


# ----------------------------------------------------------------------------- the run
@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """A CLI run streamed to three loopback receivers (FG UAV, FG target, MAVLink)."""
    out = tmp_path_factory.mktemp("live") / "run"
    with _receivers(3) as (ports, got):
        argv = ["run", PRESET, "--set", "duration=6", "--out", str(out),
                "--origin", "47.3769,8.5417,408",
                "--flightgear", f"127.0.0.1:{ports[0]}",
                "--flightgear-target", f"127.0.0.1:{ports[1]}",
                "--mavlink", f"127.0.0.1:{ports[2]}",
                "--mavlink-sysid", "7"]  # fmt: skip
        code = cli.main(argv)
    assert code in (0, 1)
    return out, Log.load_npz(out / "log.npz"), got


def test_live_flightgear_stream_agrees_with_the_log(live):
    out, log, (fg, fg_target, _) = live
    # The observer ticks at the log rate from t = 0; the log adds the final sample.
    assert len(fg) == len(fg_target) == len(log) - 1
    d = [fdm_struct.parse(p) for p in fg]
    lat = np.degrees([x.lat_rad for x in d])
    lon = np.degrees([x.lon_rad for x in d])
    alt = np.array([x.alt_m for x in d])
    n = len(d)
    pos = geodetic_to_enu(ORIGIN, lat, lon, alt)
    assert np.abs(pos - log.uav_pos[:n]).max() < 0.1  # the bound
    assert np.abs(pos - log.uav_pos[:n]).max() < 1e-4  # float64 lat/lon: far below it
    # Attitude: float32 angles, ~3e-7 rad each; 1e-5 rad leaves a margin of 30.
    err = [
        _quat_angle(_enu_quat_from_ned_euler(x.phi_rad, x.theta_rad, x.psi_rad), q)
        for x, q in zip(d, log.uav_quat[:n], strict=True)
    ]
    assert max(err) < 1e-5
    v_ned = np.array([[x.v_north_ft_per_s, x.v_east_ft_per_s, x.v_down_ft_per_s] for x in d])
    v_enu = frames.ned_to_enu(v_ned * FT)
    # float32 fps: relative 6e-8 of speeds <= 30 m/s, far below 1e-5 m/s.
    np.testing.assert_allclose(v_enu, log.uav_vel[:n], rtol=0, atol=1e-5)
    # Rotor speeds: the display law applied to the commands.
    rpm = np.array([list(x.rpm) for x in d])
    assert np.all((rpm >= 0) & (rpm <= 8000.0)) and rpm[5:].min() > 1000.0  # flying
    # The target stream: its true position.
    t = [fdm_struct.parse(p) for p in fg_target]
    tpos = geodetic_to_enu(
        ORIGIN, np.degrees([x.lat_rad for x in t]), np.degrees([x.lon_rad for x in t]),
        np.array([x.alt_m for x in t]),
    )  # fmt: skip
    assert np.abs(tpos - log.target_pos[:n]).max() < 1e-4
    assert all(x.num_engines == 0 for x in t)


def test_live_mavlink_stream_agrees_with_the_log(live):
    out, log, (_, _, mav) = live
    msgs = _mav_decode(mav)
    assert {m.get_srcSystem() for m in msgs} == {7}
    gpi = [m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]
    att = [m for m in msgs if m.get_type() == "ATTITUDE"]
    adsb = [m for m in msgs if m.get_type() == "ADSB_VEHICLE"]
    n = len(log) - 1
    assert len(gpi) == len(att) == len(adsb) == n
    t = np.array([m.time_boot_ms for m in gpi]) / 1000.0
    np.testing.assert_allclose(t, log.t[:n], atol=5e-4)  # ms resolution
    pos = geodetic_to_enu(
        ORIGIN, np.array([m.lat for m in gpi]) * 1e-7, np.array([m.lon for m in gpi]) * 1e-7,
        np.array([m.alt for m in gpi]) * 1e-3,
    )  # fmt: skip
    # degE7 is 1.1 cm of latitude, mm of height: inside the 0.1 m round trip.
    assert np.abs(pos - log.uav_pos[:n]).max() < 0.1
    np.testing.assert_allclose([m.relative_alt * 1e-3 for m in gpi], log.uav_pos[:n, 2], atol=1e-3)
    v_enu = frames.ned_to_enu(np.array([[m.vx, m.vy, m.vz] for m in gpi]) / 100.0)
    np.testing.assert_allclose(v_enu, log.uav_vel[:n], rtol=0, atol=0.005 + 1e-9)  # cm/s
    err = [
        _quat_angle(_enu_quat_from_ned_euler(m.roll, m.pitch, m.yaw), q)
        for m, q in zip(att, log.uav_quat[:n], strict=True)
    ]
    assert max(err) < 1e-5  # float32 angles
    rates = np.array([[m.rollspeed, m.pitchspeed, m.yawspeed] for m in att])
    np.testing.assert_allclose(frames.frd_to_flu(rates), log.uav_rate[:n], atol=1e-6, rtol=1e-6)
    tpos = geodetic_to_enu(
        ORIGIN, np.array([m.lat for m in adsb]) * 1e-7, np.array([m.lon for m in adsb]) * 1e-7,
        np.array([m.altitude for m in adsb]) * 1e-3,
    )  # fmt: skip
    assert np.abs(tpos - log.target_pos[:n]).max() < 0.1
    assert {m.callsign for m in adsb} == {"TARGET"}


def test_streaming_never_changes_the_run(short_run):
    r = short_run(PRESET, "seed=4", duration=3.0)
    s, bare = r.scenario, r.log
    rot = RotorDisplay.from_model()
    with _receivers(2) as (ports, _):
        links = [
            Link(FlightGearEncoder(DEFAULT_ORIGIN, rot), UdpSender("127.0.0.1", ports[0])),
            Link(MavlinkEncoder(DEFAULT_ORIGIN, rot), UdpSender("127.0.0.1", ports[1])),
        ]
        # A pacer far faster than this machine: it never sleeps, but it runs.
        obs = [RealTimePacer(50.0, speed=1e6), LinkObserver(25.0, links)]
        streamed = build_rollout(s, observers=obs).run().log
    assert obs[1].frames == 75 and obs[0].frames == 150
    assert sorted(bare.arrays) == sorted(streamed.arrays)
    for k, a in bare.arrays.items():
        b = streamed.arrays[k]
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), k


def test_replay_streams_the_live_runs_packets(live):
    out, log, (fg, fg_target, mav) = live
    with _receivers(3) as (ports, got):
        code = cli.main(["replay", str(out), "--speed", "20",
                         "--origin", "47.3769,8.5417,408",
                         "--flightgear", f"127.0.0.1:{ports[0]}",
                         "--flightgear-target", f"127.0.0.1:{ports[1]}",
                         "--mavlink", f"127.0.0.1:{ports[2]}", "--mavlink-sysid", "7"])  # fmt: skip
    assert code == 0
    r_fg, r_target, r_mav = got
    # The replay also sends the log's final sample (t = duration), which the live observer
    # never sees (the loop ends there).
    assert len(r_fg) == len(fg) + 1 and len(r_target) == len(fg_target) + 1
    assert r_target[:-1] == fg_target  # byte for byte
    # The observer runs beside the log, so a frame is a log row: every byte equal, rpm too.
    assert r_fg[:-1] == fg
    # The replay's rpm are the log's commands through the display law, exactly.
    rot = RotorDisplay.from_model()
    for p, cmd in zip(r_fg, log.rotor_cmd, strict=True):
        assert list(fdm_struct.parse(p).rpm) == pytest.approx(rot.rpm(cmd), rel=1e-6)
    live_m, rep_m = _mav_decode(mav), _mav_decode(r_mav)
    assert len(rep_m) >= len(live_m)
    for a, b in zip(live_m, rep_m, strict=False):
        assert a.get_type() == b.get_type() and a.get_seq() == b.get_seq()
        da, db = a.to_dict(), b.to_dict()
        assert da == db


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "args, named",
    [
        (["--mavlink", "localhost"], "'localhost' is not HOST:PORT"),
        (["--flightgear", "127.0.0.1:70000"], "port 70000 is out of range"),
        (["--flightgear", "127.0.0.1:0"], "port 0 is out of range"),
        (["--mavlink", "host:abc"], "port 'abc'"),
        (["--mavlink", "127.0.0.1:14550", "--origin", "91,0,0"], "latitude 91"),
        (["--mavlink", "127.0.0.1:14550", "--origin=-95.5,0,0"], "latitude -95.5"),
        (["--mavlink", "127.0.0.1:14550", "--mavlink-sysid", "300"], "300"),
        (["--mavlink", "127.0.0.1:14550", "--stream-hz", "7"], "--stream-hz = 7.0 Hz"),
        (["--mavlink", "127.0.0.1:14550", "--model", "kinematic"], "6-DOF"),
    ],
)
def test_bad_link_input_exits_2_naming_the_value(tmp_path, capsys, args, named):
    out = tmp_path / "run"
    code = cli.main(["run", PRESET, "--set", "duration=1", "--out", str(out), *args])
    err = capsys.readouterr().err
    assert code == 2 and named in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_bad_replay_input_exits_2(tmp_path, capsys):
    assert cli.main(["replay", str(tmp_path), "--mavlink", "127.0.0.1:14550"]) == 2
    assert "no log.npz" in capsys.readouterr().err
    assert cli.main(["replay", str(tmp_path)]) == 2  # no link asked for
    assert "needs --flightgear" in capsys.readouterr().err
    assert cli.main(["replay", str(tmp_path), "--mavlink", "x:1", "--speed", "0"]) == 2
    assert "'0'" in capsys.readouterr().err


def test_endpoint_parsing():
    assert parse_endpoint("127.0.0.1:5500") == ("127.0.0.1", 5500)
    assert parse_endpoint("[::1]:14550") == ("::1", 14550)
    for bad in ("::1:14550", "host:", ":1", "host:65536", "a b:1"):
        with pytest.raises(ValueError, match="HOST:PORT|out of range|bad host"):
            parse_endpoint(bad)


def test_a_host_that_cannot_be_reached_is_reported_once_and_the_run_goes_on(tmp_path, capsys):
    # Broadcast without SO_BROADCAST: every sendto fails at once (EACCES) on Linux.
    out = tmp_path / "run"
    code = cli.main(["run", PRESET, "--set", "duration=2", "--out", str(out),
                     "--mavlink", "255.255.255.255:14550"])  # fmt: skip
    err = capsys.readouterr().err
    assert code in (0, 1) and (out / "log.npz").is_file()
    assert err.count("cannot send") == 1, err
    assert "--mavlink 255.255.255.255:14550" in err and "0 datagrams sent" in err


def test_sender_reports_a_failing_socket_once():
    msgs = []
    snd = UdpSender("127.0.0.1", 9, "--mavlink 127.0.0.1:9", msgs.append)

    class _Broken:
        def sendto(self, data, addr):
            raise OSError(101, "Network is unreachable")

        def close(self):
            pass

    snd._sock = _Broken()
    assert [snd.send(b"x") for _ in range(5)] == [False] * 5
    assert len(msgs) == 1 and "Network is unreachable" in msgs[0] and snd.dropped == 5


def test_pacer_sleeps_to_the_clock_and_reports_lag_once():
    now = [100.0]
    slept = []
    msgs = []

    def sleep(d):
        slept.append(d)
        now[0] += d

    pacer = RealTimePacer(10.0, speed=2.0, warn_lag_s=0.25, report=msgs.append,
                          clock=lambda: now[0], sleep=sleep)  # fmt: skip

    class _F:
        def __init__(self, t):
            self.t = t

    pacer.observe(_F(0.0))
    now[0] += 0.01  # 10 ms of computing
    pacer.observe(_F(0.1))  # due 0.05 s after the first at x2: sleeps 0.04 s
    assert slept == [pytest.approx(0.04)] and pacer.lag_s == 0.0
    now[0] += 1.0  # the machine stalls for 1 s at wall 100.05 (t = 0.1 was due then)
    pacer.observe(_F(0.2))  # due at 100.10, now 101.05: 0.95 s behind
    pacer.observe(_F(0.3))  # due at 100.15: 0.90 s behind (no new sleep, no new report)
    assert pacer.max_lag_s == pytest.approx(0.95) and pacer.lag_s == pytest.approx(0.90)
    assert len(slept) == 1 and len(msgs) == 1 and "0.95 s behind" in msgs[0]
    assert "lag max" in pacer.summary()


@pytest.mark.slow
def test_realtime_20_s_run_takes_20_s(tmp_path, capsys):
    out = tmp_path / "rt"
    t0 = time.perf_counter()
    code = cli.main(["run", PRESET, "--set", "duration=20", "--realtime", "--out", str(out)])
    wall = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert code in (0, 1)
    # The bound: 20 s +/- 2 % for the whole command, set-up and writing included.
    assert 19.6 <= wall <= 20.4, wall
    line = next(x for x in err.splitlines() if "real time x1" in x)
    assert "20.00 s simulated" in line and "lag max" in line, line


def test_fleet_mavlink_is_one_system_per_vehicle(tmp_path):
    # coop-2d-moving, 3 vehicles, --mavlink-sysid 7: systems 7, 8, 9, each its own
    # heartbeat and GLOBAL_POSITION_INT matching its own fleet_pos row; the target's ADS-B
    # once per frame (from system 7 only).
    out = tmp_path / "fleet"
    with _receivers(1) as (ports, got):
        code = cli.main(["run", "coop-2d-moving", "--set", "duration=2", "--no-plots",
                         "--out", str(out), "--origin", "47.3769,8.5417,408",
                         "--mavlink", f"127.0.0.1:{ports[0]}", "--mavlink-sysid", "7"])  # fmt: skip
        time.sleep(0.3)  # the drain thread's last wake-up
    assert code in (0, 1)
    log = Log.load_npz(out / "log.npz")
    mav = mavlink2.MAVLink(None)
    msgs = [m for p in got[0] for m in (mav.parse_buffer(p) or [])]
    hb = {m.get_srcSystem() for m in msgs if m.get_type() == "HEARTBEAT"}
    assert hb == {7, 8, 9}
    adsb = {m.get_srcSystem() for m in msgs if m.get_type() == "ADSB_VEHICLE"}
    assert adsb == {7}
    fleet = log.arrays["fleet_pos"]
    for i, sysid in enumerate((7, 8, 9)):
        gp = [
            m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcSystem() == sysid
        ]
        assert len(gp) == len(log) - 1  # every observer tick (the log adds the last sample)
        lat = np.array([m.lat for m in gp]) * 1e-7
        lon = np.array([m.lon for m in gp]) * 1e-7
        alt = np.array([m.alt for m in gp]) * 1e-3
        pos = geodetic_to_enu(ORIGIN, lat, lon, alt)
        # degE7 and mm: ~1.1 cm in latitude, 1 mm in height.
        assert np.abs(pos - fleet[: len(gp), i]).max() < 0.02
