"""Compiled inner loops run inside ``mj_step``, from MuJoCo's control callback.

The inner loop (attitude, rate, mixer: :mod:`standoff_mj.control.inner_kernel`) ticks every
few physics steps (250 Hz on a 1 kHz step). Run as a scheduler task, each tick is a Python
call and splits the physics into ``mj_step(m, d, 4)`` calls. :class:`InStepPhysics` instead
calls ``mj_step(m, d, n)`` once between the Python tasks, with ``mjcb_control`` set to a
numba ``cfunc`` that runs each bound vehicle's compiled tick at the start of every
``period``-th step: the same function on the same inputs (``qpos`` / ``qvel`` at the step's
start, as the task read them; ``ctrl`` written before the actuation stage reads it), so a
run's bits do not change (tests/test_kernels.py). Measured: 3.44-3.46 us per physics step
against 3.71-3.72 for the task path and 3.37 for bare ``mj_step`` (BENCHMARKS.md).

Where it applies (:func:`standoff_mj.sim.rollout.Rollout` checks; otherwise the ticks stay
tasks): every vehicle on our compiled fast path (``Cascade.bind_inner``, thrust actuators, no
navigator), one forward pass per step (Euler or implicitfast), no world block (those run
after the controllers within a tick and may read their commands), the inner period dividing
every other task's, and no control callback of anyone else's.

The callback is process-wide (MuJoCo's callbacks are global): it is installed while at least
one :class:`InStepPhysics` is open and acts only on the ``mjData`` of a span in progress (a
registry row holds its address during the ``mj_step`` call only), so any other stepping in
the process runs as without it, for a scan of 16 registry rows per step (~0.04-0.06 us on
a 5 us bare step, measured). If another
callback replaces it, the next span notices and ticks from Python instead (the same bits).
The callback calls no MuJoCo function, so it raises no MuJoCo error; ``mj_step``'s own errors
reach Python through the bindings as usual.
"""

from __future__ import annotations

import ctypes
import os
import threading
import weakref
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from standoff_mj.control import inner_kernel
from standoff_mj.interrupts import native_section
from standoff_mj.kernel_layout import Layout

__all__ = ["InStepPhysics", "available", "split_tasks"]

MAX_SLOTS = 16
# A registry row: mjData address while a span runs (else 0), the addresses of the quat (4),
# rate (3), prm, st and thrust-out (4) float64 arrays, the period [steps], the step counter.
ROW = Layout("in-step registry row", "data", "quat", "rate", "prm", "st", "out", "period", "count")
R_DATA, R_QUAT, R_RATE, R_PRM, R_ST, R_OUT, R_PERIOD, R_COUNT = ROW.offsets(*ROW.slots)
R_SIZE = ROW.size

_REG = np.zeros((MAX_SLOTS, R_SIZE), dtype=np.int64)
_free = list(range(MAX_SLOTS))
_open = 0  # InStepPhysics objects not yet closed
_lock = threading.Lock()
_callback = None  # (cfunc, ctypes function pointer), built on first use


def _build_callback():
    """The ``mjcb_control`` callback, compiled once per process (~0.5 s: the registry's
    address is a constant of its code, so it is not cached; the tick it calls is)."""
    import numba
    from numba import types as nt
    from numba.extending import intrinsic

    tick = inner_kernel.compiled().inner_tick_views
    reg_addr = _REG.ctypes.data

    def pointer(dtype):
        @intrinsic
        def to_ptr(typingctx, addr):
            sig = nt.CPointer(dtype)(addr)

            def codegen(context, builder, signature, args):
                return builder.inttoptr(args[0], context.get_value_type(nt.CPointer(dtype)))

            return sig, codegen

        return to_ptr

    f64, i64 = pointer(nt.float64), pointer(nt.int64)
    p_size, s_size = inner_kernel.P_SIZE, inner_kernel.S_SIZE

    @numba.cfunc(nt.void(nt.intp, nt.intp), nogil=True)
    def control(m, d):
        reg = numba.carray(i64(reg_addr), (MAX_SLOTS, R_SIZE))
        for i in range(MAX_SLOTS):
            if reg[i, R_DATA] == d:
                c = reg[i, R_COUNT]
                reg[i, R_COUNT] = c + 1
                if c % reg[i, R_PERIOD] == 0:
                    tick(
                        numba.carray(f64(reg[i, R_QUAT]), 4),
                        numba.carray(f64(reg[i, R_RATE]), 3),
                        numba.carray(f64(reg[i, R_PRM]), p_size),
                        numba.carray(f64(reg[i, R_ST]), s_size),
                        numba.carray(f64(reg[i, R_OUT]), 4),
                        0.0,  # thrust actuators (ctrl in newtons)
                    )

    fp = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(control.address)
    return control, fp


def enabled() -> bool:
    """The switch: ``STANDOFF_MJ_INSTEP=0`` turns the in-step path off (the rollout ticks from
    Python between ``mj_step`` chunks, the same bits), and so does ``NUMBA_DISABLE_JIT=1``
    (the interpreted debugging mode: a ``cfunc`` cannot wrap an interpreted tick)."""
    from numba.core import config as numba_config

    return os.environ.get("STANDOFF_MJ_INSTEP", "1") != "0" and not numba_config.DISABLE_JIT


