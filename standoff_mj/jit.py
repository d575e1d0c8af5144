"""Compile plain-Python kernels with numba, keeping the originals interpreted.

A kernel here is plain Python on floats and float64 arrays (no fastmath), so the same source
runs interpreted and compiled with the same bits; each kernel module's tests check that.
:func:`compile_kernels` builds them eagerly from their signatures (the build, 0.5-3.2 s per
set measured, or its on-disk cache load, 0.02-0.3 s, happens where a block is constructed,
never in a loop's first tick) and returns them as a namespace; the modules' own functions
stay interpreted. A kernel module declares its set once, with :func:`kernel_set`; the blocks
call it where they are constructed and every later call returns the same build.

Kernels may call kernels of other modules (given first, by the name the caller uses). numba's
on-disk cache is keyed on the caller's own source file only, so a callee changed elsewhere
would leave a stale cached caller: a set that spans modules carries a hash of all their
sources in its cache names, and any edit in any of them rebuilds the set.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import sys
import threading
import time
import types
from collections.abc import Callable

from standoff_mj.interrupts import native_section

__all__ = [
    "KERNEL_MODULES",
    "KernelSet",
    "build_all",
    "cold_build_seconds",
    "compile_kernels",
    "kernel_set",
    "kernel_sets",
    "set_build_reporter",
]

# A cold build (no cache yet: the first run in a fresh checkout) takes ~8-12 s in all; the
# CLI says so while it happens instead of sitting silent. Library users get no output.
_reporter: Callable[[str], None] | None = None
_cold_s = 0.0  # seconds spent building kernels that were not in the cache, this process


def set_build_reporter(report: Callable[[str], None] | None) -> None:
    """``report(line)`` is called once, when the first kernel of this process misses the
    on-disk cache (so is compiled, not loaded); ``None`` for silence (the default)."""
    global _reporter
    _reporter = report


def cold_build_seconds() -> float:
    """Seconds this process spent compiling kernels that were not in the cache [s]."""
    return _cold_s


def _sources_tag(modules: set[str]) -> str:
    h = hashlib.sha1()
    for name in sorted(modules):
        h.update(inspect.getsource(sys.modules[name]).encode())
    return h.hexdigest()[:12]


def compile_kernels(signatures: Callable[[object], dict]) -> types.SimpleNamespace:
    """``signatures(numba)`` -> ``{function: signature}``, callees before their callers;
    returns the compiled functions as attributes of their names. Each copy sees the compiled
    callees under their names; the originals are untouched."""
    import numba  # here, not at import: numba's import costs ~0.4 s

    sigs = signatures(numba)
    modules = {fn.__module__ for fn in sigs}
    tag = "" if len(modules) == 1 else "__" + _sources_tag(modules)

    def build(cache: bool) -> dict:
        global _cold_s, _reporter
        envs = {name: dict(sys.modules[name].__dict__) for name in modules}
        done = {}
        for fn, sig in sigs.items():
            env = envs[fn.__module__]
            env.update(done)
            copy = types.FunctionType(fn.__code__, env, fn.__name__, fn.__defaults__)
            copy.__qualname__ = fn.__qualname__ + tag
            t0 = time.perf_counter()
            done[fn.__name__] = disp = numba.njit(sig, cache=cache, nogil=True)(copy)
            stats = getattr(disp, "stats", None)  # None: NUMBA_DISABLE_JIT, the function itself
            if stats is not None and (not cache or sum(stats.cache_misses.values())):
                _cold_s += time.perf_counter() - t0
                if _reporter is not None:
                    report, _reporter = _reporter, None  # once a process
                    report(
                        "compiling the numba kernels (once: later runs load them from the "
                        "cache; ~10 s)"
                        if cache
                        else "compiling the numba kernels (no writable cache here: every "
                        "process compiles them, ~10 s)"
                    )
        return done

    with native_section():  # a signal in llvmlite's callbacks would be swallowed
        try:
            done = build(cache=True)
        except RuntimeError:  # "no locator available": nowhere writable (builds each time)
            done = build(cache=False)
    return types.SimpleNamespace(**done)


_SETS: list[KernelSet] = []


class KernelSet:
    """A module's kernels, compiled by :func:`compile_kernels` at the first call and the same
    namespace at every later one (the process's only build of them).

    ``signatures(numba)`` is :func:`compile_kernels`'s argument. A lock makes concurrent first
    calls (threads constructing blocks) wait for one build instead of racing two.
    """

    def __init__(self, signatures: Callable[[object], dict]) -> None:
        self.signatures = signatures
        self._ns: types.SimpleNamespace | None = None
        self._lock = threading.Lock()
        functools.update_wrapper(self, signatures)
        _SETS.append(self)

    def __call__(self) -> types.SimpleNamespace:
        """The compiled kernels, as attributes of their names (built here the first time)."""
        ns = self._ns
        if ns is None:
            with self._lock:
                ns = self._ns
                if ns is None:
                    ns = self._ns = self.build()
        return ns

    @property
    def built(self) -> bool:
        """Whether this process has built the set (a call returns it without building)."""
        return self._ns is not None

    def build(self) -> types.SimpleNamespace:
        """A new build of the set, not kept (calling the set keeps the first one)."""
        return compile_kernels(self.signatures)


def kernel_set(signatures: Callable[[object], dict]) -> KernelSet:
    """Decorator: ``@kernel_set def compiled(numba): return {fn: signature, ...}`` makes
    ``compiled()`` the module's kernels, built once per process (:class:`KernelSet`)."""
    return KernelSet(signatures)


def kernel_sets() -> tuple[KernelSet, ...]:
    """Every kernel set declared in this process (imported modules only)."""
    return tuple(_SETS)


# Every module that declares a kernel set (tests/test_jit.py checks the list is complete).
KERNEL_MODULES = (
    "standoff_mj.control.inner_kernel",
    "standoff_mj.control.velocity",
    "standoff_mj.estimation.ekf_kernel",
    "standoff_mj.estimation.kalman_kernel",
    "standoff_mj.estimation.nav_kernel",
    "standoff_mj.estimation.wind",
    "standoff_mj.guidance.law",
    "standoff_mj.sensing.noise",
    "standoff_mj.sensing.pose_kernel",
    "standoff_mj.world.air",
    "standoff_mj.world.dryden_field",
    "standoff_mj.world.rotor_kernel",
)


def build_all(report: Callable[[str], None] | None = None) -> dict[str, float]:
    """Build (or load from the cache) every kernel set of :data:`KERNEL_MODULES`: the cache
    a fresh checkout needs, built once at install (``make``'s set-up runs ``python -m
    standoff_mj.jit``) so its first run starts warm. Returns seconds per module."""
    import importlib

    out = {}
    for name in KERNEL_MODULES:
        t0 = time.perf_counter()
        mod = importlib.import_module(name)
        for obj in vars(mod).values():
            if isinstance(obj, KernelSet):
                obj()
        out[name] = time.perf_counter() - t0
        if report is not None:
            report(f"{name}: {out[name]:.2f} s")
    return out


if __name__ == "__main__":  # as __main__ this file is a second module: use the package's
    from standoff_mj import jit as _jit

    t = _jit.build_all(print)
    print(f"kernels ready in {sum(t.values()):.2f} s ({_jit.cold_build_seconds():.2f} s compiling)")
