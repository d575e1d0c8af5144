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
    preset_name,
    warn,
)
from standoff_mj.app.outputs import check_out_dir, replacement_note, write_outputs
from standoff_mj.app.progress import sim_bar, want_progress
from standoff_mj.app.summary import format_summary
from standoff_mj.config.scenario import ScenarioError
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
    link_args.add_arguments(r)
    r.add_argument(
        "--realtime",
        action="store_true",
        help="lock simulated time to the wall clock (the lag is reported if this machine "
        "cannot keep up)",
    )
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
    if not (link_args.wanted(args) or args.realtime):
        if args.stream_hz is not None:
            raise ScenarioError("--stream-hz needs --flightgear, --mavlink or --realtime")
        return [], [], None
    if s.model != "6dof":
        raise ScenarioError(
            f"--flightgear/--mavlink/--realtime need the 6-DOF model, got model {s.model!r} "
            "(no live loop): use --model 6dof, or `standoff-mj replay` its output"
        )
    from standoff_mj.links import LinkObserver, RealTimePacer
    from standoff_mj.validate import steps_per_period
    from standoff_mj.world.physics import load_model

    hz = s.output.log_hz if args.stream_hz is None else args.stream_hz
    try:
        steps_per_period("--stream-hz", hz, float(load_model().opt.timestep))
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    links = link_args.build_links(args)
    obs: list = []
    pacer = None
    if args.realtime:
        pacer = RealTimePacer(hz, report=link_args.warn)
        obs.append(pacer)  # first: a packet leaves at its wall time
    if links:
        obs.append(LinkObserver(hz, links))
    return obs, links, pacer


def main(args: argparse.Namespace) -> int:
    """Run, write, summarise; return the exit code (sim/status.py, 4 for a failed artifact)."""
    s = build_scenario(
        args.scenario, args.set, args.seed, args.model, output_flags(args.video, args.plots)
    )
    out = Path(args.out) if args.out else default_run_dir(args.scenario, s)
    check_out_dir(out, args.overwrite, s)  # before flying: never lose a user's files
    check_limits(s, out)  # nor fly a run whose log cannot fit in memory or on disk
    note = replacement_note(out, s)
    if note:
        print(f"{PROG}: {note}", file=sys.stderr)
    observers, links, pacer = _observers(args, s)
    warnings = warn(s)
    show = want_progress(args.progress)
    bar = sim_bar(s.duration, s.name, show)

    def progress(t: float) -> None:
        bar.update(min(t, s.duration) - bar.n)

    jit.set_build_reporter(lambda line: print(f"{PROG}: {line}", file=sys.stderr))
    cold_before = jit.cold_build_seconds()  # a second run in this process compiles nothing
    try:
        result = guarded.run_guarded(s, progress, catch_interrupt=True, observers=observers)
    finally:
        jit.set_build_reporter(None)
        bar.close()
        link_args.close_links(links)
    cold_s = jit.cold_build_seconds() - cold_before
    if cold_s > 0:
        print(f"{PROG}: kernels compiled in {cold_s:.1f} s (in the run's wall "
              "time; cached for later runs)", file=sys.stderr)  # fmt: skip
    if pacer is not None:
        if len(result.log):
            pacer.finish(float(result.log.t[-1]))
        print(f"{PROG}: {pacer.summary()}", file=sys.stderr)
    for link in links:
        snd = link.sender
        print(f"{PROG}: {snd.label}: {snd.sent} datagrams sent, {snd.dropped} dropped",
              file=sys.stderr)  # fmt: skip
    arts = Artifacts(s, paper=preset_name(args.scenario), progress=show)
    with held_signals() as held:  # a finished run is saved whatever signal lands now
        paths = write_outputs(result, out, arts, args.overwrite, warnings)
    code = arts.exit_code(result.exit_code)
    print(format_summary(result, out, paths, arts.problems, code))
    signum = arts.interrupted if arts.interrupted is not None else held.signum
    if signum is not None:
        print(f"{PROG}: interrupted ({signal_name(signum)}) while writing; the run's files "
              f"in {out}/ are complete", file=sys.stderr)  # fmt: skip
        return 128 + signum
    return code
