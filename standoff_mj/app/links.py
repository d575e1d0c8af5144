"""The live-link options shared by ``run`` and ``replay``: parse, validate, build.

``--flightgear HOST:PORT`` (the UAV to FlightGear's native FDM), ``--flightgear-target
HOST:PORT`` (the target to a second FlightGear), ``--mavlink HOST:PORT`` (MAVLink 2 to a
ground station), ``--mavlink-sysid/--mavlink-compid``, ``--origin LAT,LON,ALT``. A bad
value is a usage error (exit 2, one line naming it); see ``docs/live-links.md``.
"""

from __future__ import annotations

import argparse
import sys

from standoff_mj.app.inputs import PROG

__all__ = ["add_arguments", "wanted", "build_links", "close_links", "warn"]


def warn(msg: str) -> None:
    """A one-line warning on stderr (a link that cannot send, a run behind the clock)."""
    print(f"{PROG}: warning: {msg}", file=sys.stderr)


def _endpoint(text: str) -> tuple[str, int]:
    from standoff_mj.links.udp import parse_endpoint

    try:
        return parse_endpoint(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def origin_arg(text: str):
    """An argparse type: ``LAT,LON,ALT`` as a
    :class:`~standoff_mj.links.geodetic.GeodeticOrigin`."""
    from standoff_mj.links.geodetic import GeodeticOrigin

    try:
        return GeodeticOrigin.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _id(text: str) -> int:
    try:
        v = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 1 <= v <= 255:
        raise argparse.ArgumentTypeError(f"{v} is out of range [1, 255]")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The link options (help texts name units and defaults)."""
    g = p.add_argument_group("live links (docs/live-links.md)")
    g.add_argument(
        "--flightgear",
        type=_endpoint,
        metavar="HOST:PORT",
        help="stream the UAV as FlightGear native FDM v24 over UDP "
        "(fgfs --fdm=null --native-fdm=socket,in,HZ,,PORT,udp)",
    )
    g.add_argument(
        "--flightgear-target",
        type=_endpoint,
        metavar="HOST:PORT",
        help="stream the target as native FDM to a second FlightGear instance",
    )
    g.add_argument(
        "--mavlink",
        type=_endpoint,
        metavar="HOST:PORT",
        help="stream MAVLink 2 telemetry (UAV + target as ADS-B traffic) over UDP "
        "(QGroundControl listens on 14550)",
    )
    g.add_argument("--mavlink-sysid", type=_id, default=1, metavar="ID",
                   help="MAVLink system id of the UAV, 1-255 (default 1)")  # fmt: skip
    g.add_argument("--mavlink-compid", type=_id, default=1, metavar="ID",
                   help="MAVLink component id, 1-255 (default 1, autopilot)")  # fmt: skip
    g.add_argument(
        "--origin",
        type=origin_arg,
        default=None,
        metavar="LAT,LON,ALT",
        help="WGS-84 position of the world origin: degrees, degrees, metres above the "
        "ellipsoid (default: KSFO, 37.6188056,-122.3754167,4); a southern latitude "
        "as --origin=-33.9,151.2,0",
    )


def wanted(args: argparse.Namespace) -> bool:
    """True if any link was asked for."""
    return any(getattr(args, k) for k in ("flightgear", "flightgear_target", "mavlink"))


def build_links(args: argparse.Namespace, report=warn, n_vehicles: int = 1) -> list:
    """One :class:`standoff_mj.links.Link` per link asked for, with its UDP sender; with a
    fleet (``n_vehicles`` > 1) MAVLink sends one system per vehicle (``--mavlink-sysid``
    + its index); FlightGear shows vehicle 0."""
    from standoff_mj.links import (
        DEFAULT_ORIGIN,
        FleetMavlinkEncoder,
        FlightGearEncoder,
        Link,
        MavlinkEncoder,
        RotorDisplay,
        UdpSender,
    )

    origin = args.origin or DEFAULT_ORIGIN
    rotors = RotorDisplay.from_model()
    links = []
    for key, flag, make in (
        ("flightgear", "--flightgear", lambda: FlightGearEncoder(origin, rotors)),
        ("flightgear_target", "--flightgear-target",
         lambda: FlightGearEncoder(origin, body="target")),
        ("mavlink", "--mavlink",
         lambda: MavlinkEncoder(origin, rotors, args.mavlink_sysid, args.mavlink_compid)
         if n_vehicles == 1 else FleetMavlinkEncoder(n_vehicles, origin, rotors,
                                                     args.mavlink_sysid, args.mavlink_compid)),
    ):  # fmt: skip
        ep = getattr(args, key)
        if ep:
            host, port = ep
            sender = UdpSender(host, port, f"{flag} {host}:{port}", report)
            links.append(Link(make(), sender))
    return links


def close_links(links) -> None:
    """Close the links' sockets."""
    for link in links:
        link.sender.close()
