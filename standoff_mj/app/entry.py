"""The ``standoff-mj`` process: signal handlers first, then the imports, then the CLI.

SIGTERM (``timeout``, batch schedulers) and SIGHUP (a closed terminal) raise
:class:`~standoff_mj.sim.status.Interrupted`, so they take the path of a Ctrl-C: the run
stops, keeps its partial log and metrics, and the process exits 128 + the signal's number.
A SIGHUP that the parent ignores (``nohup``) stays ignored. A signal during the imports
(a few seconds on a cold machine) ends with one line, not a traceback, and a ``MUJOCO_GL``
that MuJoCo would refuse is bad input (exit 2) before anything runs.
"""

from __future__ import annotations

import signal
import sys

from standoff_mj._gl import backend_problem
from standoff_mj.sim.status import EXIT_BAD_INPUT, Interrupted, interrupted_exit_code, signal_name

__all__ = ["main", "install_signal_handlers"]

PROG = "standoff-mj"
_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


def _raise(signum: int, _frame) -> None:
    raise Interrupted(signum)


def install_signal_handlers() -> None:
    """SIGTERM and SIGHUP raise :class:`Interrupted` (main thread only; ignored ones stay so)."""
    for sig in _SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _raise)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``standoff-mj`` script and ``python -m standoff_mj``."""
    try:
        install_signal_handlers()
        problem = backend_problem()
        if problem is not None:
            print(f"{PROG}: error: {problem}", file=sys.stderr)
            return EXIT_BAD_INPUT
        from standoff_mj.app.cli import main as cli_main
    except KeyboardInterrupt as exc:  # Ctrl-C or a signal while the modules load
        print(f"{PROG}: interrupted ({_name(exc)}) while starting", file=sys.stderr)
        return interrupted_exit_code(exc)
    return cli_main(argv)


def _name(exc: BaseException) -> str:
    return signal_name(interrupted_exit_code(exc) - 128)
