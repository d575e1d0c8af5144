"""Fly the simulated vehicle from MAVSDK: arm, take off, orbit the target, land.

In one terminal (the vehicle starts disarmed on the ground; x2 real time)::

    standoff-mj run paper-2d-moving --set guidance.radius=50 \\
        --set target.velocity=[2.0,0.0,0.0] --set uav.position=[80.0,60.0,100.0] \\
        --offboard udp://127.0.0.1:14540 --realtime --speed 2 --stream-hz 50

then, in another::

    python examples/offboard_mavsdk.py --port 14540 --radius 50

MAVSDK (``pip install mavsdk``, the native binding >= 4) listens on the port, finds the
vehicle (system id 1, PX4 modes), and this script flies the paper's eq. (19) around the
target it sees as ADS-B traffic, plus the target's velocity. The run's log.npz then holds
the orbit (docs/offboard.md).
"""

from __future__ import annotations

import argparse
import math
import time

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.offboard import Offboard, VelocityNedYaw
from mavsdk.plugins.telemetry import Telemetry
from mavsdk.plugins.transponder import Transponder

from standoff_mj.links import DEFAULT_ORIGIN
from standoff_mj.links.geodetic import geodetic_to_enu


def field_eq19(rx: float, ry: float, radius: float, v0: float) -> tuple[float, float]:
    """The paper's eq. (19): velocity [m/s, east, north] at (rx, ry) [m] from the target,
    converging to the circle of ``radius`` [m] at speed ``v0`` [m/s], counter-clockwise."""
    d = math.hypot(rx, ry)
    k = -v0 / (d * (d * d + radius * radius))
    return (k * (rx * (d * d - radius**2) + ry * 2 * radius * d),
            k * (ry * (d * d - radius**2) - rx * 2 * radius * d))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, default=14540, help="UDP port MAVSDK listens on")
    ap.add_argument("--radius", type=float, default=50.0, help="orbit radius R [m]")
    ap.add_argument("--speed", type=float, default=6.0, help="field speed v0 [m/s]")
    ap.add_argument("--altitude", type=float, default=10.0, help="orbit altitude [m]")
    ap.add_argument("--orbit-s", type=float, default=60.0, help="wall seconds in offboard")
    a = ap.parse_args()

    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    m.add_any_connection(f"udpin://0.0.0.0:{a.port}")
    system = m.first_autopilot(60.0)
    if system is None:
        raise SystemExit(f"no vehicle on udp port {a.port}: is `standoff-mj run --offboard` up?")
    action, offboard = Action(system), Offboard(system)
    tel, adsb = Telemetry(system), Transponder(system)
    action.arm()
    action.takeoff()
    while -tel.position_velocity_ned().position.down_m < 0.9 * a.altitude:
        time.sleep(0.1)

    def command() -> VelocityNedYaw:
        pv, tg = tel.position_velocity_ned(), adsb.transponder()
        te, tn, _ = geodetic_to_enu(DEFAULT_ORIGIN, tg.latitude_deg, tg.longitude_deg,
                                    tg.absolute_altitude_m)  # fmt: skip
        hdg = math.radians(tg.heading_deg)
        vtn = tg.horizontal_velocity_m_s * math.cos(hdg)
        vte = tg.horizontal_velocity_m_s * math.sin(hdg)
        fe, fn = field_eq19(pv.position.east_m - te, pv.position.north_m - tn, a.radius, a.speed)
        vd = -0.8 * (a.altitude + pv.position.down_m)
        yaw = math.degrees(math.atan2(fe + vte, fn + vtn))
        return VelocityNedYaw(fn + vtn, fe + vte, vd, yaw)

    offboard.set_velocity_ned(command())  # PX4 wants a setpoint before the switch
    offboard.start()
    t0 = time.monotonic()
    while time.monotonic() - t0 < a.orbit_s:
        offboard.set_velocity_ned(command())
        time.sleep(0.02)
    offboard.stop()
    action.land()
    while tel.armed():
        time.sleep(0.2)
    print("landed and disarmed")


if __name__ == "__main__":
    main()
