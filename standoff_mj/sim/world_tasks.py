"""The world's tasks of a run, beside the vehicles' chains: the target's truth, the fleet's
phase coordination and the world blocks.

:class:`~standoff_mj.sim.rollout.Rollout` schedules them (its module docstring gives the
order): :class:`TargetTruth` moves the target once per tick for every block that reads
it; :func:`coordinate` sets each vehicle's speed from the fleet's coordinator;
:func:`world_block_tasks` ticks the world blocks (a varying wind, each vehicle's
rotor-speed model) after the controllers. Health is :class:`standoff_mj.sim.health.
FleetHealth`.
"""

from __future__ import annotations

from collections.abc import Sequence

from standoff_mj.interfaces import Coordinator, TargetMotion, WorldBlock
from standoff_mj.signals import extrapolate
from standoff_mj.sim.chain import VehicleChain
from standoff_mj.sim.scheduler import Task
from standoff_mj.world.wind import WindField

__all__ = ["TargetTruth", "coordinate", "world_block_tasks"]


class TargetTruth:
    """``truth(t)`` -> the target's true state at ``t`` [s]: the one of this tick (moved
    once by the rollout's target task, shared by every block that reads the truth), else
    ``target.state(t)``."""

    def __init__(self, target: TargetMotion) -> None:
        self.target = target
        self._ts = None

    def move(self, t: float):
        """The state at ``t`` [s], kept as this tick's."""
        self._ts = ts = self.target.state(t)
        return ts

    def __call__(self, t: float):
        ts = self._ts
        return ts if ts is not None and ts.t == t else self.target.state(t)


def coordinate(
    scenario, chains: Sequence[VehicleChain], coordinator: Coordinator, t: float
) -> None:
    """One step of the fleet's phase coordination at ``t`` [s]: drop the vehicle that
    ``vehicles.drop_index`` / ``drop_time`` name (its camera fails, it leaves the ring),
    then set each vehicle's ``guidance.speed`` [m/s] from ``coordinator.speeds`` on what
    each one flies on (its navigated position, the estimate it flies, extrapolated to
    ``t``; with ``guidance.wind = "observer"`` the estimate's velocity relative to the
    vehicle's wind estimate)."""
    s = scenario
    k = s.vehicles.drop_index
    if k >= 0 and t >= s.vehicles.drop_time and not chains[k].dropped:
        chains[k].dropped = True
    pos, est, active = [], [], []
    air = s.guidance.wind == "observer"
    for c in chains:
        pos.append(c.nav_state().position_w)
        e = c.flown()
        v = e.velocity_w
        if air:
            # With the wind term a vehicle flies v0 relative to the air around a target
            # that moves at v_t - w there: the phase it traverses uniformly is that one.
            w = c.wind_w
            v = (v[0] - w[0], v[1] - w[1], v[2])
        est.append((extrapolate(e, t), v))
        active.append(not c.dropped)
    for c, v in zip(chains, coordinator.speeds(t, pos, est, active), strict=True):
        c.guidance.speed = v


def world_block_tasks(
    world: Sequence[WorldBlock], chains: Sequence[VehicleChain], data, periods: dict[str, int]
) -> list[Task]:
    """``world<i>`` tasks, one per world block at ``periods["world<i>"]`` [steps], ticking
    ``wb.update(data.time)`` (``data``: the run's ``MjData``). Controllers without a wind
    observer (``wind_observer.source = "truth"``) get the wind field's wind at
    their own vehicle as their wind estimate after each of its updates (an ideal estimate, used
    with ``drag_airspeed``)."""
    wind_ests = [(k, e) for k, c in enumerate(chains) if c.wind_observer is None and (e := getattr(
        c.controller, "set_wind_estimate", None)) is not None]  # fmt: skip
    out = []
    for i, wb in enumerate(world):
        fn = lambda wb=wb: wb.update(data.time)  # noqa: E731
        if wind_ests and isinstance(wb, WindField):

            def fn(wb=wb):
                wb.update(data.time)
                winds = wb.vehicle_wind
                for k, est in wind_ests:
                    est(winds[k] if k < len(winds) else wb.wind_w)

        out.append(Task(f"world{i}", periods[f"world{i}"], fn))
    return out
