"""Fleet link faults (``link_lost``, ``link_degraded``): what each vehicle hears, message
age, and a ring that re-spaces without a silent neighbour.

Every ``coop.comm_rate_hz`` each vehicle broadcasts its state (position and the target
estimate it flies on) on one shared channel. ``link_lost`` takes a vehicle's radio down
(it neither sends nor receives); ``link_degraded`` loses each of its broadcasts with
probability ``magnitude`` (its own seeded stream) and delays the others by
``latency_s``. A receiver keeps the last message it heard from each neighbour and its
age; a neighbour unheard for ``timeout_s`` is *silent*: left out of the ring (the phase
coordinator spaces the others without it, as for a dropped camera) until it is heard
again, when it is taken back. A vehicle that hears no
one flies its nominal speed. Fused estimates travel the same channel: a silent vehicle's
detections or estimates do not reach the fusion, and a vehicle whose radio is down flies
on its own estimate.

:class:`LinkCoordinator` wraps the fleet's :class:`standoff_mj.interfaces.Coordinator`;
:func:`link_fleet` wires the fusion's side into a built rollout. Runs without link faults
build neither (bit-identical to before).
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Sequence

import numpy as np

from standoff_mj.faults.spec import FaultSpec
from standoff_mj.signals import TrackStatus

__all__ = ["LinkCoordinator", "link_fleet", "SILENT_AFTER_PERIODS"]

SILENT_AFTER_PERIODS = 5  # broadcasts missed before a neighbour counts as silent


class LinkState:
    """Which vehicles' radios are up and which broadcasts get through, per comm tick."""

    def __init__(self, faults: Sequence[FaultSpec], n: int, rng: np.random.Generator) -> None:
        self.faults = tuple(f for f in faults if f.kind in ("link_lost", "link_degraded"))
        self.n, self._rng = n, rng

    def down(self, j: int, t: float) -> bool:
        """Vehicle ``j``'s radio is down at ``t`` [s] (``link_lost``)."""
        return any(f.kind == "link_lost" and f.hits(j) and f.active(t) for f in self.faults)

    def loss(self, j: int, t: float) -> float:
        """The probability that vehicle ``j``'s broadcast at ``t`` is lost (``link_degraded``)."""
        p = [
            f.level for f in self.faults if f.kind == "link_degraded" and f.hits(j) and f.active(t)
        ]
        return max(p) if p else 0.0

    def latency(self, j: int, t: float) -> float:
        """The extra delay [s] of vehicle ``j``'s messages sent at ``t`` (``link_degraded``)."""
        d = [f.latency_s for f in self.faults if f.kind == "link_degraded" and f.hits(j)
             and f.active(t)]  # fmt: skip
        return max(d) if d else 0.0

    def delivered(self, j: int, t: float) -> bool:
        """Whether vehicle ``j``'s broadcast at ``t`` gets through (draws for a degraded link
        only, so a clean link never touches the stream)."""
        if self.down(j, t):
            return False
        p = self.loss(j, t)
        return not (p > 0.0 and self._rng.random() < p)


class LinkCoordinator:
    """A :class:`standoff_mj.interfaces.Coordinator` around ``inner`` in which each vehicle
    computes its own speed from what it heard (module docstring).

    ``timeout_s`` [s]: message age after which a neighbour is silent. Log column
    ``fleet_silent`` (N,): how many neighbours each vehicle counts as silent; ``silent_since``
    (per vehicle, the first time it counted any; None)."""

    def __init__(self, inner, links: LinkState, timeout_s: float) -> None:
        self.inner, self.links, self.timeout_s = inner, links, float(timeout_s)
        n = links.n
        self.log_columns = {"fleet_silent": (n,)}
        self.reset()

    def reset(self) -> None:
        self._heard: list[tuple[float, tuple] | None] = [None] * self.links.n
        # Messages in flight: (delivery time, sending time, position) per sender.
        self._flying: list[list[tuple[float, float, tuple]]] = [[] for _ in range(self.links.n)]
        self.silent = [0] * self.links.n
        self.silent_since: list[float | None] = [None] * self.links.n

    def __getattr__(self, name: str):
        return getattr(self.__dict__["inner"], name)

    @property
    def heard(self) -> tuple[tuple[float, tuple] | None, ...]:
        """Per vehicle, the last of its broadcasts heard: (sending time [s], position [m,
        world ENU]); None before the first :meth:`speeds`."""
        return tuple(self._heard)

    def speeds(self, t, positions_w, estimates, active) -> list[float]:
        """Each vehicle's speed [m/s] from its own view: its own position, the last heard of
        the others, silent neighbours out of the ring."""
        n, links = self.links.n, self.links
        for j in range(n):
            if self._heard[j] is None:
                self._heard[j] = (t, tuple(positions_w[j]))
            elif links.delivered(j, t):
                self._flying[j].append((t + links.latency(j, t), t, tuple(positions_w[j])))
            arrived = [m for m in self._flying[j] if m[0] <= t + 1e-12]
            if arrived:
                self._flying[j] = [m for m in self._flying[j] if m[0] > t + 1e-12]
                self._heard[j] = max((m[1], m[2]) for m in arrived)
        out = []
        for i in range(n):
            deaf = links.down(i, t)
            pos, act = [], []
            count = 0
            for j in range(n):
                if j == i:
                    pos.append(positions_w[i])
                    act.append(active[i])
                    continue
                t_j, p_j = self._heard[j]
                fresh = not deaf and t - t_j <= self.timeout_s
                count += active[j] and not fresh
                pos.append(p_j)
                act.append(active[j] and fresh)
            self.silent[i] = count
            if count and self.silent_since[i] is None:
                self.silent_since[i] = t
            out.append(self.inner.speeds(t, pos, estimates, act)[i])
        return out

    def log_row(self, t: float) -> tuple:
        return tuple(float(x) for x in self.silent)


