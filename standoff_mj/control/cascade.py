"""The flight-control cascade: velocity -> attitude -> rate -> mixer, each at its own rate.

Each loop is a plain object with ``reset()`` and ``update(...)``; the cascade only
holds them, checks that every loop period is a whole multiple of the physics
step, and passes the output of one loop to the next. It is a
:class:`standoff_mj.interfaces.FlightController`: the loop calls
:meth:`Cascade.update_velocity` at ``velocity_hz`` and :meth:`Cascade.update_inner` at
``rate_hz``; the attitude loop runs inside the inner loop on every
``rate_hz / attitude_hz``-th call.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from standoff_mj.control import inner_kernel as ik
from standoff_mj.control.attitude import AttitudeController
from standoff_mj.control.gains import AttitudeGains, RateGains
from standoff_mj.control.mixer import Mixer
from standoff_mj.control.rate import RateController
from standoff_mj.control.setpoints import AttitudeSetpoint, RateSetpoint
from standoff_mj.control.thrust_efficiency import ThrustEfficiency, ThrustEfficiencyParams
from standoff_mj.control.velocity import VelocityController, VelocityGains
from standoff_mj.frames import Quat, Vec3, quat_from_yaw
from standoff_mj.params import key
from standoff_mj.signals import VehicleConstants, VehicleState, VelocitySetpoint
from standoff_mj.validate import steps_per_period

if TYPE_CHECKING:
    from standoff_mj.world.physics import Simulation


@dataclass(frozen=True, slots=True)
class ControlParams:
    """Gains and loop rates [Hz] of the cascade (rates must divide the physics rate)."""

    velocity: VelocityGains = field(default_factory=VelocityGains)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)
    rate: RateGains = field(default_factory=RateGains)
    velocity_hz: float = field(
        default=50.0,
        metadata=key("Hz", "velocity loop rate (period a whole number of physics steps)"),
    )
    attitude_hz: float = field(default=250.0, metadata=key("Hz", "attitude loop rate"))
    rate_hz: float = field(default=250.0, metadata=key("Hz", "rate loop and mixer rate"))
    thrust_efficiency: ThrustEfficiencyParams = field(default_factory=ThrustEfficiencyParams)


class Cascade:
    """Velocity, attitude and rate loops plus the mixer for one vehicle.

    Inputs: vehicle constants and inertia [kg m^2] and the allocation matrix (all
    read from the model by :class:`standoff_mj.world.physics.Simulation`), the rotor
    thrust limit [N] and the physics step [s].
    """

    def __init__(
        self,
        params: ControlParams,
        vehicle: VehicleConstants,
        inertia_b: Vec3,
        allocation: np.ndarray,
        rotor_thrust_max: float,
        physics_dt: float,
    ) -> None:
        self._params = params
        self.velocity_steps = steps_per_period(
            "control.velocity_hz", params.velocity_hz, physics_dt
        )
        self.attitude_steps = steps_per_period(
            "control.attitude_hz", params.attitude_hz, physics_dt
        )
        self.rate_steps = steps_per_period("control.rate_hz", params.rate_hz, physics_dt)
        if self.attitude_steps % self.rate_steps or self.velocity_steps % self.attitude_steps:
            raise ValueError(
                "control: velocity_hz <= attitude_hz <= rate_hz must nest (each period a whole "
                f"multiple of the next): got {params.velocity_hz}, {params.attitude_hz}, "
                f"{params.rate_hz} Hz"
            )
        self.velocity = VelocityController(
            params.velocity, vehicle, self.velocity_steps * physics_dt
        )
        self._att_every = self.attitude_steps // self.rate_steps
        rate_dt = self.rate_steps * physics_dt
        freeze = params.rate.freeze_on_saturation
        # One state vector for the rate loop, the mixer and the compiled inner tick (the
        # inner_kernel module's st), so every path sees the same integrators and flags.
        self._st = np.zeros(ik.S_SIZE)
        self.attitude = AttitudeController(params.attitude)
        self.rate = RateController(params.rate, inertia_b, rate_dt, state=self._st)
        self.mixer = Mixer(allocation, rotor_thrust_max, state=self._st)
        if freeze:
            self.rate.mixer = self.mixer
        self._prm = ik.make_params(
            params.attitude, params.rate, self.rate.inertia_b, rate_dt, self.mixer.inverse,
            self.mixer.thrust_max, self._att_every, freeze,
        )  # fmt: skip
        kernel = ik.compiled()
        self._tick = kernel.inner_tick
        self._tick_views = kernel.inner_tick_views
        self._hover = vehicle.mass * vehicle.gravity
        te = params.thrust_efficiency
        # Below 20 % of hover the vehicle is on the ground or idling: no information.
        self.thrust_efficiency = (ThrustEfficiency(te, vehicle.mass, params.velocity_hz,
                                                   0.2 * self._hover)
                                  if te.enabled else None)  # fmt: skip
        self.reset()

    @classmethod
    def for_simulation(cls, params: ControlParams, sim: Simulation) -> Cascade:
        """The cascade for the vehicle of ``sim`` (mass, inertia, allocation, limits, step)."""
        return cls(
            params,
            sim.vehicle_constants(),
            sim.inertia_b,
            sim.allocation,
            sim.rotor_thrust_max,
            sim.dt,
        )

    log_columns = {"rotor_cmd": (4,)}

    # Fixed at construction (the compiled inner tick reads them from its parameter vector):
    # other gains or rates make a new cascade.
    params = property(lambda self: self._params, doc="The gains and rates (read-only).")

    @property
    def kernel_state(self) -> np.ndarray:
        """The inner loops' state vector (:mod:`~standoff_mj.control.inner_kernel`'s ST
        layout), shared by the rate loop, the mixer and the compiled tick; live: read it,
        do not write it."""
        return self._st

    @property
    def velocity_rate_hz(self) -> float:
        """Velocity loop rate [Hz] (``control.velocity_hz``)."""
        return self.params.velocity_hz

    @property
    def inner_rate_hz(self) -> float:
        """Inner loop (rate loop and mixer; attitude every k-th call) rate [Hz]."""
        return self.params.rate_hz

    def log_row(self, t: float) -> tuple[float, float, float, float]:
        """Latest rotor thrust commands [N] for the log."""
        return self.rotor_thrusts

    def reset(self, yaw: float = 0.0) -> None:
        """Reset every loop; setpoints start at level hover facing ``yaw`` [rad]."""
        self.velocity.reset()
        self.attitude.reset()
        self.rate.reset()
        self.mixer.reset()
        self.attitude_sp = AttitudeSetpoint(quat_from_yaw(yaw), self._hover)
        self._st[ik.S_K] = 0.0
        self.rate_sp = RateSetpoint((0.0, 0.0, 0.0), self._hover)
        self._st[ik.S_F : ik.S_F + 4] = self._hover / 4
        if self.thrust_efficiency is not None:
            self.thrust_efficiency.reset()

    @property
    def attitude_sp(self) -> AttitudeSetpoint:
        """The velocity loop's latest output (the attitude loop's input)."""
        return self._attitude_sp

    @attitude_sp.setter
    def attitude_sp(self, sp: AttitudeSetpoint) -> None:
        self._attitude_sp = sp
        st = self._st
        q = sp.quat_wb
        st[ik.S_QSP], st[ik.S_QSP + 1], st[ik.S_QSP + 2], st[ik.S_QSP + 3] = q
        st[ik.S_YAWFF] = sp.yaw_rate_ff
        st[ik.S_THRUST] = sp.thrust

    @property
    def rate_sp(self) -> RateSetpoint:
        """The attitude loop's latest output (the rate loop's input)."""
        st = self._st
        return RateSetpoint(tuple(st[ik.S_WSP : ik.S_WSP + 3].tolist()), float(st[ik.S_TSP]))

    @rate_sp.setter
    def rate_sp(self, sp: RateSetpoint) -> None:
        st = self._st
        st[ik.S_WSP], st[ik.S_WSP + 1], st[ik.S_WSP + 2] = sp.rate_b
        st[ik.S_TSP] = sp.thrust

    @property
    def rotor_thrusts(self) -> tuple[float, float, float, float]:
        """The latest rotor thrust commands [N], in rotor order."""
        return tuple(self._st[ik.S_F : ik.S_F + 4].tolist())

    def set_wind_estimate(self, wind_w: Vec3) -> None:
        """Wind estimate [m/s, world ENU] for the velocity loop's airspeed drag feed-forward
        (used with ``control.velocity.drag_airspeed``)."""
        self.velocity.set_wind_estimate(wind_w)

    def set_specific_force(self, f_b: Vec3) -> None:
        """The accelerometer's specific force [m/s^2, body FLU] of this velocity step, for
        the thrust-efficiency estimate (``control.thrust_efficiency``; ignored when off):
        the collective commanded now produced it."""
        if self.thrust_efficiency is not None:
            self.thrust_efficiency.update(f_b[2], float(self._st[ik.S_F : ik.S_F + 4].sum()))

    def update_velocity(self, state: VehicleState, sp: VelocitySetpoint) -> AttitudeSetpoint:
        """Velocity loop (at ``velocity_hz``); with ``control.thrust_efficiency`` on, its
        collective divided by the estimated efficiency (what the rotors deliver is what the
        loop asked for)."""
        sp = self.velocity.update(state, sp)
        if self.thrust_efficiency is not None:
            sp = replace(sp, thrust=sp.thrust / self.thrust_efficiency.eta)
        self.attitude_sp = sp
        return sp

    def update_attitude(self, quat_wb: Quat) -> RateSetpoint:
        """Attitude loop (at ``attitude_hz``)."""
        sp = self.attitude.update(quat_wb, self._attitude_sp)
        self.rate_sp = sp
        return sp

    def update_rate(self, rate_b: Vec3) -> tuple[float, float, float, float]:
        """Rate loop and mixer (at ``rate_hz``): rotor thrusts [N]."""
        f = self.mixer.update(self.rate.update(rate_b, self.rate_sp))
        self._st[ik.S_F : ik.S_F + 4] = f
        return f

    def update_inner(self, quat_wb: Quat, rate_b: Vec3) -> tuple[float, float, float, float]:
        """Attitude loop (on every ``attitude_steps / rate_steps``-th call), rate loop and
        mixer in one compiled call (:func:`standoff_mj.control.inner_kernel.inner_tick`):
        the same maths as :meth:`update_attitude` then :meth:`update_rate`, to the bit."""
        w, x, y, z = quat_wb
        p, q, r = rate_b
        st = self._st
        self._tick(w, x, y, z, p, q, r, self._prm, st)
        return tuple(st[ik.S_F : ik.S_F + 4].tolist())

    def bind_inner(
        self, quat_wb: np.ndarray, rate_b: np.ndarray, thrust_out: np.ndarray, kt: float = 0.0
    ) -> ik.BoundTick | None:
        """:meth:`update_inner` bound to live arrays: ``quat_wb`` (4,) wxyz and ``rate_b`` (3,)
        [rad/s, FLU] read, ``thrust_out`` (4,) written (a view of MuJoCo's ``ctrl``: thrusts
        [N], or for ``kt`` > 0 [N/(rad/s)^2] rotor speeds sqrt(T / kt) [rad/s]) at each call
        of the returned function, with no Python objects in between (~0.6-1.2 us a tick:
        the loop's fast path). ``None`` in a subclass that
        overrides :meth:`update_inner` (the binding would bypass it)."""
        if type(self).update_inner is not Cascade.update_inner:
            return None
        return ik.BoundTick(self._tick_views, quat_wb, rate_b, self._prm, self._st,
                            thrust_out, float(kt))  # fmt: skip
