"""Compile plain-Python kernels with numba, keeping the originals interpreted.

A kernel here is plain Python on floats and float64 arrays (no fastmath), so the same source
runs interpreted and compiled with the same bits; each kernel module's tests check that.
:func:`compile_kernels` builds them eagerly from their signatures (the build, 0.5-3.2 s per
set measured, or its on-disk cache load, 0.02-0.3 s, happens where a block is constructed,
never in a loop's first tick) and returns them as a namespace; the modules' own functions
stay interpreted.

Kernels may call kernels of other modules (given first, by the name the caller uses). numba's
on-disk cache is keyed on the caller's own source file only, so a callee changed elsewhere
would leave a stale cached caller: a set that spans modules carries a hash of all their
sources in its cache names, and any edit in any of them rebuilds the set.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
import types
from collections.abc import Callable

__all__ = ["compile_kernels"]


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
        envs = {name: dict(sys.modules[name].__dict__) for name in modules}
        done = {}
        for fn, sig in sigs.items():
            env = envs[fn.__module__]
            env.update(done)
            copy = types.FunctionType(fn.__code__, env, fn.__name__, fn.__defaults__)
            copy.__qualname__ = fn.__qualname__ + tag
            done[fn.__name__] = numba.njit(sig, cache=cache, nogil=True)(copy)
        return done

    try:
        done = build(cache=True)
    except RuntimeError:  # "no locator available": nowhere writable to cache (builds each time)
        done = build(cache=False)
    return types.SimpleNamespace(**done)
