"""``standoff-mj replay RUN_DIR``: stream a saved run's ``log.npz`` to FlightGear / MAVLink.

The frames of the log, at the log rate, paced to the wall clock (``--speed`` x), through
the same encoders as ``run --flightgear/--mavlink`` (:mod:`standoff_mj.links.replay`).
Exit 0 once every frame is sent; 2 for bad input (no log there, no link asked for, a bad
value); 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from standoff_mj.app import links as link_args
from standoff_mj.app.inputs import PROG, positive_number
from standoff_mj.config.scenario import ScenarioError


def add_parser(sub, common) -> None:
    """The ``replay`` subcommand's arguments."""
    r = sub.add_parser(
        "replay",
        help="stream a saved run (log.npz) to FlightGear or a MAVLink ground station",
        description="Replay RUN_DIR/log.npz (an output of `standoff-mj run`) at the log rate "
        "through --flightgear / --flightgear-target / --mavlink, at 1x or --speed X. "
        "Use the --origin of the live run. Exit codes: see docs/cli.md.",
    )
    r.add_argument("run_dir", metavar="RUN_DIR", help="a run's output folder (or its log.npz)")
    r.add_argument(
        "--speed",
        type=positive_number,
        default=1.0,
        metavar="X",
        help="simulated seconds per wall second (default 1: real time)",
    )
    link_args.add_arguments(r)
    r.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Replay; 0 when every frame went out (a link that cannot send is reported, once)."""
    from standoff_mj.links.replay import REPLAY_COLUMNS, replay
    from standoff_mj.sim.log import load_run_log

    if not link_args.wanted(args):
        raise ScenarioError("replay needs --flightgear, --flightgear-target or --mavlink")
    path = Path(args.run_dir)
    try:
        log = load_run_log(path, "replay", REPLAY_COLUMNS)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if "log_hz" not in log.meta:
        raise ScenarioError(f"replay: {str(path)!r} holds no log_hz")
    links = link_args.build_links(args)
    try:
        pacer = replay(log, links, args.speed)
    finally:
        link_args.close_links(links)
    print(f"{PROG}: replayed {path}: {pacer.summary()}", file=sys.stderr)
    for link in links:
        snd = link.sender
        print(f"{PROG}: {snd.label}: {snd.sent} datagrams sent, {snd.dropped} dropped",
              file=sys.stderr)  # fmt: skip
    return 0
