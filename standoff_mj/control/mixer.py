"""Motor mixer: (collective thrust, body torque) -> per-rotor thrusts [N].

The allocation matrix ``B`` maps rotor thrusts ``f`` (N) to the wrench
``[T, tau_x, tau_y, tau_z] = B f`` (N, N m; body FLU); it is built from the
model's actuator sites and gears (:func:`standoff_mj.world.physics.allocation_matrix`)
and inverted once here. Saturation priority: roll/pitch torque first, then
collective thrust, then yaw torque (yaw is the weakest, slowest axis and losing
it briefly is harmless; losing roll/pitch is not).
"""

from __future__ import annotations

import numpy as np

from standoff_mj.control import inner_kernel as ik
from standoff_mj.control.setpoints import TorqueSetpoint


class Mixer:
    """``update(setpoint) -> (f0, f1, f2, f3)`` rotor thrusts [N] within ``[0, thrust_max]``.

    The maths is :func:`standoff_mj.control.inner_kernel.mix` (compiled); the saturation
    flags live in ``state``, the kernel's ``st`` vector (a cascade passes its own; default:
    the mixer's).
    """

    def __init__(
        self, allocation: np.ndarray, thrust_max: float, state: np.ndarray | None = None
    ) -> None:
        b = np.asarray(allocation, dtype=float)
        if b.shape != (4, 4):
            raise ValueError(f"Mixer: allocation must be 4x4, got shape {b.shape}")
        if np.linalg.matrix_rank(b) < 4:
            raise ValueError(
                "Mixer: allocation matrix has rank "
                f"{np.linalg.matrix_rank(b)} < 4: thrust, roll, pitch and yaw are not independent"
            )
        if not thrust_max > 0:
            raise ValueError(f"Mixer: thrust_max must be > 0, got {thrust_max!r}")
        self._allocation, self._inverse, self._thrust_max = b, np.linalg.inv(b), float(thrust_max)
        self._prm = ik.make_params(
            None, None, (0.0, 0.0, 0.0), 1.0, self._inverse, self._thrust_max
        )
        self._st = np.zeros(ik.S_SIZE) if state is None else state
        self._mix = ik.compiled().mix
        self.reset()

    # Fixed at construction (the compiled mix reads them from its parameter vector).
    allocation = property(lambda self: self._allocation, doc="B (4 x 4), read-only.")
    inverse = property(lambda self: self._inverse, doc="B^-1 (4 x 4), read-only.")
    thrust_max = property(lambda self: self._thrust_max, doc="Rotor thrust limit [N], read-only.")

    def reset(self) -> None:
        """Clear the saturation flags (``saturated_rp``: roll/pitch/collective clipped;
        ``saturated_yaw``: yaw torque cut) of the last mix."""
        self.saturated_rp = False
        self.saturated_yaw = False

    @property
    def saturated_rp(self) -> bool:
        """The last mix clipped roll/pitch or collective thrust."""
        return bool(self._st[ik.S_SAT_RP])

    @saturated_rp.setter
    def saturated_rp(self, value: bool) -> None:
        self._st[ik.S_SAT_RP] = 1.0 if value else 0.0

    @property
    def saturated_yaw(self) -> bool:
        """The last mix cut the yaw torque."""
        return bool(self._st[ik.S_SAT_YAW])

    @saturated_yaw.setter
    def saturated_yaw(self, value: bool) -> None:
        self._st[ik.S_SAT_YAW] = 1.0 if value else 0.0

    def update(self, sp: TorqueSetpoint) -> tuple[float, float, float, float]:
        """Rotor thrusts [N] for the wrench ``sp`` with the saturation priorities above."""
        return self.mix(sp.thrust, sp.torque_b)

    def mix(
        self, t: float, torque_b: tuple[float, float, float]
    ) -> tuple[float, float, float, float]:
        """:meth:`update` on plain values: collective thrust [N], body torque [N m]."""
        f0, f1, f2, f3, sat_rp, sat_yaw = self._mix(t, *torque_b, self._prm)
        st = self._st
        st[ik.S_SAT_RP] = 1.0 if sat_rp else 0.0
        st[ik.S_SAT_YAW] = 1.0 if sat_yaw else 0.0
        return (f0, f1, f2, f3)
