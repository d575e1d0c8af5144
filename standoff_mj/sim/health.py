"""The health monitor: ends a run that crashed or diverged, with a reason."""

from __future__ import annotations

import math
from collections.abc import Callable

from standoff_mj.signals import VehicleState
from standoff_mj.sim.status import RunStatus

# Below this height of the centre of mass [m] the vehicle is on the ground: the arms
# (0.255 m) and legs touch it first.
CRASH_HEIGHT_M = 0.3
# Faster than this [m/s] down at the ground is a crash even where the vehicle may touch it
# (a landing): a fall from 0.46 m. PX4 lands at 0.7 m/s (MPC_LAND_SPEED); a multirotor's
# gear takes 1-2 m/s.
TOUCHDOWN_MAX_M_S = 3.0
# MuJoCo's warning counters cost a few microseconds to query: every this many samples.
WARNING_EVERY = 25


class HealthMonitor:
    """Checks the vehicle state at the log rate; ``check`` returns ``(status, reason)``
    to stop the run, or ``None``. ``sim`` supplies MuJoCo's own instability flags."""

    def __init__(self, sim) -> None:
        self.sim = sim

    def reset(self) -> None:
        """Nothing to forget (the counter is the log's sample count)."""

    def check(
        self,
        st: VehicleState,
        n_samples: int,
        vehicle: int | None = None,
        grounded: bool = False,
    ) -> tuple[str, str] | None:
        """``(status, reason)`` if the state at sample ``n_samples`` ends the run.
        ``vehicle``: a fleet's vehicle index (named in the reason; the world-wide MuJoCo
        flags are checked with vehicle 0, ``None``). ``grounded``: the vehicle may touch
        the ground now (disarmed, taking off, landing): contact is then no crash."""
        p, v = st.position_w, st.velocity_w
        who = "UAV" if vehicle is None else f"UAV {vehicle}"
        # A cheap check on floats already read; the warning counters now and then.
        if not math.isfinite(p[0] + p[1] + p[2] + v[0] + v[1] + v[2]):
            what = "state" if vehicle is None else f"{who} state"
            return (RunStatus.DIVERGED.value, f"{what} is not finite at t = {st.t:.3f} s")
        if p[2] < CRASH_HEIGHT_M:
            if not grounded:
                return (RunStatus.CRASHED.value, f"{who} hit the ground at t = {st.t:.2f} s")
            if v[2] < -TOUCHDOWN_MAX_M_S:
                return (
                    RunStatus.CRASHED.value,
                    f"{who} hit the ground at {-v[2]:.1f} m/s while landing at t = {st.t:.2f} s "
                    f"(a touchdown faster than {TOUCHDOWN_MAX_M_S:g} m/s)",
                )
        if vehicle is None and n_samples % WARNING_EVERY == 0:
            reason = self.sim.diverged()
            if reason:
                return (RunStatus.DIVERGED.value, f"{reason} at t = {st.t:.3f} s")
        return None


def _never() -> bool:
    return False


def grounded_reader(*blocks) -> Callable[[], bool]:
    """Whether any of ``blocks`` (a vehicle's controller, its guidance) says
    ``may_touch_ground`` now (always False where none has the attribute)."""
    says = [b for b in blocks if hasattr(b, "may_touch_ground")]
    if not says:
        return _never
    return lambda: any(b.may_touch_ground for b in says)


class FleetHealth:
    """Every vehicle's health at the log rate, and the closest approach of every pair.

    ``chains``: the rollout's :class:`~standoff_mj.sim.chain.VehicleChain` s over one world
    ``sim``. :meth:`check` returns vehicle 0's verdict first (it also reads MuJoCo's
    world-wide flags), then the first other vehicle's; a controller or guidance that says
    ``may_touch_ground`` (the offboard endpoint's arming switch) makes ground contact a
    landing, not a crash. ``min_separation`` [m] and ``min_separation_at`` ``(t [s], i, j)``
    are the smallest distance between two vehicles' centres of mass seen so far.
    """

    def __init__(self, sim, chains) -> None:
        self.monitor = HealthMonitor(sim)
        self.chains = tuple(chains)
        self._grounded = [grounded_reader(c.controller, c.guidance) for c in self.chains]
        self.reset()

    def reset(self) -> None:
        """Forget the closest approach."""
        self.monitor.reset()
        self.min_separation = math.inf
        self.min_separation_at: tuple[float, int, int] | None = None

    def check(self, t: float, n_samples: int) -> tuple[str, str] | None:
        """``(status, reason)`` if the state at log sample ``n_samples`` (time ``t`` [s])
        ends the run, else None."""
        c0 = self.chains[0]
        stop = self.monitor.check(c0.tick_state(), n_samples, grounded=self._grounded[0]())
        if len(self.chains) == 1:
            return stop
        # Every other vehicle's crash ends the run too; the separation of every pair.
        pos = [c.tick_state().position_w for c in self.chains]
        for c in self.chains[1:]:
            if stop is None:
                stop = self.monitor.check(c.tick_state(), 1, vehicle=c.index,
                                          grounded=self._grounded[c.index]())  # fmt: skip
        for i in range(len(pos)):
            for j in range(i + 1, len(pos)):
                a, b = pos[i], pos[j]
                d = math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)
                if d < self.min_separation:
                    self.min_separation = d
                    self.min_separation_at = (t, i, j)
        return stop
