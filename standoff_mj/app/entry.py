"""The ``standoff-mj`` process: signal handlers first, then the imports, then the CLI.

SIGINT (Ctrl-C), SIGTERM (``timeout``, batch schedulers) and SIGHUP (a closed terminal)
raise :class:`~standoff_mj.sim.status.Interrupted`: the run stops, keeps its partial log
and metrics, and the process exits 128 + the signal's number. A signal the parent ignores
(``nohup``, a background job's SIGINT) stays ignored. SIGINT gets our handler too because
CPython, when a bare KeyboardInterrupt leaves code run by ``PyRun_String`` (a C extension's
import, say), marks it unhandled and kills the process with SIGINT at exit even though we
caught it (exit status -2 instead of 130); its subclass is not marked. A signal during the
imports (a few seconds on a cold machine; inside a C extension's initialisation it arrives
as an ``ImportError`` with our exception as its context) ends with one line, not a
traceback, and a
``MUJOCO_GL`` that MuJoCo would refuse is bad input (exit 2) before anything runs.
"""

from __future__ import annotations

import signal
import sys

from standoff_mj import interrupts
from standoff_mj._gl import backend_problem
from standoff_mj.sim.status import (
    EXIT_BAD_INPUT,
    Interrupted,
    report_interruption,
    signal_name,
)

__all__ = ["main", "install_signal_handlers", "held_signals", "interruptible"]

PROG = "standoff-mj"
_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


class _Held:
    """What :func:`held_signals` caught: the first signal's number (None: none came)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.raising = False


_held: _Held | None = None


# The first signal that raised: a library that swallows the ImportError a signal becomes
# inside a C extension's initialisation (``try: import x except ImportError``, for an
# optional module) would otherwise lose it, and the run would fly on as if none came.
_raised: int | None = None


def _raise(signum: int, _frame) -> None:
    global _raised
    if _held is not None and not _held.raising:
        if _held.signum is None:
            _held.signum = signum
        return  # the files being written are finished first
    if interrupts.holding():
        interrupts.hold(signum)  # raised at the end of numba's compile (standoff_mj.interrupts)
        return
    if _raised is None:
        _raised = signum
    raise Interrupted(signum)


class held_signals:
    """Context: a signal while the run's own files are written is held until the end of the
    block (``.signum``), so a finished run is never lost to a Ctrl-C or a SIGTERM that lands
    as it is saved; inside :func:`interruptible` (plots, video: minutes) it raises at once."""

    def __enter__(self) -> _Held:
        global _held
        _held = _Held()
        return _held

    def __exit__(self, *exc) -> None:
        global _held
        _held = None


class interruptible:
    """Context: within :class:`held_signals`, let signals raise again (slow, optional work)."""

    def __enter__(self) -> None:
        self._was = _held is not None and _held.raising
        if _held is not None:
            _held.raising = True

    def __exit__(self, *exc) -> None:
        if _held is not None:
            _held.raising = self._was


def install_signal_handlers() -> None:
    """SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` (main thread only; ignored ones
    stay so)."""
    for sig in _SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _raise)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``standoff-mj`` script and ``python -m standoff_mj``."""
    when = " while starting"
    try:
        install_signal_handlers()
        problem = backend_problem()
        if problem is not None:
            print(f"{PROG}: error: {problem}", file=sys.stderr)
            return EXIT_BAD_INPUT
        from standoff_mj.app.cli import main as cli_main

        if _raised is not None:  # raised during the imports, and swallowed by one of them
            print(f"{PROG}: interrupted ({signal_name(_raised)}){when}", file=sys.stderr)
            return 128 + _raised
        when = ""
        # cli_main reports a signal inside it; one between its call and its own handler
        # (the first bytecode of a call checks for pending signals) is caught below.
        return cli_main(argv)
    except (KeyboardInterrupt, ImportError) as exc:  # a signal while the modules load
        code = report_interruption(exc, PROG, when)
        if code is None:
            raise
        return code
    finally:
        if argv is None:
            _ignore_from_now()


def _ignore_from_now() -> None:
    # The process has its exit status, its files and summary are complete: a signal in the
    # interpreter's shutdown (numba's, EGL's, the threads' teardown, ~0.1 s) changes nothing.
    # Left to CPython, which restores the default handlers as it shuts down, it would kill
    # the process (status -2 for SIGINT) and hide the status.
    for sig in _SIGNALS:
        if signal.getsignal(sig) is _raise:
            signal.signal(sig, signal.SIG_IGN)
