"""The wind observer's section of a scenario (``[wind_observer]``), apart from the observer
so that loading a scenario imports no estimator.

The keys wire the observer into each vehicle's chain (:mod:`standoff_mj.sim.vehicle`):
the velocity loop itself never reads them, it flies on whatever wind estimate it is given
(:meth:`standoff_mj.control.velocity.VelocityController.set_wind_estimate`). Until this
round they were ``control.velocity.wind_estimate`` and ``control.velocity.wind_time_constant``;
those keys still load, with a warning naming the new ones (``config.scenario``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from standoff_mj.params import key
from standoff_mj.validate import positive

__all__ = ["WIND_SOURCES", "WindObserverSpec"]

WIND_SOURCES = ("observer", "truth")


@dataclass(frozen=True)
class WindObserverSpec:
    """Where each vehicle's wind estimate comes from (``[wind_observer]``).

    source: ``"observer"`` (default: the vehicle's accelerometer drag,
    :class:`standoff_mj.estimation.wind.WindObserver`, at the velocity loop's rate) or
    ``"truth"`` (the wind at the vehicle, an ideal estimate). The estimate feeds the
    velocity loop's drag feed-forward on airspeed (``control.velocity.drag_airspeed``) and
    the guidance's wind term (``guidance.wind = "observer"``, which needs the observer).
    time_constant: the observer's first-order low-pass on the wind solved per update [s] > 0.
    """

    source: str = field(
        default="observer",
        metadata=key(
            "", "the wind estimate: 'observer' (accelerometer drag) or 'truth' (at the vehicle)"
        ),
    )
    time_constant: float = field(
        default=0.5, metadata=key("s", "low-pass time constant of the wind observer")
    )

    def __post_init__(self) -> None:
        own = "wind_observer"  # its messages name the scenario's key
        if self.source not in WIND_SOURCES:
            raise ValueError(f"{own}.source must be one of {WIND_SOURCES}, got {self.source!r}")
        positive(own, "time_constant", self.time_constant)
