"""How a run ended: the one table of run statuses and the exit codes they map to.

Every place that reports an outcome (``Result.exit_code``, ``metrics.json``, the CLI's
exit status, a sweep row) reads this table, so they cannot disagree.

=================  ====  ===========================================================
status             exit  meaning
=================  ====  ===========================================================
``ok``             0     flew the whole duration and converged (held the band)
``not_converged``  1     flew the whole duration, did not hold the standoff band
``crashed``        3     hit the ground; the log up to the crash is saved
``diverged``       3     the state became non-finite or MuJoCo flagged instability
``error``          3     an exception inside the loop; the log up to it is saved
``interrupted``    130   stopped by a signal: 128 + its number, so 130 for Ctrl-C (SIGINT),
                         143 SIGTERM (``timeout``, a batch scheduler), 129 SIGHUP (a closed
                         terminal); the partial log and its metrics are saved
=================  ====  ===========================================================

Exit code 2 is bad input (nothing was flown or written) and 4 a requested artifact
(video, plots) that could not be written for a run that itself exited 0; neither is a
run status.
"""

from __future__ import annotations

import enum
import signal
import sys

__all__ = [
    "RunStatus",
    "EXIT_BAD_INPUT",
    "EXIT_ARTIFACT_FAILED",
    "exit_code",
    "FINAL_STATUSES",
    "FAILED_STATUSES",
    "Interrupted",
    "interrupt_signal",
    "interrupted_exit_code",
    "report_interruption",
    "signal_name",
]

EXIT_BAD_INPUT = 2
EXIT_ARTIFACT_FAILED = 4


class RunStatus(str, enum.Enum):
    """Outcome of a run; compares equal to its name (``RunStatus.OK == "ok"``)."""

    OK = "ok"
    NOT_CONVERGED = "not_converged"
    CRASHED = "crashed"
    DIVERGED = "diverged"
    ERROR = "error"
    INTERRUPTED = "interrupted"

    @property
    def exit_code(self) -> int:
        """The process exit status for this outcome (table above)."""
        return _EXIT[self]

    @property
    def failed(self) -> bool:
        """True if the run ended abnormally (crashed, diverged, error)."""
        return _EXIT[self] == 3


_EXIT = {
    RunStatus.OK: 0,
    RunStatus.NOT_CONVERGED: 1,
    RunStatus.CRASHED: 3,
    RunStatus.DIVERGED: 3,
    RunStatus.ERROR: 3,
    RunStatus.INTERRUPTED: 130,
}

# Statuses a finished sweep row may hold (interrupted runs are not final: rerun them).
FINAL_STATUSES = tuple(s.value for s in RunStatus if s is not RunStatus.INTERRUPTED)
FAILED_STATUSES = tuple(s.value for s in RunStatus if s.failed)


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal other than Ctrl-C (SIGTERM, SIGHUP), raised by the CLI's
    handler so that every signal takes the path of a Ctrl-C: partial log, metrics, exit
    128 + ``signum``."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal_name(signum))
        self.signum = int(signum)


def signal_name(signum: int) -> str:
    """``SIGTERM`` for 15; ``signal 99`` for a number without a name."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def interrupt_signal(exc: BaseException | None = None) -> int:
    """The signal behind an interruption: :class:`Interrupted`'s, SIGINT for a plain
    KeyboardInterrupt (or none given)."""
    return int(getattr(exc, "signum", signal.SIGINT))


def interruption_of(exc: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C or signal (:class:`Interrupted`) behind ``exc``: itself, or one in its
    ``__cause__`` / ``__context__`` chain. A signal that lands while a C extension module
    initialises reaches Python as that import's ``ImportError: initialization failed``, whose
    context is our exception. None if no interruption is behind it."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None


def interrupted_exit_code(exc: BaseException | None = None) -> int:
    """128 + the signal that stopped the run (130 for a plain KeyboardInterrupt, SIGINT)."""
    return 128 + interrupt_signal(exc)


def report_interruption(exc: BaseException, prog: str, when: str = "") -> int | None:
    """For a signal behind ``exc`` (:func:`interruption_of`): print ``"<prog>: interrupted
    (SIGxxx)<when>"`` on stderr, one line, and return the exit code (128 + the signal);
    None if ``exc`` is no interruption (the caller re-raises it)."""
    ki = interruption_of(exc)
    if ki is None:
        return None
    print(f"{prog}: interrupted ({signal_name(interrupt_signal(ki))}){when}", file=sys.stderr)
    return interrupted_exit_code(ki)


def exit_code(status: str) -> int:
    """Exit code of a status name; an unknown name is an error (3)."""
    try:
        return RunStatus(status).exit_code
    except ValueError:
        return 3
