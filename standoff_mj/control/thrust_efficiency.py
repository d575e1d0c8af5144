"""The rotors' thrust efficiency, estimated from the accelerometer, for the velocity loop.

On the power train (``rotors.thrust_map = "esc"``) the flight controller maps each rotor's
thrust command to a throttle by PX4's static thrust curve, which knows no inflow: in forward
flight the disc meets an axial airflow and delivers less thrust than commanded (~63 % at 20
m/s, docs/rotors-and-air.md). PX4 meets this with its hover-thrust estimator
(``mc_hover_thrust_estimator``: a one-state Kalman filter of the throttle that hovers, which
scales the collective). Ours does the same job in newtons: the efficiency

    eta = m f_z / T_c

(``f_z`` the accelerometer's body-z specific force [m/s^2], ``T_c`` the commanded collective
thrust [N], m the mass [kg]) low-passed with time constant ``time_constant_s``, and the
velocity loop's collective thrust divided by it, so what the rotors deliver is what the loop
asked for. The estimate includes whatever else acts along the body z axis (body drag, the
rotors' own inflow), as PX4's does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from standoff_mj.params import key
from standoff_mj.validate import positive

__all__ = ["ThrustEfficiencyParams", "ThrustEfficiency"]


@dataclass(frozen=True, slots=True)
class ThrustEfficiencyParams:
    """``[control.thrust_efficiency]``.

    enabled: estimate the efficiency and scale the collective by it (off: the commands are
    the loop's, as before). time_constant_s: the estimate's low-pass time constant [s] > 0.
    min_efficiency, max_efficiency: clamps of the estimate [-], 0 < min <= 1 <= max (a
    saturated or airborne-less sample cannot scale the thrust without bound).
    """

    enabled: bool = field(
        default=False,
        metadata=key("", "scale the collective by the thrust efficiency from the accelerometer"),
    )
    time_constant_s: float = field(
        default=1.0, metadata=key("s", "low-pass time constant of the efficiency estimate")
    )
    min_efficiency: float = field(
        default=0.5, metadata=key("-", "lower clamp of the efficiency estimate")
    )
    max_efficiency: float = field(
        default=1.5, metadata=key("-", "upper clamp of the efficiency estimate")
    )

    def __post_init__(self) -> None:
        own = "ThrustEfficiencyParams"
        if not isinstance(self.enabled, bool):
            raise ValueError(f"{own}.enabled must be true or false, got {self.enabled!r}")
        positive(own, "time_constant_s", self.time_constant_s)
        if not (0.0 < self.min_efficiency <= 1.0 <= self.max_efficiency < math.inf):
            raise ValueError(
                f"{own}.min_efficiency, max_efficiency must satisfy 0 < min <= 1 <= max, got "
                f"{self.min_efficiency!r}, {self.max_efficiency!r}"
            )


class ThrustEfficiency:
    """The estimate of the module docstring, updated at ``rate_hz`` [Hz].

    mass: vehicle mass [kg]; min_thrust: samples with a commanded collective below this [N]
    are skipped (on the ground, idling: no information)."""

    def __init__(self, params: ThrustEfficiencyParams, mass: float, rate_hz: float,
                 min_thrust: float) -> None:  # fmt: skip
        self.params = params
        self._mass = float(mass)
        # Exact discretisation of the first-order low-pass at the update period.
        self._alpha = 1.0 - math.exp(-1.0 / (rate_hz * params.time_constant_s))
        self._min_thrust = float(min_thrust)
        self.reset()

    def reset(self) -> None:
        """Start at 1 (the commands delivered as asked)."""
        self.eta = 1.0

    def update(self, f_z: float, thrust_cmd: float) -> float:
        """One sample: body-z specific force [m/s^2] and the commanded collective [N] that
        produced it; returns the estimate [-]."""
        if thrust_cmd > self._min_thrust:
            p = self.params
            raw = min(max(self._mass * f_z / thrust_cmd, p.min_efficiency), p.max_efficiency)
            self.eta += self._alpha * (raw - self.eta)
        return self.eta
