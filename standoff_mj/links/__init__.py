"""Live links: stream a run to FlightGear and to MAVLink ground stations, live or replayed.

geodetic (the world origin on WGS-84), rotors (rotor commands as rpm/throttle), fgnetfdm
(FlightGear's native FDM packet, v24), mavlink (MAVLink 2 telemetry), udp (non-blocking
sender, ``HOST:PORT``), observer (the streaming observer and the real-time pacer), replay
(a saved ``log.npz`` through the same links). How to watch: ``docs/live-links.md``.
"""

from standoff_mj.links.fgnetfdm import FlightGearEncoder, fdm_packet
from standoff_mj.links.geodetic import DEFAULT_ORIGIN, GeodeticOrigin
from standoff_mj.links.mavlink import FleetMavlinkEncoder, MavlinkEncoder
from standoff_mj.links.observer import Link, LinkObserver, RealTimePacer
from standoff_mj.links.rotors import RotorDisplay
from standoff_mj.links.udp import UdpSender, parse_endpoint

__all__ = [
    "DEFAULT_ORIGIN",
    "FlightGearEncoder",
    "GeodeticOrigin",
    "Link",
    "LinkObserver",
    "MavlinkEncoder",
    "FleetMavlinkEncoder",
    "RealTimePacer",
    "RotorDisplay",
    "UdpSender",
    "fdm_packet",
    "parse_endpoint",
]