class _OwnOrShared:
    """What vehicle ``i`` flies on: the fused estimate while its radio is up, its own
    estimator's otherwise (``estimate()``, as the fusion's)."""

    def __init__(self, fusion, own, links: LinkState, i: int, clock) -> None:
        self.fusion, self.own, self.links, self.i, self._clock = fusion, own, links, i, clock

    def estimate(self):
        if self.links.down(self.i, self._clock()):
            return self.own.estimate()
        return self.fusion.estimate()

    def __getattr__(self, name: str):
        return getattr(self.__dict__["fusion"], name)


def _muted_source(src, links: LinkState, i: int, clock):
    """A CI fusion's source ``src`` of vehicle ``i`` that sends nothing (a LOST estimate:
    "nothing worth sending") while the link drops its broadcast, and the estimate of
    ``latency`` ago while the link delays it."""

    past: deque = deque()

    def source():
        t = clock()
        e = src()
        past.append((t, e))
        lat = links.latency(i, t)
        while len(past) > 1 and past[1][0] <= t - lat + 1e-12:
            past.popleft()
        if lat > 0.0:
            e = past[0][1] if past[0][0] <= t - lat + 1e-12 else None
        if e is not None and links.delivered(i, t):
            return e
        return dataclasses.replace(past[-1][1], status=TrackStatus.LOST)

    return source


def _muted_sink(sink, links: LinkState, i: int, queue: list):
    """A central fusion's detection sink for vehicle ``i``: nothing through a lost link; a
    delayed one queues the detection for :func:`link_fleet`'s flush."""

    def send(det, t):
        if links.delivered(i, t):
            lat = links.latency(i, t)
            if lat > 0.0:
                queue.append((t + lat, det))
            else:
                sink(det, t)

    return send


def link_fleet(rollout, links: LinkState) -> None:
    """Wire the fusion's side of the link faults into a built ``rollout``: each vehicle's
    broadcasts to the fusion go through ``links``, and a vehicle whose radio is down flies
    on its own estimate."""
    fusion = rollout._fusion  # noqa: SLF001 (the rollout's own fleet block)
    if fusion is None:
        return
    clock = lambda d=rollout.sim.data: d.time  # noqa: E731
    queue: list = []  # delayed detections: (delivery time, detection)
    for i, c in enumerate(rollout.chains):
        c.shared = _OwnOrShared(fusion, c.estimator, links, i, clock)
        if c.sink is not None:
            c.sink = _muted_sink(c.sink, links, i, queue)
    if hasattr(fusion, "send"):
        update, send = fusion.update, fusion.send

        def update_after_delivery(t: float) -> None:
            due = [m for m in queue if m[0] <= t + 1e-12]
            if due:
                queue[:] = [m for m in queue if m[0] > t + 1e-12]
                for td, det in sorted(due, key=lambda m: m[0]):
                    send(det, td)
            update(t)

        fusion.update = update_after_delivery
    if hasattr(fusion, "sources"):
        fusion.sources = [_muted_source(s, links, i, clock) for i, s in enumerate(fusion.sources)]
