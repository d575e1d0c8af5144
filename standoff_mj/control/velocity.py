"""Velocity loop: ground-velocity setpoint -> attitude setpoint and collective thrust.

PI on the world-frame velocity error with acceleration feed-forward, drag
compensation, conditional-integration anti-windup, vertical priority and a
tilt limit (in the spirit of PX4's ``mc_pos_control`` velocity controller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from standoff_mj.control.setpoints import AttitudeSetpoint
from standoff_mj.frames import Vec3, body_z_axis, mat_to_quat
from standoff_mj.jit import kernel_set
from standoff_mj.kernel_layout import Fields, Layout
from standoff_mj.params import key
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
        velocity (the default until issue 13). Where that estimate comes from is the
        scenario's ``[wind_observer]`` (:mod:`standoff_mj.estimation.wind_observer_params`).
    """

    kp_xy: float = field(default=1.6, metadata=key("1/s", "horizontal velocity P gain"))
    ki_xy: float = field(default=0.4, metadata=key("1/s^2", "horizontal velocity I gain"))
    kp_z: float = field(default=3.0, metadata=key("1/s", "vertical velocity P gain"))
    ki_z: float = field(default=1.0, metadata=key("1/s^2", "vertical velocity I gain"))
    integrator_limit: float = field(default=4.0, metadata=key("m/s^2", "velocity integrator bound"))
    tilt_max: float = field(default=math.radians(45.0), metadata=key("rad", "tilt limit"))
    thrust_min_fraction: float = field(
        default=0.08, metadata=key("-", "minimum collective thrust, fraction of max")
    )
    descent_rate_max: float = field(
        default=math.inf, metadata=key("m/s", "commanded descent-rate limit (inf: none)")
    )
    drag_airspeed: bool = field(
        default=True, metadata=key("", "drag feed-forward on airspeed (wind estimate)")
    )

    def __post_init__(self) -> None:
        for name in ("kp_xy", "kp_z", "integrator_limit"):
            positive("VelocityGains", name, getattr(self, name))
        for name in ("ki_xy", "ki_z"):
            non_negative("VelocityGains", name, getattr(self, name))
        in_range("VelocityGains", "tilt_max", self.tilt_max, 0.0, math.radians(80.0))
        in_range("VelocityGains", "thrust_min_fraction", self.thrust_min_fraction, 0.0, 0.5)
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


# Parameters (``prm``) and state (``st``) of :func:`velocity_command`, laid out from the
# gains' fields (standoff_mj.kernel_layout) and the vehicle's constants.
PRM = Layout(
    "velocity-loop parameters",
    Fields(
        "gains",
        VelocityGains,
        derived={"tilt_max": "tan_tilt_max", "thrust_min_fraction": "thrust_min"},
    ),
    "drag_per_mass",  # [1/m] drag coefficient / mass
    "rotor_drag_per_mass",  # [1/s] the rotors' linear drag / mass
    "mass",  # [kg]
    "gravity",  # [m/s^2]
    "thrust_max",  # [N]
    "dt",  # [s] the loop period
)
(
    P_KP_XY, P_KI_XY, P_KP_Z, P_KI_Z, P_LIM, P_DESCENT, P_DRAG_AIR, P_K, P_C, P_M, P_G,
    P_TMAX, P_TMIN, P_TAN, P_DT,
) = PRM.offsets(
    "kp_xy", "ki_xy", "kp_z", "ki_z", "integrator_limit", "descent_rate_max", "drag_airspeed",
    "drag_per_mass", "rotor_drag_per_mass", "mass", "gravity", "thrust_max", "thrust_min",
    "tan_tilt_max", "dt",
)  # fmt: skip
P_SIZE = PRM.size
ST = Layout("velocity-loop state", ("integral_w", 3), ("wind_w", 3))  # [m/s^2], [m/s] world
S_I, S_WIND = ST.offsets("integral_w", "wind_w")
S_SIZE = ST.size


