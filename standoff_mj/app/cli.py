"""Command line: ``standoff-mj run | scenarios | show | sweep | demo | replay | export |
train-detector``.

This module assembles the parser from :mod:`standoff_mj.app.commands` and maps errors to
exit codes: a command's own code (sim/status.py: 0 ok, 1 not converged, 3 crashed,
diverged or error, 130 interrupted; 4 a requested video/plot failed on a run that exited
0), 2 for bad input (one line on stderr naming the key or value, nothing written).
The contract is in ``docs/cli.md``.
"""

from __future__ import annotations

import argparse
import os
import sys

from standoff_mj.app.artifacts import VIDEO_FILE
from standoff_mj.app.commands import catalog, demo, export, replay, run, sweep, train
from standoff_mj.app.commands.demo import DEMO_PRESETS
from standoff_mj.app.inputs import PROG
from standoff_mj.app.text import one_line
from standoff_mj.config.scenario import ScenarioError
from standoff_mj.sim.status import (
    EXIT_ARTIFACT_FAILED,
    EXIT_BAD_INPUT,
    RunStatus,
    report_interruption,
)

__all__ = ["DEMO_PRESETS", "VIDEO_FILE", "PROG", "build_parser", "main"]


def _exit_codes_text() -> str:
    """The exit codes as one paragraph, read from sim/status.py's table."""
    by_code: dict[int, list[str]] = {}
    for st in RunStatus:
        by_code.setdefault(st.exit_code, []).append(st.value)
    by_code[RunStatus.INTERRUPTED.exit_code] = ["interrupted (Ctrl-C; 128 + n for signal n)"]
    by_code[EXIT_BAD_INPUT] = ["bad input (nothing written)"]
    by_code[EXIT_ARTIFACT_FAILED] = ["a requested video/plot failed on a run that exited 0"]
    parts = [f"{c} {', '.join(by_code[c])}" for c in sorted(by_code)]
    return f"Exit codes: {'; '.join(parts)}. Details: docs/cli.md."


class UsageError(Exception):
    """Bad command-line syntax (argparse's complaint, as one line)."""


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so :func:`main` returns exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        # argparse's own form, on one line: "standoff-mj run: error: ..."
        raise UsageError(f"{self.prog}: error: {message}")


class _Common:
    """Arguments several commands share, with one help text each."""

    @staticmethod
    def sets(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="KEY.PATH=VALUE",
            help="override a scenario key (TOML value, e.g. guidance.radius=250), repeatable",
        )

    @staticmethod
    def artifacts(p: argparse.ArgumentParser, default_help: str) -> None:
        p.add_argument(
            "--video",
            action=argparse.BooleanOptionalAction,
            default=None,
            help="render the composite mp4 of chase, onboard and overview views "
            f"(default: {default_help.format(key='video')})",
        )
        p.add_argument(
            "--plots",
            action=argparse.BooleanOptionalAction,
            default=None,
            help=f"write the figure set as PNGs (default: {default_help.format(key='plots')})",
        )

    @staticmethod
    def progress(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--progress",
            action=argparse.BooleanOptionalAction,
            default=None,
            help="progress bars on stderr (default: only if stderr is a terminal)",
        )


def build_parser() -> argparse.ArgumentParser:
    """The ``standoff-mj`` argument parser."""
    p = _Parser(
        prog=PROG,
        description="Multirotor standoff tracking in MuJoCo: run, sweep and render scenarios.",
        epilog=_exit_codes_text(),
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    common = _Common()
    run.add_parser(sub, common)
    catalog.add_parsers(sub, common)
    sweep.add_parser(sub, common)
    demo.add_parser(sub, common)
    replay.add_parser(sub, common)
    export.add_parser(sub, common)
    train.add_parser(sub, common)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    try:
        return _main(argv)
    except (KeyboardInterrupt, ImportError) as exc:  # Ctrl-C, SIGTERM/SIGHUP (app/entry.py)
        # A signal inside a C extension's import arrives as that ImportError; one in the
        # parser's set-up or a command's lazy imports is as much an interruption.
        code = report_interruption(exc, PROG)
        if code is None:
            raise
        return code


def _main(argv: list[str] | None) -> int:
    from standoff_mj.app.sweep import SweepError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return args.func(args)
    except (ScenarioError, SweepError) as exc:
        print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        # The reader went away (e.g. `standoff-mj scenarios | head`): not an error of ours.
        # Point stdout at devnull so the interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
