"""``standoff-mj run``: one scenario, its outputs and a summary that says what happened.

With ``--flightgear``/``--mavlink`` the run streams live (a loop observer, the log
unchanged), ``--realtime`` locks simulated time to the wall clock (docs/live-links.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from standoff_mj import jit
from standoff_mj.app import guarded
from standoff_mj.app import links as link_args
from standoff_mj.app.artifacts import Artifacts
from standoff_mj.app.entry import held_signals
from standoff_mj.app.feasibility import check_limits
from standoff_mj.app.inputs import (
    PROG,
    build_scenario,
    default_run_dir,
    output_flags,
    positive_number,
    preset_name,
    warn,
)
from standoff_mj.app.outputs import check_out_dir, replacement_note, write_outputs
from standoff_mj.app.progress import sim_bar, want_progress
from standoff_mj.app.summary import format_summary
from standoff_mj.config.scenario import ScenarioError, apply_overrides
from standoff_mj.sim.status import signal_name


def add_parser(sub, common) -> None:
    """The ``run`` subcommand's arguments."""
    r = sub.add_parser(
        "run",
        help="run one scenario and write its outputs",
        description="Run one scenario (a preset or a TOML file) and write scenario.toml, "
        "log.npz and metrics.json (plus plots and a video if asked) into one folder. "
        "Exit codes: see docs/cli.md.",
    )
    r.add_argument("scenario", metavar="SCENARIO|FILE", help="preset name or TOML file")
    r.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    common.sets(r)
    r.add_argument(
        "--out",
        help="output folder (default runs/<preset or file stem>-<model>-seed<N>, plus "
        "-<6-hex scenario id> unless it is a preset as shipped); an earlier output of the "
        "same scenario there is replaced; a symbolic link is written through",
    )
    r.add_argument(
        "--overwrite",
        action="store_true",
        help="replace --out even if it holds a different scenario's output or files that "
        "are not a run's output",
    )
    common.artifacts(r, default_help="the scenario's output.{key}")
    r.add_argument("--model", choices=("kinematic", "6dof"), help="override the scenario's model")
    common.progress(r)
    r.add_argument(
        "--mcap",
        metavar="OUT.mcap",
        help="also export the run as MCAP for Foxglove (as `standoff-mj export`; "
        "docs/foxglove.md), with --origin's geodetic origin",
    )
    link_args.add_arguments(r)
    r.add_argument(
        "--realtime",
        action="store_true",
        help="lock simulated time to the wall clock (the lag is reported if this machine "
        "cannot keep up)",
    )
    r.add_argument(
        "--speed",
        type=positive_number,
        metavar="X",
        help="with --realtime: simulated seconds per wall second (default 1)",
    )
    o = r.add_argument_group("offboard: fly the vehicle from MAVSDK or any MAVLink program "
                             "(docs/offboard.md)")  # fmt: skip
    o.add_argument(
        "--offboard",
        metavar="udp://HOST:PORT",
        help="make each vehicle a MAVLink 2 system (PX4 modes; system id 1 + its index) "
        "that a client listening on HOST:PORT arms, flies with offboard setpoints and "
        "lands (MAVSDK: udpin://0.0.0.0:PORT); the vehicles start disarmed on the ground",
    )
    o.add_argument("--offboard-port", type=int, default=0, metavar="PORT",
                   help="UDP port the endpoint receives on (default: any free one; the "
                   "client answers to the port our packets come from)")  # fmt: skip
    o.add_argument("--lockstep", action="store_true",
                   help="advance one telemetry period only when a command or setpoint "
                   "arrives (or --lockstep-timeout passes): a deterministic run")  # fmt: skip
    o.add_argument("--lockstep-timeout", type=positive_number, default=1.0, metavar="S",
                   help="wall seconds a lockstep frame waits for the client "
                   "(default 1)")  # fmt: skip
    r.add_argument(
        "--stream-hz",
        type=float,
        metavar="HZ",
        help="rate of the live links and the real-time pacing, of simulated time "
        "(default: the scenario's output.log_hz, so a replay sends the same packets)",
    )
    r.set_defaults(func=main)