def available(model: mujoco.MjModel, n: int = 1) -> bool:
    """Whether ``n`` vehicles can tick inside ``mj_step`` on ``model`` in this process now:
    the switch is on (:func:`enabled`), one forward pass per step, no control callback of
    anyone else's, ``n`` rows free."""
    if not enabled():
        return False
    one_pass = model.opt.integrator in (
        mujoco.mjtIntegrator.mjINT_EULER, mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    )  # fmt: skip
    cb = mujoco.get_mjcb_control()
    ours = cb is None or (_callback is not None and cb is _callback[1])
    return one_pass and ours and len(_free) >= n


def _release(slots: list[int]) -> None:
    global _open
    with _lock:
        for s in slots:
            _REG[s] = 0
            _free.append(s)
        _open -= 1
        if _open == 0 and _callback is not None and mujoco.get_mjcb_control() is _callback[1]:
            mujoco.set_mjcb_control(None)


class InStepPhysics:
    """``physics(n)``: ``mj_step(model, data, n)`` with the bound inner ticks run inside it.

    ``bindings``: per vehicle ``(quat, rate, prm, st, out)`` contiguous float64 arrays (the
    arguments of :func:`standoff_mj.control.inner_kernel.inner_tick_views`: quat and rate
    live views of ``qpos`` / ``qvel``, out of ``ctrl``), all ticking every ``period`` physics
    steps from this object's first step on; ``fallback``: per vehicle the same tick as a
    Python callable (used if another control callback displaced ours). The scheduler's
    physics (``Scheduler(..., physics=...)``). It keeps the arrays alive; :meth:`close`
    (or garbage collection) frees its registry rows.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        bindings: Sequence[tuple[np.ndarray, ...]],
        period: int,
        fallback: Sequence[Callable[[], None]],
    ) -> None:
        global _callback, _open
        if not bindings or len(fallback) != len(bindings):
            raise ValueError("InStepPhysics needs one fallback per binding, at least one")
        if isinstance(period, bool) or not isinstance(period, int) or period < 1:
            raise ValueError(f"InStepPhysics: period must be an integer >= 1 step, got {period!r}")
        shapes = (4, 3, inner_kernel.P_SIZE, inner_kernel.S_SIZE, 4)
        for b in bindings:
            for a, n in zip(b, shapes, strict=True):
                if a.dtype != np.float64 or a.shape != (n,) or not a.flags.c_contiguous:
                    raise ValueError(f"InStepPhysics: arrays must be contiguous float64 of "
                                     f"shapes {shapes}, got {a.dtype} {a.shape}")  # fmt: skip
        with _lock:
            if len(_free) < len(bindings):
                raise RuntimeError(f"InStepPhysics: all {MAX_SLOTS} registry rows in use")
            if _callback is None:
                with native_section():  # numba: a signal is delivered after it
                    _callback = _build_callback()
            self._slots = [_free.pop() for _ in bindings]
            _open += 1
        self.model, self.data, self.period = model, data, period
        self._keep = [tuple(b) for b in bindings]
        self._fallback = tuple(fallback)
        self._d = data._address
        self._fp = _callback[1]
        for s, (q, w, prm, st, out) in zip(self._slots, self._keep, strict=True):
            _REG[s] = (0, q.ctypes.data, w.ctypes.data, prm.ctypes.data, st.ctypes.data,
                       out.ctypes.data, period, 0)  # fmt: skip
        self._close = weakref.finalize(self, _release, list(self._slots))

    def close(self) -> None:
        """Free the registry rows (the callback goes when the last one closes)."""
        self._close()

    def __call__(self, n: int) -> None:
        cb = mujoco.get_mjcb_control()
        if cb is not self._fp:
            if cb is not None:  # someone else's callback: tick from here, leave it in place
                self._step_python(n)
                return
            mujoco.set_mjcb_control(self._fp)
        slots, d = self._slots, self._d
        for s in slots:
            _REG[s, R_DATA] = d
        try:
            mujoco.mj_step(self.model, self.data, n)
        finally:
            for s in slots:
                _REG[s, R_DATA] = 0

    def _step_python(self, n: int) -> None:
        """The same ticks from Python between ``mj_step`` chunks (the same bits)."""
        m, d, p = self.model, self.data, self.period
        s0 = self._slots[0]
        while n > 0:
            c = int(_REG[s0, R_COUNT])
            if c % p == 0:
                for fn in self._fallback:
                    fn()
            k = min(p - c % p, n)
            mujoco.mj_step(m, d, k)
            _REG[self._slots, R_COUNT] += k
            n -= k


def split_tasks(sim, chains, has_world: bool, period: int, tasks: list) -> tuple[list, object]:
    """``(tasks, physics)``: the inner loops moved into ``mj_step`` where they may be, as an
    :class:`InStepPhysics` and the other tasks; else ``(tasks, None)``.

    They may where every vehicle (``chains``) flies our compiled inner loop on thrust
    actuators (a :class:`~standoff_mj.control.inner_kernel.BoundTick` with ``kt = 0``), no
    world block runs (``has_world``: a rotor-speed model is one anyway), the inner
    ``period`` [steps] divides every other task's, and the model leaves ``mjcb_control``
    free (:func:`available`)."""
    fasts = [c._inner_fast for c in chains]
    if has_world or not all(isinstance(f, inner_kernel.BoundTick) and f.kt == 0.0 for f in fasts):
        return tasks, None
    inner = {"inner" if c.index == 0 else f"inner[{c.index}]" for c in chains}
    rest = [t for t in tasks if t.name not in inner]
    if any(t.period % period for t in rest) or not available(sim.model, len(fasts)):
        return tasks, None
    physics = InStepPhysics(sim.model, sim.data, [f.arrays for f in fasts], period, fasts)
    return rest, physics
