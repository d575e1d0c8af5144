"""Loop observers of the live links: stream each frame, and pace a run to the wall clock.

Both are :class:`standoff_mj.interfaces.Observer` s: pass them to
``build_rollout(..., observers=[pacer, stream])`` (in that order, so a packet leaves at
its wall time). They read a :class:`standoff_mj.signals.Frame` and never change the run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from standoff_mj.signals import Frame
from standoff_mj.validate import positive

__all__ = ["Encoder", "Sender", "Link", "LinkObserver", "RealTimePacer"]


class Encoder(Protocol):
    """Frame -> packets (e.g. :class:`~standoff_mj.links.fgnetfdm.FlightGearEncoder`)."""

    def reset(self) -> None: ...

    def encode(self, frame: Frame) -> list[bytes]: ...


class Sender(Protocol):
    """Takes one datagram (e.g. :class:`~standoff_mj.links.udp.UdpSender`)."""

    def send(self, data: bytes) -> bool: ...


@dataclass(frozen=True)
class Link:
    """One stream: what to send (encoder) and where (sender)."""

    encoder: Encoder
    sender: Sender


class LinkObserver:
    """Streams every frame through each link, at ``rate_hz`` [Hz] of simulated time."""

    def __init__(self, rate_hz: float, links: Sequence[Link]) -> None:
        positive("LinkObserver", "rate_hz", rate_hz)
        self.rate_hz = rate_hz
        self.links = tuple(links)
        self.frames = 0

    def reset(self) -> None:
        for link in self.links:
            link.encoder.reset()
        self.frames = 0

    def observe(self, frame: Frame) -> None:
        self.observe_fleet((frame,))

    def observe_fleet(self, frames: Sequence[Frame]) -> None:
        """Every vehicle's frame: an encoder with ``encode_fleet`` (MAVLink: one system per
        vehicle) takes them all, any other vehicle 0's."""
        for link in self.links:
            enc = link.encoder
            fleet = getattr(enc, "encode_fleet", None)
            packets = fleet(frames) if fleet is not None else enc.encode(frames[0])
            for packet in packets:
                link.sender.send(packet)
        self.frames += 1


class RealTimePacer:
    """Holds simulated time to the wall clock: at each frame it sleeps until
    ``t0 + t / speed`` (t0: the wall time of the first frame), or, if the run is behind,
    records the lag.

    rate_hz: how often it checks [Hz of simulated time]; speed: simulated seconds per wall
    second (1 = real time); warn_lag_s: the lag [s] at which ``report`` is told, once,
    that the machine cannot keep up. ``lag_s`` (latest), ``max_lag_s``, ``sim_s`` and
    ``wall_s`` (since the first frame) and :meth:`summary` report it.
    """

    def __init__(
        self,
        rate_hz: float,
        speed: float = 1.0,
        warn_lag_s: float = 0.25,
        report: Callable[[str], None] | None = None,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        positive("RealTimePacer", "rate_hz", rate_hz)
        positive("RealTimePacer", "speed", speed)
        positive("RealTimePacer", "warn_lag_s", warn_lag_s)
        self.rate_hz, self.speed, self.warn_lag_s = rate_hz, speed, warn_lag_s
        self._report, self._clock, self._sleep = report, clock, sleep
        self.reset()

    def reset(self) -> None:
        self._t0_wall: float | None = None
        self._t0_sim = 0.0
        self.lag_s = self.max_lag_s = 0.0
        self.sim_s = self.wall_s = 0.0
        self.frames = 0
        self._warned = False

    def observe(self, frame: Frame) -> None:
        now = self._clock()
        if self._t0_wall is None:
            self._t0_wall, self._t0_sim = now, frame.t
        due = self._t0_wall + (frame.t - self._t0_sim) / self.speed
        if now < due:
            self._sleep(due - now)
            self.lag_s = 0.0
        else:
            self.lag_s = now - due
            if self.lag_s > self.max_lag_s:
                self.max_lag_s = self.lag_s
            if self.lag_s > self.warn_lag_s and not self._warned and self._report is not None:
                self._warned = True
                self._report(
                    f"real time: {self.lag_s:.2f} s behind the wall clock at t = {frame.t:.2f} s "
                    f"(this machine cannot keep up at x{self.speed:g}); the run goes on"
                )
        self.frames += 1
        self.sim_s = frame.t - self._t0_sim
        self.wall_s = max(self._clock() - self._t0_wall, 0.0)

    def finish(self, t_end: float) -> None:
        """Wait until the wall time of ``t_end`` [s] (the run's end, after the last frame),
        so the whole run, not just its last frame, follows the clock."""
        if self._t0_wall is None:
            return
        due = self._t0_wall + (t_end - self._t0_sim) / self.speed
        now = self._clock()
        if now < due:
            self._sleep(due - now)
        self.sim_s = t_end - self._t0_sim
        self.wall_s = max(self._clock() - self._t0_wall, 0.0)

    def summary(self) -> str:
        """One line: the simulated span paced to the clock and the lag. The run's wall time
        and real-time factor are the summary's (one definition: the whole run's)."""
        return (
            f"real time x{self.speed:g}: {self.sim_s:.2f} s simulated paced to the wall clock; "
            f"lag max {self.max_lag_s:.3f} s, final {self.lag_s:.3f} s"
        )