def _observers(args: argparse.Namespace, s) -> tuple[list, list, object]:
    """(observers, links, pacer) for the live options; ScenarioError for a bad value."""
    if args.speed is not None and not args.realtime:
        raise ScenarioError(f"--speed {args.speed:g} needs --realtime")
    if (args.lockstep or args.offboard_port) and not args.offboard:
        raise ScenarioError("--lockstep and --offboard-port need --offboard")
    if args.lockstep and args.realtime:
        raise ScenarioError("--lockstep and --realtime pace the run two ways: choose one")
    if not (link_args.wanted(args) or args.realtime or args.offboard):
        if args.stream_hz is not None:
            raise ScenarioError("--stream-hz needs --flightgear, --mavlink or --realtime")
        return [], [], None
    if s.model != "6dof":
        raise ScenarioError(
            "--flightgear/--mavlink/--realtime/--offboard need the 6-DOF model, got model "
            f"{s.model!r} (no live loop): use --model 6dof, or `standoff-mj replay` its output"
        )
    from standoff_mj.links import LinkObserver, RealTimePacer
    from standoff_mj.validate import steps_per_period
    from standoff_mj.world.physics import load_model

    hz = s.output.log_hz if args.stream_hz is None else args.stream_hz
    try:
        steps_per_period("--stream-hz", hz, float(load_model().opt.timestep))
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    n = s.vehicles.count
    sid = args.mavlink_sysid
    if args.mavlink and sid + n - 1 > 255:
        raise ScenarioError(f"--mavlink-sysid {sid}: {n} vehicles need the ids "
                            f"{sid}..{sid + n - 1}, past 255")  # fmt: skip
    links = link_args.build_links(args, n_vehicles=n)
    obs: list = []
    pacer = None
    if args.realtime:
        speed = 1.0 if args.speed is None else args.speed
        pacer = RealTimePacer(hz, speed, report=link_args.warn)
        obs.append(pacer)  # first: a packet leaves at its wall time
    if links:
        obs.append(LinkObserver(hz, links))
    return obs, links, pacer


def _export(out: Path, args: argparse.Namespace, code: int) -> int:
    """``--mcap``: export the saved run; a failed export is a failed artifact (exit 4)."""
    from standoff_mj.links import DEFAULT_ORIGIN
    from standoff_mj.links.mcap_export import ExportError, export_mcap

    try:
        summary = export_mcap(out, Path(args.mcap), args.origin or DEFAULT_ORIGIN)
    except ExportError as exc:
        print(f"{PROG}: --mcap: {exc}", file=sys.stderr)
        return code if code else 4
    print(f"{PROG}: exported {summary.text()}", file=sys.stderr)
    return code


def _offboard(args: argparse.Namespace, s):
    """(scenario on the ground, endpoint) for ``--offboard`` (None: not asked);
    ScenarioError for a bad value."""
    if not args.offboard:
        return s, None
    from standoff_mj.links import DEFAULT_ORIGIN, RotorDisplay
    from standoff_mj.links.offboard import OffboardEndpoint, parse_offboard_url, resting_height
    from standoff_mj.world.physics import load_model

    try:
        client = parse_offboard_url(args.offboard)
    except ValueError as exc:
        raise ScenarioError(f"--offboard: {exc}") from None
    if not 0 <= args.offboard_port <= 65535:
        raise ScenarioError(f"--offboard-port {args.offboard_port} is out of range [0, 65535]")
    t_out = args.lockstep_timeout
    z0 = resting_height(load_model())
    p, off = s.uav.position, s.vehicles.start_offset
    ground = [f"uav.position=[{p[0]!r}, {p[1]!r}, {z0!r}]", "uav.velocity=[0.0, 0.0, 0.0]"]
    if s.vehicles.count > 1:  # every vehicle on the ground beside vehicle 0
        ground += ["vehicles.altitude_step=0.0",
                   f"vehicles.start_offset=[{off[0]!r}, {off[1]!r}, 0.0]"]  # fmt: skip
    s = apply_overrides(s, ground, label="--offboard")
    hz = s.output.log_hz if args.stream_hz is None else args.stream_hz
    try:
        ep = OffboardEndpoint(
            client, s.vehicles.count, ground_z=z0, yaw0=s.uav.yaw, rate_hz=hz,
            origin=args.origin or DEFAULT_ORIGIN, rotors=RotorDisplay.from_model(),
            bind=("0.0.0.0", args.offboard_port), lockstep=args.lockstep,
            lockstep_timeout_s=t_out,
        )  # fmt: skip
    except OSError as exc:
        raise ScenarioError(f"--offboard-port {args.offboard_port}: {exc.strerror}") from None
    mode = "lockstep" if args.lockstep else "free-running"
    print(f"{PROG}: offboard: {s.vehicles.count} vehicle(s), system id 1.., receiving on "
          f"udp port {ep.local_port}, sending to {client[0]}:{client[1]} ({mode})",
          file=sys.stderr, flush=True)  # fmt: skip
    return s, ep