def velocity_command(
    vx: float, vy: float, vz: float, qw: float, qx: float, qy: float, qz: float,
    sx: float, sy: float, sz: float, ffx: float, ffy: float, ffz: float, yaw: float,
    prm: np.ndarray, st: np.ndarray,
) -> tuple[float, float, float, float, float, bool]:  # fmt: skip
    """One velocity-loop step (a kernel): velocity (vx, vy, vz) [m/s, world ENU] and attitude
    (qw, qx, qy, qz) (wxyz) of the vehicle, setpoint velocity (sx, sy, sz) [m/s, world],
    acceleration feed-forward (ffx, ffy, ffz) [m/s^2] and yaw [rad]; ``prm``: the ``P_*``
    gains and vehicle constants, ``st``: the integrators ``S_I`` (3) [m/s^2, world] and the
    wind estimate ``S_WIND`` (3) [m/s, world] (updated). Returns the attitude setpoint
    (wxyz), the collective thrust [N] and whether the output saturated."""
    ex = sx - vx
    ey = sy - vy
    vz_sp = sz
    if vz_sp < -prm[P_DESCENT]:
        vz_sp = -prm[P_DESCENT]
    ez = vz_sp - vz
    ix, iy, iz = st[S_I], st[S_I + 1], st[S_I + 2]
    # Drag on the measured velocity (still-air estimate; wind is left to the integrator),
    # or with drag_airspeed on the airspeed from the wind estimate.
    k = prm[P_K]
    if prm[P_DRAG_AIR] != 0.0:
        vx, vy, vz = vx - st[S_WIND], vy - st[S_WIND + 1], vz - st[S_WIND + 2]
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    kp_xy = prm[P_KP_XY]
    ax = ffx + kp_xy * ex + ix + k * speed * vx
    ay = ffy + kp_xy * ey + iy + k * speed * vy
    az = ffz + prm[P_KP_Z] * ez + iz + k * speed * vz
    c = prm[P_C]
    if c:
        # The rotors' linear drag (rotor-speed model), at hover speed: without it the
        # integrator chases a drag that turns with the orbit and lags it (1.3 % R).
        ax, ay, az = ax + c * vx, ay + c * vy, az + c * vz
    m = prm[P_M]
    fx, fy, fz = m * ax, m * ay, m * (az + prm[P_G])

    # Vertical priority: the vertical force is served first, the horizontal gets the rest.
    t_max = prm[P_TMAX]
    t_min = prm[P_TMIN]
    sat_z = 0
    if fz > t_max:
        fz, sat_z = t_max, 1
    elif fz < t_min:
        fz, sat_z = t_min, -1
    # min()/max() written out with their semantics (the first argument kept on ties).
    room = t_max * t_max - fz * fz
    room = 0.0 if 0.0 > room else room
    a, b = fz * prm[P_TAN], math.sqrt(room)
    fxy_max = b if b < a else a
    fxy = math.sqrt(fx * fx + fy * fy)
    sat_xy = fxy > fxy_max
    if sat_xy:
        s = fxy_max / fxy
        fx, fy = fx * s, fy * s

    # Conditional integration: freeze an integrator while its output is saturated
    # in the direction the error pushes (prevents wind-up during large steps).
    dt = prm[P_DT]
    lim = prm[P_LIM]
    # Horizontally the direction is the force's: an error against the limited force
    # unwinds the integrator (frozen always, an integrator wound up on the way to the
    # tilt limit held the vehicle there, faster than commanded).
    if not sat_xy or ex * fx + ey * fy < 0.0:
        ix = _clamp(ix + prm[P_KI_XY] * ex * dt, lim)
        iy = _clamp(iy + prm[P_KI_XY] * ey * dt, lim)
    if not (sat_z > 0 and ez > 0) and not (sat_z < 0 and ez < 0):
        iz = _clamp(iz + prm[P_KI_Z] * ez * dt, lim)
    st[S_I], st[S_I + 1], st[S_I + 2] = ix, iy, iz

    q0, q1, q2, q3 = thrust_vector_to_attitude((fx, fy, fz), yaw)
    # Thrust projected on the current body z: do not over-thrust while the tilt lags.
    bz0, bz1, bz2 = body_z_axis((qw, qx, qy, qz))
    thrust = fx * bz0 + fy * bz1 + fz * bz2
    thrust = thrust if thrust > t_min else t_min
    thrust = t_max if t_max < thrust else thrust
    return q0, q1, q2, q3, thrust, sat_xy or sat_z != 0


