"""Signals held while native code that calls back into Python runs (numba's compiler).

numba compiles through llvmlite, which calls Python back through ctypes (its object cache's
notify). An exception raised by a signal handler inside such a callback is printed and
swallowed by ctypes: a Ctrl-C or a SIGTERM landing in a kernel's compile or cache load
would print a traceback and be lost, and the run would fly on. :class:`native_section`
marks such a span: the process's handler (:mod:`standoff_mj.app.entry`) records the
signal instead of raising, and the end of the outermost span delivers it again, in plain
Python, where it raises as anywhere else. Without our handler installed (a library user)
it changes nothing.
"""

from __future__ import annotations

import signal
import threading

__all__ = ["hold", "holding", "native_section"]

_depth = 0
_pending: int | None = None


def holding() -> bool:
    """Whether the main thread is inside a :class:`native_section`."""
    return _depth > 0


def hold(signum: int) -> None:
    """Record ``signum`` for delivery at the end of the span (the first one is kept)."""
    global _pending
    if _pending is None:
        _pending = signum


class native_section:
    """Context for a span of native code with Python callbacks (see the module docstring);
    nests; counts on the main thread only (signal handlers run there)."""

    def __enter__(self) -> None:
        global _depth
        self._main = threading.current_thread() is threading.main_thread()
        if self._main:
            _depth += 1

    def __exit__(self, *exc) -> None:
        global _depth, _pending
        if not self._main:
            return
        _depth -= 1
        if _depth == 0 and _pending is not None:
            signum, _pending = _pending, None
            signal.raise_signal(signum)  # the handler runs now, outside the callback
