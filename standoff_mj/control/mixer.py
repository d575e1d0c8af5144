"""Motor mixer: (collective thrust, body torque) -> per-rotor thrusts [N].

The allocation matrix ``B`` maps rotor thrusts ``f`` (N) to the wrench
``[T, tau_x, tau_y, tau_z] = B f`` (N, N m; body FLU); it is built from the
model's actuator sites and gears (:func:`standoff_mj.physics.allocation_matrix`)
and inverted once here. Saturation priority: roll/pitch torque first, then
collective thrust, then yaw torque (yaw is the weakest, slowest axis and losing
it briefly is harmless; losing roll/pitch is not).
"""

from __future__ import annotations

import numpy as np

from standoff_mj.control.setpoints import TorqueSetpoint


class Mixer:
    """``update(setpoint) -> (f0, f1, f2, f3)`` rotor thrusts [N] within ``[0, thrust_max]``."""

    def __init__(self, allocation: np.ndarray, thrust_max: float) -> None:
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
        self.allocation = b
        inv = np.linalg.inv(b)
        # Columns of B^-1 as plain tuples: 4 rotors x 4 inputs of scalar math in the hot path.
        self._c = tuple(tuple(float(v) for v in inv[:, j]) for j in range(4))
        self.thrust_max = float(thrust_max)

    def reset(self) -> None:
        """Stateless; present for a uniform loop interface."""

    def update(self, sp: TorqueSetpoint) -> tuple[float, float, float, float]:
        """Rotor thrusts [N] for the wrench ``sp`` with the saturation priorities above."""
        c0, c1, c2, c3 = self._c
        t = sp.thrust
        tx, ty, tz = sp.torque_b
        umax = self.thrust_max
        d = [tx * c1[i] + ty * c2[i] for i in range(4)]
        u = [t * c0[i] + d[i] for i in range(4)]
        lo, hi = min(u), max(u)
        if lo < 0.0 or hi > umax:
            spread = max(d) - min(d)
            if spread > umax:
                # Roll/pitch alone exceed the range: scale them and centre in the range.
                s = umax / spread
                dmin = min(d) * s
                u = [d[i] * s - dmin for i in range(4)]
            else:
                # Keep roll/pitch, give up collective thrust: shift all rotors together.
                shift = -lo if lo < 0.0 else umax - hi
                u = [u[i] + shift for i in range(4)]
        # Yaw with what headroom is left on every rotor.
        lam = 1.0
        for i in range(4):
            y = tz * c3[i]
            if y > 0.0:
                lam = min(lam, (umax - u[i]) / y)
            elif y < 0.0:
                lam = min(lam, -u[i] / y)
        lam = max(lam, 0.0)
        return (
            min(umax, max(0.0, u[0] + lam * tz * c3[0])),
            min(umax, max(0.0, u[1] + lam * tz * c3[1])),
            min(umax, max(0.0, u[2] + lam * tz * c3[2])),
            min(umax, max(0.0, u[3] + lam * tz * c3[3])),
        )