def _clamp(v: float, lim: float) -> float:
    """``min(lim, max(-lim, v))`` with the builtins' semantics."""
    v = v if v > -lim else -lim
    return v if v < lim else lim


class VelocityController:
    """PI velocity loop with feed-forward, anti-windup, vertical priority and tilt limit.

    ``update(state, setpoint) -> AttitudeSetpoint`` runs once per period ``dt`` [s]; the
    maths is :func:`velocity_command`, compiled (:func:`compiled`).
    """

    def __init__(self, gains: VelocityGains, vehicle: VehicleConstants, dt: float) -> None:
        positive("VelocityController", "dt", dt)
        self._gains, self._vehicle, self._dt = gains, vehicle, dt
        p = PRM.pack(
            gains=gains,
            tan_tilt_max=math.tan(gains.tilt_max),
            thrust_min=gains.thrust_min_fraction * vehicle.thrust_max,
            drag_per_mass=vehicle.drag_coefficient / vehicle.mass,
            rotor_drag_per_mass=vehicle.rotor_drag / vehicle.mass,
            mass=vehicle.mass,
            gravity=vehicle.gravity,
            thrust_max=vehicle.thrust_max,
            dt=dt,
        )
        self._prm = p
        self._st = ST.zeros()
        self._command = compiled().velocity_command
        self.reset()

    # Fixed at construction (the compiled step reads them from its parameter vector): a
    # controller with other gains is a new controller.
    gains = property(lambda self: self._gains, doc="The gains (read-only).")
    vehicle = property(lambda self: self._vehicle, doc="The vehicle constants (read-only).")
    dt = property(lambda self: self._dt, doc="The loop period [s] (read-only).")

    @property
    def kernel_params(self) -> np.ndarray:
        """The compiled step's parameter vector (:data:`PRM` layout), live: read it, do not
        write it."""
        return self._prm

    def reset(self) -> None:
        """Zero the integrators."""
        self._st[:] = 0.0
        self.saturated = False

    @property
    def integral(self) -> list[float]:
        """Integrators [m/s^2], world ENU (a copy)."""
        return self._st[S_I : S_I + 3].tolist()

    @integral.setter
    def integral(self, value) -> None:
        self._st[S_I : S_I + 3] = value

    @property
    def wind_estimate_w(self) -> Vec3:
        """The wind estimate [m/s, world ENU] the airspeed drag feed-forward uses."""
        return tuple(self._st[S_WIND : S_WIND + 3].tolist())

    def set_wind_estimate(self, wind_w: Vec3) -> None:
        """Wind estimate [m/s, world ENU] for the airspeed drag feed-forward."""
        st = self._st
        st[S_WIND], st[S_WIND + 1], st[S_WIND + 2] = wind_w[0], wind_w[1], wind_w[2]

    def update(self, state: VehicleState, sp: VelocitySetpoint) -> AttitudeSetpoint:
        """One velocity-loop step: returns the attitude and collective-thrust setpoint."""
        vx, vy, vz = state.velocity_w
        qw, qx, qy, qz = state.quat_wb
        sx, sy, sz = sp.velocity_w
        fx, fy, fz = sp.accel_ff_w
        q0, q1, q2, q3, thrust, sat = self._command(
            vx, vy, vz, qw, qx, qy, qz, sx, sy, sz, fx, fy, fz, sp.yaw, self._prm, self._st
        )
        self.saturated = sat
        return AttitudeSetpoint((q0, q1, q2, q3), thrust, sp.yaw_rate_ff)


@kernel_set
def compiled(numba) -> dict:
    """:func:`velocity_command` compiled by numba with its callees (``frames``'
    :func:`~standoff_mj.frames.mat_to_quat` and :func:`~standoff_mj.frames.body_z_axis`),
    once per process (:mod:`standoff_mj.jit`)."""
    f, v, b = numba.float64, numba.float64[:], numba.boolean
    t3, t4 = numba.types.UniTuple(f, 3), numba.types.UniTuple(f, 4)
    t9 = numba.types.UniTuple(f, 9)
    return {
        mat_to_quat: t4(t9),
        body_z_axis: t3(t4),
        thrust_vector_to_attitude: t4(t3, f),
        _clamp: f(f, f),
        velocity_command: numba.types.Tuple((f, f, f, f, f, b))(*(f,) * 14, v, v),
    }
