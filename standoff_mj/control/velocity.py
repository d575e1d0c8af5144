"""Velocity loop: ground-velocity setpoint -> attitude setpoint and collective thrust.

PI on the world-frame velocity error with acceleration feed-forward, drag
compensation, conditional-integration anti-windup, vertical priority and a
tilt limit (in the spirit of PX4's ``mc_pos_control`` velocity controller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from standoff_mj.control.setpoints import AttitudeSetpoint
from standoff_mj.frames import Vec3, body_z_axis, mat_to_quat
from standoff_mj.signals import VehicleConstants, VehicleState, VelocitySetpoint
from standoff_mj.validate import in_range, non_negative, positive


@dataclass(frozen=True, slots=True)
class VelocityGains:
    """Velocity-loop gains and limits.

    kp_xy, kp_z: proportional gains [1/s] (m/s^2 per m/s of error).
    ki_xy, ki_z: integral gains [1/s^2].
    integrator_limit: bound on each integrator component [m/s^2].
    tilt_max: maximum angle between body +z and world +z [rad].
    thrust_min_fraction: minimum collective thrust as a fraction of the maximum [-],
        keeps the rotors spinning and attitude controllable while descending.
    descent_rate_max: limit on the commanded descent rate [m/s] (PX4's MPC_Z_VEL_MAX_DN),
        in 2-D and 3-D; inf: none (default, as before).
    drag_airspeed: drag feed-forward on airspeed (velocity minus the wind estimate given to
        :meth:`VelocityController.set_wind_estimate`; default) or, ``False``, on ground
        velocity (the default until issue 13).
    wind_estimate: where the rollout's wind estimate comes from: ``"observer"`` (default:
        each vehicle's accelerometer drag, :class:`standoff_mj.estimation.wind.WindObserver`)
        or ``"truth"`` (the wind at the vehicle, an ideal estimate).
    wind_time_constant: the observer's low-pass time constant [s].
    """

    kp_xy: float = 1.6
    ki_xy: float = 0.4
    kp_z: float = 3.0
    ki_z: float = 1.0
    integrator_limit: float = 4.0
    tilt_max: float = math.radians(45.0)
    thrust_min_fraction: float = 0.08
    descent_rate_max: float = math.inf
    drag_airspeed: bool = True
    wind_estimate: str = "observer"
    wind_time_constant: float = 0.5

    def __post_init__(self) -> None:
        for name in ("kp_xy", "kp_z", "integrator_limit"):
            positive("VelocityGains", name, getattr(self, name))
        for name in ("ki_xy", "ki_z"):
            non_negative("VelocityGains", name, getattr(self, name))
        in_range("VelocityGains", "tilt_max", self.tilt_max, 0.0, math.radians(80.0))
        in_range("VelocityGains", "thrust_min_fraction", self.thrust_min_fraction, 0.0, 0.5)
        if self.wind_estimate not in ("truth", "observer"):
            raise ValueError(
                "VelocityGains.wind_estimate must be 'truth' or 'observer', "
                f"got {self.wind_estimate!r}"
            )
        positive("VelocityGains", "wind_time_constant", self.wind_time_constant)
        if not self.descent_rate_max > 0:  # inf allowed: no limit
            raise ValueError(
                f"VelocityGains.descent_rate_max must be > 0, got {self.descent_rate_max!r}"
            )


def thrust_vector_to_attitude(f_w: Vec3, yaw: float) -> tuple[float, float, float, float]:
    """Attitude whose body +z is along ``f_w`` and whose heading is ``yaw`` [rad].

    Returns a wxyz quaternion. ``f_w`` must have a positive z component (the
    velocity loop guarantees it through the minimum thrust).
    """
    fn = math.sqrt(f_w[0] * f_w[0] + f_w[1] * f_w[1] + f_w[2] * f_w[2])
    b3x, b3y, b3z = f_w[0] / fn, f_w[1] / fn, f_w[2] / fn
    cy, sy = math.cos(yaw), math.sin(yaw)
    # As PX4's bodyzToAttitude: b1 = y_c x b3 with y_c = (-sin yaw, cos yaw, 0) keeps b1 in
    # the vertical plane of the heading, so the ZYX yaw of the result is exactly ``yaw``.
    b1x, b1y, b1z = cy * b3z, sy * b3z, -sy * b3y - cy * b3x
    n1 = math.sqrt(b1x * b1x + b1y * b1y + b1z * b1z)
    b1x, b1y, b1z = b1x / n1, b1y / n1, b1z / n1
    b2x, b2y, b2z = b3y * b1z - b3z * b1y, b3z * b1x - b3x * b1z, b3x * b1y - b3y * b1x
    return mat_to_quat((b1x, b2x, b3x, b1y, b2y, b3y, b1z, b2z, b3z))


class VelocityController:
    """PI velocity loop with feed-forward, anti-windup, vertical priority and tilt limit.

    ``update(state, setpoint) -> AttitudeSetpoint`` runs once per period ``dt`` [s].
    """

    def __init__(self, gains: VelocityGains, vehicle: VehicleConstants, dt: float) -> None:
        positive("VelocityController", "dt", dt)
        self.gains = gains
        self.vehicle = vehicle
        self.dt = dt
        self._tan_tilt = math.tan(gains.tilt_max)
        self._t_min = gains.thrust_min_fraction * vehicle.thrust_max
        self._c_rotor = vehicle.rotor_drag / vehicle.mass  # [1/s]
        self.reset()

    def reset(self) -> None:
        """Zero the integrators."""
        self.integral = [0.0, 0.0, 0.0]  # [m/s^2], world ENU
        self.saturated = False
        self.wind_estimate_w = (0.0, 0.0, 0.0)

    def set_wind_estimate(self, wind_w: Vec3) -> None:
        """Wind estimate [m/s, world ENU] for the airspeed drag feed-forward."""
        self.wind_estimate_w = (float(wind_w[0]), float(wind_w[1]), float(wind_w[2]))

    def update(self, state: VehicleState, sp: VelocitySetpoint) -> AttitudeSetpoint:
        """One velocity-loop step: returns the attitude and collective-thrust setpoint."""
        g = self.gains
        veh = self.vehicle
        m = veh.mass
        vx, vy, vz = state.velocity_w
        ex = sp.velocity_w[0] - vx
        ey = sp.velocity_w[1] - vy
        vz_sp = sp.velocity_w[2]
        if vz_sp < -g.descent_rate_max:
            vz_sp = -g.descent_rate_max
        ez = vz_sp - vz
        ix, iy, iz = self.integral
        # Drag on the measured velocity (still-air estimate; wind is left to the integrator),
        # or with drag_airspeed on the airspeed from the wind estimate.
        k = veh.drag_coefficient / m
        if g.drag_airspeed:
            wx, wy, wz = self.wind_estimate_w
            vx, vy, vz = vx - wx, vy - wy, vz - wz
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        ff = sp.accel_ff_w
        ax = ff[0] + g.kp_xy * ex + ix + k * speed * vx
        ay = ff[1] + g.kp_xy * ey + iy + k * speed * vy
        az = ff[2] + g.kp_z * ez + iz + k * speed * vz
        if self._c_rotor:
            # The rotors' linear drag (rotor-speed model), at hover speed: without it the
            # integrator chases a drag that turns with the orbit and lags it (1.3 % R).
            c = self._c_rotor
            ax, ay, az = ax + c * vx, ay + c * vy, az + c * vz
        fx, fy, fz = m * ax, m * ay, m * (az + veh.gravity)

        # Vertical priority: the vertical force is served first, the horizontal gets the rest.
        t_max = veh.thrust_max
        sat_z = 0
        if fz > t_max:
            fz, sat_z = t_max, 1
        elif fz < self._t_min:
            fz, sat_z = self._t_min, -1
        fxy_max = min(fz * self._tan_tilt, math.sqrt(max(t_max * t_max - fz * fz, 0.0)))
        fxy = math.sqrt(fx * fx + fy * fy)
        sat_xy = fxy > fxy_max
        if sat_xy:
            s = fxy_max / fxy
            fx, fy = fx * s, fy * s
        self.saturated = sat_xy or sat_z != 0

        # Conditional integration: freeze an integrator while its output is saturated
        # in the direction the error pushes (prevents wind-up during large steps).
        dt = self.dt
        lim = g.integrator_limit
        if not sat_xy:
            ix = min(lim, max(-lim, ix + g.ki_xy * ex * dt))
            iy = min(lim, max(-lim, iy + g.ki_xy * ey * dt))
        if not (sat_z > 0 and ez > 0) and not (sat_z < 0 and ez < 0):
            iz = min(lim, max(-lim, iz + g.ki_z * ez * dt))
        self.integral = [ix, iy, iz]

        f_w = (fx, fy, fz)
        q_sp = thrust_vector_to_attitude(f_w, sp.yaw)
        # Thrust projected on the current body z: do not over-thrust while the tilt lags.
        bz = body_z_axis(state.quat_wb)
        thrust = max(self._t_min, fx * bz[0] + fy * bz[1] + fz * bz[2])
        return AttitudeSetpoint(q_sp, min(thrust, t_max), sp.yaw_rate_ff)