def main(args: argparse.Namespace) -> int:
    """Run, write, summarise; return the exit code (sim/status.py, 4 for a failed artifact)."""
    s = build_scenario(
        args.scenario, args.set, args.seed, args.model, output_flags(args.video, args.plots)
    )
    out = Path(args.out) if args.out else default_run_dir(args.scenario, s)
    check_out_dir(out, args.overwrite, s)  # before flying: never lose a user's files
    check_limits(s, out)  # nor fly a run whose log cannot fit in memory or on disk
    if args.mcap:  # nor one whose export cannot be written
        from standoff_mj.links.mcap_export import ExportError, check_out

        try:
            check_out(Path(args.mcap))
        except ExportError as exc:
            raise ScenarioError(f"--mcap: {exc}") from None
    note = replacement_note(out, s)
    if note:
        print(f"{PROG}: {note}", file=sys.stderr)
    observers, links, pacer = _observers(args, s)
    s, endpoint = _offboard(args, s)
    if endpoint is not None:
        observers.append(endpoint)  # after the pacer: telemetry leaves at its wall time
    warnings = warn(s)
    show = want_progress(args.progress)
    bar = sim_bar(s.duration, s.name, show)

    def progress(t: float) -> None:
        bar.update(min(t, s.duration) - bar.n)

    jit.set_build_reporter(lambda line: print(f"{PROG}: {line}", file=sys.stderr))
    cold_before = jit.cold_build_seconds()  # a second run in this process compiles nothing
    try:
        wrap = endpoint.wrap() if endpoint is not None else None
        result = guarded.run_guarded(s, progress, catch_interrupt=True, observers=observers,
                                     wrap=wrap)  # fmt: skip
    finally:
        jit.set_build_reporter(None)
        bar.close()
        link_args.close_links(links)
        if endpoint is not None:
            endpoint.close()
    cold_s = jit.cold_build_seconds() - cold_before
    if cold_s > 0:
        print(f"{PROG}: kernels compiled in {cold_s:.1f} s (in the run's wall "
              "time; cached for later runs)", file=sys.stderr)  # fmt: skip
    if pacer is not None:
        if len(result.log):
            pacer.finish(float(result.log.t[-1]))
        print(f"{PROG}: {pacer.summary()}", file=sys.stderr)
    if endpoint is not None:
        st = endpoint.report()
        print(f"{PROG}: offboard: {st['received']} messages received ({st['commands']} "
              f"commands and setpoints, {st['bad']} malformed, {st['unsupported']} "
              f"unsupported), {st['sent']} datagrams sent", file=sys.stderr)  # fmt: skip
    for link in links:
        snd = link.sender
        print(f"{PROG}: {snd.label}: {snd.sent} datagrams sent, {snd.dropped} dropped",
              file=sys.stderr)  # fmt: skip
    arts = Artifacts(s, paper=preset_name(args.scenario), progress=show)
    with held_signals() as held:  # a finished run is saved whatever signal lands now
        paths = write_outputs(result, out, arts, args.overwrite, warnings)
    code = arts.exit_code(result.exit_code)
    if args.mcap and (out / "log.npz").exists():
        code = _export(out, args, code)
    print(format_summary(result, out, paths, arts.problems, code))
    signum = arts.interrupted if arts.interrupted is not None else held.signum
    if signum is not None:
        print(f"{PROG}: interrupted ({signal_name(signum)}) while writing; the run's files "
              f"in {out}/ are complete", file=sys.stderr)  # fmt: skip
        return 128 + signum
    return code
