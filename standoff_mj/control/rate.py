"""Rate loop: body-rate setpoint -> body torque (PID, derivative on measurement).

``tau = J (kp e + ki int(e) - kd d(omega)/dt) + omega x J omega`` with the inertia
``J`` read from the model, so the gains are in angular-acceleration units and do
not change with the vehicle's size.
"""

from __future__ import annotations

import numpy as np

from standoff_mj.control import inner_kernel as ik
from standoff_mj.control.gains import RateGains
from standoff_mj.control.setpoints import RateSetpoint, TorqueSetpoint
from standoff_mj.frames import Vec3
from standoff_mj.validate import positive


class RateController:
    """``update(rate_b, setpoint) -> TorqueSetpoint`` at a fixed period ``dt`` [s].

    The maths is :func:`standoff_mj.control.inner_kernel.rate_torque` (compiled); its state
    (integrals, last rates, filtered derivative) lives in ``state``, the kernel's ``st``
    vector (a cascade passes the one its compiled inner loop uses; default: its own).
    """

    def __init__(
        self, gains: RateGains, inertia_b: Vec3, dt: float, state: np.ndarray | None = None
    ) -> None:
        positive("RateController", "dt", dt)
        for i, j in enumerate(inertia_b):
            positive("RateController", f"inertia_b[{i}]", j)
        self._gains, self._inertia_b, self._dt = gains, tuple(float(j) for j in inertia_b), dt
        self._prm = ik.make_params(None, gains, self._inertia_b, dt, None, 0.0)
        self._st = np.zeros(ik.S_SIZE) if state is None else state
        self._torque = ik.compiled().rate_torque
        self.mixer = None  # set by the cascade for freeze_on_saturation
        self.reset()

    # Fixed at construction (the compiled step reads them from its parameter vector).
    gains = property(lambda self: self._gains, doc="The PID gains (read-only).")
    inertia_b = property(lambda self: self._inertia_b, doc="Inertia [kg m^2], body (read-only).")
    dt = property(lambda self: self._dt, doc="The loop period [s] (read-only).")

    def reset(self) -> None:
        """Zero the integrators and the derivative memory."""
        self._st[ik.S_I : ik.S_D + 3] = 0.0

    @property
    def integral(self) -> Vec3:
        """Integral terms [rad/s^2], body FLU."""
        i = ik.S_I
        return tuple(self._st[i : i + 3].tolist())

    @integral.setter
    def integral(self, value: Vec3) -> None:
        self._st[ik.S_I : ik.S_I + 3] = value

    def update(self, rate_b: Vec3, sp: RateSetpoint) -> TorqueSetpoint:
        """One rate-loop step; ``rate_b`` is the measured body rate [rad/s]."""
        return TorqueSetpoint(self.torque(rate_b, sp.rate_b), sp.thrust)

    def torque(self, rate_b: Vec3, rate_sp_b: Vec3) -> Vec3:
        """One rate-loop step on plain tuples: body torque [N m, FLU] (updates the state)."""
        mx = self.mixer
        hold_rp = mx is not None and mx.saturated_rp
        hold_yaw = mx is not None and mx.saturated_yaw
        return self._torque(*rate_b, *rate_sp_b, hold_rp, hold_yaw, self._prm, self._st)
