"""A real MAVSDK client flies the standoff orbit through the offboard endpoint (issue #28).

The client is ``examples/offboard_mavsdk.py``, as a user runs it: MAVSDK (the native
binding, ``mavsdk`` >= 4: the C++ library in its wheel) connects to ``standoff-mj run ...
--offboard udp://127.0.0.1:PORT --realtime --speed 5``, waits for the vehicle, arms, takes
off, starts offboard, flies the paper's eq. (19) around the target it sees as ADS-B
traffic (plus the target's velocity: in the target's frame the relative motion is then
exactly the field), stops offboard and lands. The orbit is judged from our own log.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

mavsdk = pytest.importorskip("mavsdk")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "offboard_mavsdk.py"  # the client: the README's example
R, V0, ALT = 50.0, 6.0, 10.0  # orbit radius [m], field speed [m/s], altitude [m]
SPEED = 5.0  # simulated seconds per wall second
ORBIT_WALL_S = 14.0  # offboard for 70 s of simulated time


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture(scope="module")
def orbit(tmp_path_factory):
    out = tmp_path_factory.mktemp("mavsdk") / "run"
    port = _free_port()
    cmd = [sys.executable, "-m", "standoff_mj", "run", "paper-2d-moving", "--no-plots",
           "--set", "duration=120", "--set", f"guidance.radius={R}",
           "--set", "target.velocity=[2.0, 0.0, 0.0]", "--set", "uav.position=[80.0, 60.0, 100.0]",
           "--stream-hz", "50",
           "--out", str(out), "--offboard", f"udp://127.0.0.1:{port}",
           "--realtime", "--speed", str(SPEED)]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    client = [sys.executable, str(EXAMPLE), "--port", str(port), "--radius", str(R),
              "--speed", str(V0), "--altitude", str(ALT),
              "--orbit-s", str(ORBIT_WALL_S)]  # fmt: skip
    try:
        fly = subprocess.run(client, cwd=ROOT, capture_output=True, text=True, timeout=150)
        _, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert fly.returncode == 0, fly.stdout[-2000:] + fly.stderr[-2000:]
    assert "landed and disarmed" in fly.stdout
    log = np.load(out / "log.npz")
    return {"log": log, "meta": json.loads(str(log["offboard"])), "stderr": err}


def _event_time(events: list[str], needle: str) -> float:
    return float(next(e for e in events if needle in e).split(" s:")[0])


def test_mavsdk_flies_the_standoff_orbit(orbit):
    log, events = orbit["log"], orbit["meta"]["vehicles"][0]["events"]
    t = log["t"]
    t_on = _event_time(events, "mode offboard")
    t_off = next(float(e.split(" s:")[0]) for e in events
                 if "mode hold" in e and float(e.split(" s:")[0]) > t_on)  # fmt: skip
    # 70 s of offboard at x5 (less if this machine could not keep up with the clock).
    assert t_off - t_on > 55.0, events
    # After convergence: the last 20 s of the offboard span (the field closes on the
    # circle with a time constant of ~R / v0 = 8 s: 2.6 m off 30 s after the switch). A
    # client that lags the vehicle by tau (telemetry age, its loop, MAVSDK, our velocity
    # loop) turns its velocity ~omega tau behind the field's, and the field balances that
    # with an outward offset d - R = v0 tau (eq. 19's radial term (d^2 - R^2) / (d^2 + R^2)
    # = omega tau): measured 1.12-1.26 m at x5 (1.05-1.09 at x4; tau ~ 0.2 s), 2 m with
    # R = 30 m at 10 Hz telemetry. The bound is 5 % R = 2.5 m.
    w = (t >= t_off - 20.0) & (t <= t_off)
    d = np.linalg.norm(log["uav_pos"][w, :2] - log["target_pos"][w, :2], axis=1)
    assert np.abs(d - R).max() < 0.05 * R, (d.min(), d.max())
    # It went round: the bearing from the target turned by more than one radian.
    rel = log["uav_pos"][w, :2] - log["target_pos"][w, :2]
    ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    assert ang[-1] - ang[0] > 1.0  # counter-clockwise: v0 / R = 0.12 rad/s for 20 s = 2.4 rad
    # At the altitude the client held (P on its own telemetry).
    assert np.abs(log["uav_pos"][w, 2] - ALT).max() < 0.5


def test_mavsdk_lands_and_disarms(orbit):
    log, events = orbit["log"], orbit["meta"]["vehicles"][0]["events"]
    assert any("mode land" in e for e in events) and any(e.endswith("disarmed") for e in events)
    assert log["uav_pos"][-1, 2] == pytest.approx(0.05, abs=0.01)  # resting on the ground
    assert orbit["meta"]["bad"] == 0
