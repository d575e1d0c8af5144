"""Compile a module's plain-Python kernels with numba, keeping the originals interpreted.

A kernel here is plain Python on floats and float64 arrays (no fastmath), so the same source
runs interpreted and compiled with the same bits; each kernel module's tests check that.
:func:`compile_kernels` builds them eagerly from their signatures (the build, ~2 s, or its
on-disk cache load, ~0.1-0.6 s, happens where a block is constructed, never in a loop's
first tick) and returns them as a namespace; the module's own functions stay interpreted.
Kernels may call each other only within one module: numba's cache is keyed on the caller's
source file, so a callee elsewhere could change without the cached caller noticing.
"""

from __future__ import annotations

import types
from collections.abc import Callable

__all__ = ["compile_kernels"]


def compile_kernels(signatures: Callable[[object], dict]) -> types.SimpleNamespace:
    """``signatures(numba)`` -> ``{function: signature}``, callees before their callers, all
    from one module; returns the compiled functions as attributes of their names. Each copy
    sees the compiled callees under their names; the originals are untouched."""
    import numba  # here, not at import: numba's import costs ~0.4 s

    sigs = signatures(numba)
    modules = {fn.__module__ for fn in sigs}
    if len(modules) != 1:
        raise ValueError(f"compile_kernels: kernels from one module only, got {sorted(modules)}")

    def build(cache: bool) -> dict:
        env = dict(next(iter(sigs)).__globals__)
        for fn, sig in sigs.items():
            copy = types.FunctionType(fn.__code__, env, fn.__name__, fn.__defaults__)
            copy.__qualname__ = fn.__qualname__
            env[fn.__name__] = numba.njit(sig, cache=cache, nogil=True)(copy)
        return env

    try:
        env = build(cache=True)
    except RuntimeError:  # "no locator available": nowhere writable to cache (builds each time)
        env = build(cache=False)
    return types.SimpleNamespace(**{fn.__name__: env[fn.__name__] for fn in sigs})
