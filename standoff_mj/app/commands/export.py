"""``standoff-mj export RUN_DIR --mcap OUT.mcap``: a saved run as an MCAP file for Foxglove.

The frames, scene, geodetic fixes and every numeric log column of ``RUN_DIR/log.npz`` at
simulated time (:mod:`standoff_mj.links.mcap_export`; channels and frames in
``docs/foxglove.md``). OUT is written beside itself and renamed at the end: complete or
untouched. Exit 0 once written; 2 for bad input (no log there, a bad value, an output that
cannot be written or is not an MCAP file to replace), nothing written.
"""

from __future__ import annotations

import argparse
import sys

from standoff_mj.app.inputs import PROG, nonnegative_number
from standoff_mj.app.links import origin_arg
from standoff_mj.config.scenario import ScenarioError


def add_parser(sub, common) -> None:
    """The ``export`` subcommand's arguments."""
    e = sub.add_parser(
        "export",
        help="export a saved run (log.npz) as an MCAP file for Foxglove",
        description="Write RUN_DIR/log.npz (an output of `standoff-mj run`) as MCAP: /tf, /scene, "
        "/uav<i>/fix, /uav<i>/standoff, /target/fix and /log/<column>, at simulated time. Open "
        "it in Foxglove with docs/foxglove-layout.json (docs/foxglove.md). Exit codes: see "
        "docs/cli.md.",
    )
    e.add_argument("run_dir", metavar="RUN_DIR", help="a run's output folder (or its log.npz)")
    e.add_argument("--mcap", required=True, metavar="OUT.mcap", help="the MCAP file to write")
    e.add_argument(
        "--origin",
        type=origin_arg,
        default=None,
        metavar="LAT,LON,ALT",
        help="WGS-84 position of the world origin for the map: degrees, degrees, metres above "
        "the ellipsoid (default: KSFO, 37.6188056,-122.3754167,4, as the live links)",
    )
    e.add_argument(
        "--trail",
        type=nonnegative_number,
        default=30.0,
        metavar="S",
        help="length of the vehicles' and target's trails in the 3-D scene [s] (default 30)",
    )
    e.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Export; 0 when the file is written."""
    from pathlib import Path

    from standoff_mj.links.geodetic import DEFAULT_ORIGIN
    from standoff_mj.links.mcap_export import ExportError, export_mcap

    try:
        summary = export_mcap(
            Path(args.run_dir), Path(args.mcap), args.origin or DEFAULT_ORIGIN, args.trail
        )
    except ExportError as exc:
        raise ScenarioError(str(exc)) from None
    print(f"{PROG}: exported {args.run_dir} -> {summary.text()}", file=sys.stderr)
    for line in summary.skipped:
        print(f"{PROG}: not exported: {line}", file=sys.stderr)
    return 0
