"""The multi-rate scheduler: tasks at whole multiples of the physics step, MuJoCo in C between.

It knows no block by name. Each :class:`Task` has a period in physics steps and a
callable; over one hyper-period (the least common multiple of the periods) the
scheduler precomputes which tasks are due at which step, and runs
``mj_step(m, d, n)`` for the ``n`` steps to the next event, so the physics step never
forces any Python to run. ``physics(n)`` may replace that call (the rollout's in-step inner
loops, :mod:`standoff_mj.sim.instep`). Tasks due at the same step run in the order they were given
(the data flow: truth, log, sensing and estimation, guidance, control).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import reduce

import mujoco

from standoff_mj.validate import steps_per_period

__all__ = ["Task", "Scheduler", "hyperperiod_pattern", "period_steps"]


@dataclass(frozen=True)
class Task:
    """A callable run every ``period`` physics steps (from step 0). name: for errors and
    listings only."""

    name: str
    period: int
    fn: Callable[[], None]

    def __post_init__(self) -> None:
        if isinstance(self.period, bool) or not isinstance(self.period, int) or self.period < 1:
            raise ValueError(f"task {self.name!r}: period must be an integer >= 1 step, "
                             f"got {self.period!r}")  # fmt: skip


def period_steps(name: str, rate_hz: float, physics_dt: float) -> int:
    """Steps per period of a block at ``rate_hz`` [Hz]; raises naming ``name`` and the
    rate unless the period is a whole multiple of the physics step ``physics_dt`` [s]."""
    return steps_per_period(name, rate_hz, physics_dt)


def hyperperiod_pattern(periods: Sequence[int]) -> list[tuple[tuple[int, ...], int]]:
    """One hyper-period as ``[(indices of the due periods, steps to the next event), ...]``.

    Events are the steps ``k`` in ``[0, lcm)`` where some period divides ``k``; the step
    counts add up to the lcm.
    """
    lcm = reduce(math.lcm, periods)
    events = sorted({k for p in periods for k in range(0, lcm, p)})
    pattern = []
    for i, k in enumerate(events):
        nxt = events[i + 1] if i + 1 < len(events) else lcm
        pattern.append((tuple(j for j, p in enumerate(periods) if k % p == 0), nxt - k))
    return pattern


class Scheduler:
    """Runs ``tasks`` on ``(model, data)``, resumably: ``run`` may be called again and
    continues where the last call stopped (an environment steps it a control period at a
    time; a rollout runs it once).

    ``run(n_steps, stop, progress)``: ``stop()`` is asked at the end of each hyper-period
    and after each event of a partial one (a crash or divergence found by a task takes
    effect there) and returns True to end the call; ``progress(t_sim)`` is called about
    once per simulated second. Returns the number of physics steps taken by this call;
    ``steps`` counts them over all calls.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        tasks: Sequence[Task],
        physics: Callable[[int], None] | None = None,
    ):
        if not tasks:
            raise ValueError("Scheduler needs at least one task")
        self.model, self.data = model, data
        # physics(n): n physics steps; default mj_step(model, data, n). A replacement may run
        # compiled blocks inside the steps (standoff_mj.sim.instep).
        self._physics = physics
        self.tasks = tuple(tasks)
        self.pattern = [
            (tuple(self.tasks[j].fn for j in due), n)
            for due, n in hyperperiod_pattern([t.period for t in self.tasks])
        ]
        self.cycle = sum(n for _, n in self.pattern)
        self.steps = 0
        self._i = 0  # the event (pattern entry) the next step belongs to
        self._into = 0  # steps already taken after that event (its tasks ran if > 0)

    def _stepper(self) -> Callable[[int], None]:
        if self._physics is not None:
            return self._physics
        # mujoco.mj_step looked up per run (a profiler may wrap it).
        return functools.partial(mujoco.mj_step, self.model, self.data)

    def _partial(self, budget: int, stop: Callable[[], bool]) -> int:
        """Event by event, at most ``budget`` steps, until the cycle's end."""
        step = self._stepper()
        pattern = self.pattern
        done = 0
        while done < budget:
            fns, n = pattern[self._i]
            if self._into == 0:
                for fn in fns:
                    fn()
            k = min(n - self._into, budget - done)
            step(k)
            done += k
            self._into += k
            if self._into == n:
                self._i = (self._i + 1) % len(pattern)
                self._into = 0
            if stop() or (self._i == 0 and self._into == 0):
                break
        self.steps += done
        return done

    def run(
        self,
        n_steps: int,
        stop: Callable[[], bool] = lambda: False,
        progress: Callable[[float], None] | None = None,
    ) -> int:
        m, d = self.model, self.data
        step = self._stepper()
        pattern, cycle = self.pattern, self.cycle
        every = max(1, round(1.0 / m.opt.timestep))  # steps per simulated second
        done = 0
        if (self._i or self._into) and not stop():  # finish the cycle a last call left open
            done += self._partial(n_steps, stop)
        # Whole hyper-periods without per-event bookkeeping.
        while done + cycle <= n_steps and not stop():
            for fns, n in pattern:
                for fn in fns:
                    fn()
                step(n)
            done += cycle
            self.steps += cycle
            if progress is not None and self.steps % every < cycle:
                progress(d.time)
        # The last, partial hyper-period.
        if done < n_steps and not stop():
            done += self._partial(n_steps - done, stop)
        return done
