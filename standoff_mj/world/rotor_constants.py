"""The rotors' constants as the MJCF declares them (``models/quadrotor_rotors.xml``).

:class:`RotorConstants` is read once from the ``<custom>`` numerics and the rotor
actuators; :mod:`standoff_mj.world.rotors` (the rotor-speed model) and its kernel's layout
(:mod:`standoff_mj.world.rotor_kernel`) take it from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from standoff_mj.world.blade_element import thrust_ratio
from standoff_mj.world.power import mjcf_numeric

__all__ = ["RotorConstants", "has_rotor_speed_model"]

_NUMERICS = (
    "rotor_thrust_coefficient",
    "rotor_time_constants",
    "rotor_drag_coefficient",
    "rotor_blade_lift",
    "rotor_inertia",
    "rotor_radius",
    "body_plate_drag",
)


def has_rotor_speed_model(model: mujoco.MjModel) -> bool:
    """True if the model declares the rotor-speed constants (``quadrotor_rotors.xml``)."""
    return mjcf_numeric(model, "rotor_thrust_coefficient") is not None


@dataclass(frozen=True)
class RotorConstants:
    """Rotor constants of the model, SI units.

    thrust_coefficient kT [N/(rad/s)^2] (static); tau_up, tau_down [s]; drag_coefficient kd
    [N/(m/s)/(rad/s)] (in the rotor plane); blade_lift sigma*a [1/rad] (solidity times the
    sections' lift-curve slope; with kT it fixes the blade pitch of the thrust ratio);
    inertia J_r [kg m^2] (about the spin axis); radius [m]; speed_idle, speed_max [rad/s]
    (the actuators' ctrlrange); km [m] (yaw torque per newton, |gear[5]|); spin: +1 for a
    rotor whose reaction torque on the body is +z (CW seen from above), -1 for CCW;
    positions_b: rotor sites relative to the centre of mass [m, body FLU]; plate_drag
    [N/(m/s)^2]: the airframe's flat-plate drag normal to body z, -k |v_air| v_air_z z_b;
    density [kg/m^3] (``option/density``).
    """

    thrust_coefficient: float
    tau_up: float
    tau_down: float
    drag_coefficient: float
    blade_lift: float
    inertia: float
    radius: float
    speed_idle: float
    speed_max: float
    km: float
    spin: tuple[float, ...]
    positions_b: tuple[tuple[float, float, float], ...]
    plate_drag: float
    density: float = 1.225

    @classmethod
    def from_model(cls, model: mujoco.MjModel, actuator_ids, body_id: int) -> RotorConstants:
        """Read the constants; raises ``ValueError`` naming what is missing or inconsistent."""
        vals = {}
        for name in _NUMERICS:
            v = mjcf_numeric(model, name)
            if v is None:
                raise ValueError(f"model has no <numeric name={name!r}> (rotor-speed model)")
            vals[name] = v
        ids = list(actuator_ids)
        lo = model.actuator_ctrlrange[ids, 0]
        hi = model.actuator_ctrlrange[ids, 1]
        if not (np.allclose(lo, lo[0]) and np.allclose(hi, hi[0])) or not 0 <= lo[0] < hi[0]:
            raise ValueError(f"rotor ctrlrange must be one [idle, max] speed >= 0, got {lo}..{hi}")
        for a in ids:
            if int(model.actuator_dyntype[a]) != int(mujoco.mjtDyn.mjDYN_FILTEREXACT):
                raise ValueError(f"rotor actuator {a} must have dyntype filterexact")
            s = model.actuator_trnid[a, 0]
            if not np.allclose(model.site_quat[s], (1.0, 0.0, 0.0, 0.0)):
                raise ValueError(f"rotor actuator {a}'s site must be aligned with the body")
        km = np.abs(model.actuator_gear[ids, 5])
        if not np.allclose(km, km[0]):
            raise ValueError(f"rotors must share one km, got {km}")
        com = model.body_ipos[body_id]
        pos = tuple(
            tuple(float(x) for x in model.site_pos[model.actuator_trnid[a, 0]] - com) for a in ids
        )
        tc = vals["rotor_time_constants"]
        if tc.size != 2 or np.any(tc <= 0):
            raise ValueError(f"rotor_time_constants must be two values > 0 [s], got {tc}")
        for name in ("rotor_thrust_coefficient", "rotor_blade_lift", "rotor_radius"):
            if not vals[name][0] > 0:
                raise ValueError(f"{name} must be > 0, got {vals[name][0]}")
        return cls(
            thrust_coefficient=float(vals["rotor_thrust_coefficient"][0]),
            tau_up=float(tc[0]),
            tau_down=float(tc[1]),
            drag_coefficient=float(vals["rotor_drag_coefficient"][0]),
            blade_lift=float(vals["rotor_blade_lift"][0]),
            inertia=float(vals["rotor_inertia"][0]),
            radius=float(vals["rotor_radius"][0]),
            speed_idle=float(lo[0]),
            speed_max=float(hi[0]),
            km=float(km[0]),
            spin=tuple(float(np.sign(model.actuator_gear[a, 5])) for a in ids),
            positions_b=pos,
            plate_drag=float(vals["body_plate_drag"][0]),
            density=float(model.opt.density),
        )

    @property
    def thrust_max(self) -> float:
        """Static thrust at the maximum speed [N per rotor]."""
        return self.thrust_coefficient * self.speed_max**2

    @property
    def static_ct(self) -> float:
        """Static thrust coefficient ``kT / (rho pi R^4)`` [-] (helicopter convention)."""
        return self.thrust_coefficient / (self.density * math.pi * self.radius**4)

    @property
    def blade_pitch(self) -> float:
        """Blade pitch at 0.75 R [rad] that gives ``kT`` in hover with ``blade_lift``:
        C_T = (sigma a / 2) (theta / 3 - lambda_h / 2), lambda_h = sqrt(C_T / 2)."""
        ct0 = self.static_ct
        return 3.0 * (ct0 / (0.5 * self.blade_lift) + 0.5 * math.sqrt(0.5 * ct0))

    def thrust(self, speed: float, v_axial: float, v_inplane: float = 0.0) -> float:
        """Thrust of one rotor [N] at ``speed`` [rad/s] with the airspeed ``v_axial`` along
        its axis (positive climbing) and ``v_inplane`` in its plane [m/s] (the exact
        :func:`thrust_ratio`, no expansion)."""
        tip = speed * self.radius
        f = thrust_ratio(
            0.5 * self.blade_lift, self.blade_pitch, self.static_ct,
            abs(v_inplane) / tip, v_axial / tip,
        )[0]  # fmt: skip
        return self.thrust_coefficient * speed * speed * f

    def rotor_drag_hover(self, mass: float, gravity: float = 9.81) -> float:
        """Linear drag of all rotors at hover speed, ``sum_i kd omega_h`` [N/(m/s)] (PX4's
        x500: 0.244)."""
        n = len(self.spin)
        return n * self.drag_coefficient * math.sqrt(mass * gravity / n / self.thrust_coefficient)

    def speed_for_thrust(self, thrust: float) -> float:
        """Static thrust-to-speed map [N -> rad/s] (still air), clipped to [idle, max]."""
        w = math.sqrt(max(thrust, 0.0) / self.thrust_coefficient)
        return min(self.speed_max, max(self.speed_idle, w))

    def induced_velocity(self, thrust: float, density: float) -> float:
        """Momentum-theory hover induced velocity v_h = sqrt(T / (2 rho A)) [m/s] of one rotor."""
        return math.sqrt(max(thrust, 0.0) / (2.0 * density * math.pi * self.radius**2))
