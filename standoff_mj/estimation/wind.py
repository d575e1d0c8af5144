"""Horizontal wind from the accelerometer's drag: a multirotor drag observer in the style of
PX4 EKF2's drag fusion (``EKF2_BCOEF_*``, ``EKF2_MCOEF``).

Thrust acts along body z, so the accelerometer's body x and y specific force is (almost)
only the airframe's drag. With the drag model of the MJCF (:class:`VehicleConstants`:
the body's quadratic coefficient k; the rotors' linear drag c, sum_i kd omega_i at the
rotor speeds of each update when they are given, as a PX4 vehicle's ESC RPM telemetry
gives them, else at hover speed)

    f_xy = -(k |a| + c) a_xy / m        (a = R^T (v - w): airspeed, body FLU)

the in-plane airspeed a_xy follows from (f_x, f_y), and the wind from it and the vehicle's
velocity: w = v - R a (world ENU). Each update solves that, then low-passes the result
(first order, time constant ``time_constant_s``; docs/rotors-and-air.md justifies the
default from the sensor figures).

The vertical wind is not observable this way (the body z force is thrust, not drag): as
PX4, the observer assumes it zero. Its estimate's z is 0, and a vertical wind that is not
zero biases the horizontal estimate through |a| (the body z airspeed is computed with
w_z = 0); tests/test_wind_observer.py checks both against the analytic value.

Inputs (per update): the vehicle state it flies on (velocity world ENU [m/s], attitude
wxyz body FLU -> world ENU), the accelerometer's specific force [m/s^2, body FLU]
(the rollout reads the navigator's bias-corrected one, a noisy IMU's, or MuJoCo's
``imu_accel``) and, for a rotor-speed model, the rotors' linear drag sum_i kd omega_i
[N/(m/s)] at their current speeds (the rollout reads the speeds from MuJoCo's rotor
activations). Output: the wind estimate [m/s, world ENU].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from standoff_mj.frames import Vec3, quat_to_mat
from standoff_mj.jit import kernel_set
from standoff_mj.signals import VehicleConstants, VehicleState
from standoff_mj.validate import positive

__all__ = ["WindObserverParams", "WindObserver", "airspeed_from_drag", "drag_specific_force"]


@dataclass(frozen=True, slots=True)
class WindObserverParams:
    """Wind observer settings.

    time_constant_s: first-order low-pass on the wind solved per update [s] > 0.
    rate_hz: update rate [Hz] > 0 (the rollout uses the velocity loop's).
    """

    time_constant_s: float = 0.5
    rate_hz: float = 50.0

    def __post_init__(self) -> None:
        positive("WindObserverParams", "time_constant_s", self.time_constant_s)
        positive("WindObserverParams", "rate_hz", self.rate_hz)


def drag_specific_force(a_b: Vec3, k_m: float, c_m: float) -> tuple[float, float]:
    """The model's body x, y specific force [m/s^2] at the airspeed ``a_b`` [m/s, body FLU]:
    ``-(k_m |a| + c_m) a_xy`` with k_m = k / m [1/m], c_m = c / m [1/s]."""
    s = math.sqrt(a_b[0] * a_b[0] + a_b[1] * a_b[1] + a_b[2] * a_b[2])
    g = k_m * s + c_m
    return (-g * a_b[0], -g * a_b[1])


def airspeed_from_drag(
    f_x: float, f_y: float, a_z: float, k_m: float, c_m: float
) -> tuple[float, float]:
    """In-plane airspeed (a_x, a_y) [m/s, body FLU] whose drag gives the specific force
    (f_x, f_y) [m/s^2, body FLU] with the body z airspeed ``a_z`` [m/s]: the inverse of
    :func:`drag_specific_force` (k_m = k / m [1/m], c_m = c / m [1/s], not both 0).

    The speed s = |a_xy| solves g(s) = k_m s sqrt(s^2 + a_z^2) + c_m s = |f_xy|; g is
    increasing and convex for s >= 0, and the root with a_z = 0 bounds it from above, so
    Newton from there converges monotonically.
    """
    return airspeed_given_norm(f_x, f_y, math.hypot(f_x, f_y), a_z, k_m, c_m)


def airspeed_given_norm(
    f_x: float, f_y: float, F: float, a_z: float, k_m: float, c_m: float
) -> tuple[float, float]:
    """:func:`airspeed_from_drag` with |f_xy| = ``F`` [m/s^2] given (a kernel: Python's
    ``math.hypot`` and numba's differ in the last bit of ~0.6 % of inputs, so the hypot
    stays in Python, outside the compiled loop)."""
    if F == 0.0:
        return (0.0, 0.0)
    if k_m == 0.0:
        s = F / c_m
    else:
        s = (-c_m + math.sqrt(c_m * c_m + 4.0 * k_m * F)) / (2.0 * k_m)
        az2 = a_z * a_z
        if az2 > 0.0:
            for _ in range(50):
                r = math.sqrt(s * s + az2)
                step = (k_m * s * r + c_m * s - F) / (k_m * (r + s * s / r) + c_m)
                s -= step
                if step < 1e-12 * (1.0 + s):
                    break
    return (-s * f_x / F, -s * f_y / F)


def solve_wind(
    qw: float, qx: float, qy: float, qz: float, vx: float, vy: float, vz: float, ux: float,
    uy: float, fx: float, fy: float, F: float, k_m: float, c_m: float,
) -> tuple[float, float]:  # fmt: skip
    """:meth:`WindObserver.solve`'s fixed point (a kernel): the horizontal wind (w_x, w_y)
    [m/s, world ENU] from the attitude (qw, qx, qy, qz) (wxyz, body FLU -> world ENU), the
    velocity (vx, vy, vz) [m/s, world], the start (ux, uy) of v_h - w_h [m/s], the specific
    force's body x, y (fx, fy) and their norm ``F`` [m/s^2], k_m [1/m] and c_m [1/s]."""
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = quat_to_mat((qw, qx, qy, qz))
    for _ in range(30):
        a_z = r2 * ux + r5 * uy + r8 * vz
        a_x, a_y = airspeed_given_norm(fx, fy, F, a_z, k_m, c_m)
        bx, by = a_x - r6 * vz, a_y - r7 * vz
        ux_new = (r4 * bx - r3 * by) / r8
        uy_new = (r0 * by - r1 * bx) / r8
        # 1e-6 m/s: four orders below the accelerometer's resolution of the wind
        # (~0.01-0.1 m/s, tests/test_wind_observer.py).
        done = abs(ux_new - ux) + abs(uy_new - uy) < 1e-6
        ux, uy = ux_new, uy_new
        if done:
            break
    return (vx - ux, vy - uy)


@kernel_set
def compiled(numba) -> dict:
    """:func:`airspeed_given_norm` and :func:`solve_wind` (with ``frames``'
    :func:`~standoff_mj.frames.quat_to_mat`) compiled by numba, once per process, at a
    :class:`WindObserver`'s construction (:mod:`standoff_mj.jit`)."""
    f = numba.float64
    t2 = numba.types.UniTuple(f, 2)
    t4, t9 = numba.types.UniTuple(f, 4), numba.types.UniTuple(f, 9)
    return {
        quat_to_mat: t9(t4),
        airspeed_given_norm: t2(f, f, f, f, f, f),
        solve_wind: t2(*(f,) * 14),
    }


class WindObserver:
    """Horizontal wind from the accelerometer's drag (module docstring).

    params: :class:`WindObserverParams`. vehicle: the drag model (``mass`` [kg],
    ``drag_coefficient`` k [N/(m/s)^2], ``rotor_drag`` c [N/(m/s)]; at least one of k, c
    > 0). ``update(state, f_b, rotor_drag)`` once per 1/rate_hz returns the estimate [m/s,
    world ENU] (z = 0); ``rotor_drag`` [N/(m/s)]: the rotors' linear drag at their current
    speeds (``None``: ``vehicle.rotor_drag``, the hover-speed value). ``estimate`` holds
    the estimate (0 after ``reset()``: still air, as PX4 starts its wind states), ``raw``
    the unfiltered solution of the last update.
    Log column ``wind_est`` (3,) [m/s, world ENU].
    """

    log_columns = {"wind_est": (3,)}

    def __init__(self, params: WindObserverParams, vehicle: VehicleConstants) -> None:
        if not (vehicle.drag_coefficient > 0.0 or vehicle.rotor_drag > 0.0):
            raise ValueError(
                "WindObserver needs a drag model: VehicleConstants.drag_coefficient and "
                f"rotor_drag are {vehicle.drag_coefficient!r} and {vehicle.rotor_drag!r}"
            )
        self.params = params
        self.rate_hz = params.rate_hz
        self._k_m = vehicle.drag_coefficient / vehicle.mass
        self._c_m = vehicle.rotor_drag / vehicle.mass
        self._mass = vehicle.mass
        # Exact discretisation of the first-order low-pass at the update period: a step in
        # the solved wind reaches 1 - exp(-t / tau) at every update.
        self._alpha = 1.0 - math.exp(-1.0 / (params.rate_hz * params.time_constant_s))
        self._solve = compiled().solve_wind
        self.reset()

    def reset(self) -> None:
        """Start from still air (the rollout's first accelerometer sample predates the wind
        it sets, so starting at that solution would start from still air anyway)."""
        self.estimate: Vec3 = (0.0, 0.0, 0.0)
        self.raw: Vec3 = (0.0, 0.0, 0.0)

    def solve(self, state: VehicleState, f_b: Vec3, rotor_drag: float | None = None) -> Vec3:
        """The wind [m/s, world ENU, z = 0] that explains ``f_b``'s x, y [m/s^2, body FLU]
        at ``state``'s velocity and attitude, unfiltered; ``rotor_drag`` [N/(m/s)] as in
        :meth:`update`.

        Unknowns w_x, w_y (w_z = 0). With R's columns the body axes in world, the body
        x, y airspeed is e_x . (v - w), e_y . (v - w): a 2 x 2 system in v_h - w_h whose
        determinant is R_zz = cos(tilt). The body z airspeed a_z = e_z . (v - w) that the
        inversion needs depends on w: a fixed point from the current estimate (its gain is
        about a_z s / (2 s^2 + a_z^2) sin(tilt) < 0.3 per iteration).
        """
        qw, qx, qy, qz = state.quat_wb
        vx, vy, vz = state.velocity_w
        c_m = self._c_m if rotor_drag is None else rotor_drag / self._mass
        fx, fy = f_b[0], f_b[1]
        # Warm start from the last solution (not the low-passed estimate): the wind moves
        # little in one update, so one or two iterations meet the tolerance.
        wx, wy = self._solve(
            qw, qx, qy, qz, vx, vy, vz, vx - self.raw[0], vy - self.raw[1], fx, fy,
            math.hypot(fx, fy), self._k_m, c_m,
        )  # fmt: skip
        return (wx, wy, 0.0)

    def update(self, state: VehicleState, f_b: Vec3, rotor_drag: float | None = None) -> Vec3:
        """One update: solve (:meth:`solve`) and low-pass; returns the estimate.
        ``rotor_drag`` [N/(m/s)]: the rotors' linear drag sum_i kd omega_i at their current
        speeds (``None``: the vehicle's hover-speed constant)."""
        w = self.solve(state, f_b, rotor_drag)
        self.raw = w
        a = self._alpha
        e = self.estimate
        self.estimate = (e[0] + a * (w[0] - e[0]), e[1] + a * (w[1] - e[1]), 0.0)
        return self.estimate

    def log_row(self, t: float) -> Vec3:
        """The estimate [m/s, world ENU] for the log."""
        return self.estimate
