"""The rotor-speed model's per-interval update as one compiled kernel (numba).

:func:`interval_update` is the whole of :meth:`standoff_mj.world.rotors.RotorSpeedModel.update`
(the maths is documented there and in docs/rotors-and-air.md): it reads the vehicle's state
and the rotors' speeds from MuJoCo's arrays and writes the speed commands, time constants,
thrust gains and the aerodynamic wrench back into them. It is plain Python on floats and
arrays, so the same source runs interpreted (``NUMBA_DISABLE_JIT=1``, or
:func:`interval_update` itself) and compiled (``compiled().interval_update``);
tests/test_rotors.py checks that both give the same bits. Compiled, one call costs ~1.4 us
(about 0.8 us of it numba's dispatch of 11 array arguments) instead of ~9.5 us of
interpreted float arithmetic, 250 times per simulated second (BENCHMARKS.md).

The two vectors the model owns are :data:`K` (constants) and :data:`ST` (state), laid out
by :class:`standoff_mj.kernel_layout.Layout` from :class:`~standoff_mj.world.rotor_constants.
RotorConstants` and :class:`~standoff_mj.world.power.PowerConstants`: a field added to
either and not read here (or declared host) stops the model's construction.
"""

from __future__ import annotations

import math

import numpy as np

from standoff_mj.control.throttle import battery_scale, throttle_for_thrust
from standoff_mj.jit import kernel_set
from standoff_mj.kernel_layout import Fields, Layout
from standoff_mj.world.blade_element import inflow
from standoff_mj.world.power import (
    PowerConstants,
    cell_ocv,
    motor_current,
    motor_net_torque,
    motor_steady_speed,
    motor_step,
    motor_voltage_for_speed,
    px4_soc,
)
from standoff_mj.world.rotor_constants import RotorConstants

__all__ = ["K", "ST", "compiled", "interval_update"]

N_OCV = 21  # points of the cell's open-circuit voltage, states of charge 0, 0.05, ..., 1

# The constants k, from RotorConstants (``up``/``down``: the spin-up and spin-down filters'
# tau [s], e1^n, mean factor, RotorSpeedModel's) and, with rotors.thrust_map = "esc", the
# power train's PowerConstants (world/power.py; zeros otherwise, ``esc`` = 0).
K = Layout(
    "rotor constants",
    Fields(
        "rotor",
        RotorConstants,
        derived={"tau_up": ("up", 3), "tau_down": ("down", 3), "blade_lift": "st"},
        host={
            "km": "the kernel takes the yaw torque per speed^2, kq = km kT (a power slot)",
            "spin": "the rot array",
            "positions_b": "the rot array",
            "density": "in v_h and ct0, computed on the host",
        },  # fmt: skip
        # st, hs: sigma a theta / 2 and sigma a / 4 of the thrust ratio; ct0 the static C_T
        # [-]; jr_h = J_r / h [kg m^2/s]; vh [m/s] hover's induced velocity, vax_min = -vh/2.
        extra=("hs", "ct0", "jr_h", "vh", "vax_min"),
    ),
    "h",  # the command interval [s]
    "inflow",  # 1.0: rotors.thrust_map = "inflow"
    Fields(
        "power",
        PowerConstants,
        optional=True,
        derived={
            "kv": "torque_constant",
            "capacity_ah": "charge_as",
            "c1": "rc_decay",
            "filter_s": "filter_alpha",
            "ocv": ("ocv", N_OCV),
        },  # fmt: skip
        # esc: 1.0 (the power train flies); dt [s], substeps: the physics step and the
        # steps per interval; kq = km kT [N m/(rad/s)^2]; thrust_ref [N], thrust_factor:
        # the flight controller's thrust curve (fit_thrust_curve).
        extra=("esc", "dt", "substeps", "kq", "thrust_ref", "thrust_factor"),
    ),
)
K_KT, K_KD, K_LO, K_HI, K_RADIUS, K_JR, K_PLATE = K.offsets(
    "thrust_coefficient", "drag_coefficient", "speed_idle", "speed_max", "radius", "inertia",
    "plate_drag",
)  # fmt: skip
K_UP, K_DN, K_ST, K_HS, K_CT0, K_JR_H, K_VH, K_VAX_MIN, K_H, K_INFLOW = K.offsets(
    "up", "down", "st", "hs", "ct0", "jr_h", "vh", "vax_min", "h", "inflow"
)
K_MKT, K_MR, K_MI0, K_MIMAX, K_NS, K_QAS, K_R0, K_R1, K_RC_E, K_IAUX = K.offsets(
    "torque_constant", "resistance", "noload_current", "current_limit", "cells",
    "charge_as", "r0", "r1", "rc_decay", "aux_current",
)  # fmt: skip
K_VEMPTY, K_VCHG, K_RFC, K_FILT, K_OCV = K.offsets(
    "v_empty", "v_charged", "r_internal", "filter_alpha", "ocv"
)
K_ESC, K_DT, K_N, K_KQ, K_TREF, K_FAC = K.offsets(
    "esc", "dt", "substeps", "kq", "thrust_ref", "thrust_factor"
)
K_UP_TAU, K_UP_EN, K_UP_MF = K_UP, K_UP + 1, K_UP + 2
K_DN_TAU, K_DN_EN, K_DN_MF = K_DN, K_DN + 1, K_DN + 2
K_SIZE = K.size

# The state st: the last interval's induced inflow ratio (0: none yet), the thrust ratio
# at the mean speed, the interval's mean rotor speeds [rad/s], 1.0 while in the vortex-ring
# regime, the time spent in it [s]; the power train's throttles, motor currents [A]
# (interval means; u then i, contiguous), the pack's terminal voltage [V], RC voltage [V],
# state of charge, current [A], the flight controller's filtered voltage [V] and current
# [A], its state-of-charge estimate and thrust scale.
ST = Layout(
    "rotor state",
    "li", "f", ("w", 4), "vr", "vr_time", ("u", 4), ("i", 4), "vb", "v1", "soc", "ib",
    "vf", "if", "soce", "scale",
)  # fmt: skip
S_LI, S_F, S_W, S_VR, S_VR_TIME, S_U, S_I = ST.offsets("li", "f", "w", "vr", "vr_time", "u", "i")
S_VB, S_V1, S_SOC, S_IB, S_VF, S_IF, S_SOCE, S_SCALE = ST.offsets(
    "vb", "v1", "soc", "ib", "vf", "if", "soce", "scale"
)
S_SIZE = ST.size


def battery_update(ib: float, k: np.ndarray, st: np.ndarray) -> None:
    """One interval of the pack at the constant current ``ib`` [A] (world/power.py): the RC
    pair exactly, the charge drawn, the terminal voltage; then the flight controller's
    filtered voltage and current, its state of charge and thrust scale (PX4's), in ``st``."""
    h = k[K_H]
    v1r = ib * k[K_R1]
    st[S_V1] = v1r + (st[S_V1] - v1r) * k[K_RC_E]
    soc = st[S_SOC] - ib * h / k[K_QAS]
    st[S_SOC] = 0.0 if soc < 0.0 else soc
    ns = k[K_NS]
    vb = ns * cell_ocv(st[S_SOC], k[K_OCV : K_OCV + N_OCV]) - st[S_V1] - k[K_R0] * ib
    # An exhausted pack (or one driven to a negative voltage) delivers nothing: the cells'
    # voltage collapses below the chart's 0 % (and a BMS, where there is one, cuts off).
    st[S_VB] = 0.0 if (vb < 0.0 or st[S_SOC] <= 0.0) else vb
    st[S_IB] = ib
    a = k[K_FILT]
    st[S_VF] += a * (st[S_VB] - st[S_VF])
    st[S_IF] += a * (ib - st[S_IF])
    vc = (st[S_VF] + st[S_IF] * k[K_RFC]) / ns
    st[S_SOCE] = px4_soc(vc, k[K_VEMPTY], k[K_VCHG])
    st[S_SCALE] = battery_scale(vc, k[K_VEMPTY], k[K_VCHG])


def interval_update(
    ctrl: np.ndarray,
    act: np.ndarray,
    xmat: np.ndarray,
    qvel: np.ndarray,
    wind: np.ndarray,
    dynprm: np.ndarray,
    gainprm: np.ndarray,
    xfrc: np.ndarray,
    k: np.ndarray,
    rot: np.ndarray,
    st: np.ndarray,
) -> None:
    """One command interval of the rotor-speed model, in place.

    ctrl (4,): speed commands [rad/s] (the static map's; replaced by the inflow map's);
    act (4,): rotor speeds [rad/s]; xmat (9,): body -> world rotation, row-major; qvel (6,):
    the free joint's velocity (world linear [m/s], body angular [rad/s]); wind (3,) [m/s,
    world]; dynprm (4,), gainprm (4,): the actuators' time constant [s] and gain [N/(rad/s)],
    written; xfrc (6,): the body's applied force and torque [N, N m, world], written; k, st:
    the module docstring's vectors; rot (4, 4): per rotor x, y, z [m, body FLU, from the
    centre of mass] and spin (+1: reaction torque +z).
    """
    kt = k[K_KT]
    kd = k[K_KD]
    lo = k[K_LO]
    hi = k[K_HI]
    # Airspeed in the body frame: R^T (v - wind); R = xmat (row-major, body -> world).
    r0, r1, r2 = xmat[0], xmat[1], xmat[2]
    r3, r4, r5 = xmat[3], xmat[4], xmat[5]
    r6, r7, r8 = xmat[6], xmat[7], xmat[8]
    p, q, w = qvel[3], qvel[4], qvel[5]
    ux, uy, uz = qvel[0] - wind[0], qvel[1] - wind[1], qvel[2] - wind[2]
    bx = r0 * ux + r3 * uy + r6 * uz
    by = r1 * ux + r4 * uy + r7 * uz
    bz = r2 * ux + r5 * uy + r8 * uz

    # Thrust ratio at the mean speed and the centre of mass's airspeed (thrust_ratio's
    # maths on mu^2 and the constants as k holds them, its inflow solve itself), then per
    # rotor to first order: f_i = (f + f_v dvz_i) (omega_i / omega_mean)^e.
    wm = 0.25 * (act[0] + act[1] + act[2] + act[3])
    tip = wm * k[K_RADIUS]
    mu2 = (bx * bx + by * by) / (tip * tip)
    vax_min = k[K_VAX_MIN]
    clamped = bz < vax_min  # descent past 0.5 v_h: hold the edge's value
    lc = (vax_min if clamped else bz) / tip
    stp, hs, ct0 = k[K_ST], k[K_HS], k[K_CT0]
    a0 = stp * (1.0 / 3.0 + 0.5 * mu2)
    li, ct = inflow(a0, hs, mu2, lc, st[S_LI])  # warm-started from the last interval
    f = 0.0
    f_v = 0.0
    f_w = 0.0
    if ct <= 0.0:  # no thrust (zero lift: ct = 0)
        li = 0.0
    else:
        lam = lc + li
        sq = math.sqrt(mu2 + lam * lam)
        # Implicit derivatives (thrust_ratio): mu f_mu + lc f_lc = -d f / d ln(omega).
        c1 = 2.0 * li * lam / sq
        h_li = 2.0 * sq + c1 + hs
        dli_lc = -(c1 + hs) / h_li
        mu_dli_mu = -(2.0 * li * mu2 / sq - stp * mu2) / h_li  # mu * d li / d mu
        c_lc = -hs * (1.0 + dli_lc)
        mu_c_mu = stp * mu2 - hs * mu_dli_mu
        f = ct / ct0
        f_w = -(mu_c_mu + lc * c_lc) / ct0
        f_v = 0.0 if clamped else c_lc / (ct0 * tip)  # per m/s of the rotor's own
    st[S_LI] = li
    st[S_F] = f

    inflow_map = k[K_INFLOW] > 0.0
    esc = k[K_ESC] > 0.0
    mkt, mr, mi0, mimax, kq = k[K_MKT], k[K_MR], k[K_MI0], k[K_MIMAX], k[K_KQ]
    if esc and st[S_VB] <= 0.0:
        mimax = 0.0  # a dead pack: the ESC's bridge is off, the rotors coast
    vm = 0.0
    ib = k[K_IAUX]
    jr_h = k[K_JR_H]
    fx = fy = fz = tx = ty = tz = 0.0
    hz = 0.0
    for i in range(4):
        px, py, pz, s = rot[i, 0], rot[i, 1], rot[i, 2], rot[i, 3]
        # Local airspeed at the rotor: + w_b x r_i.
        vx = bx + q * pz - w * py
        vy = by + w * px - p * pz
        g = f + f_v * (p * py - q * px)
        if g > 1e-6:
            e = f_w / g
            e = -1.0 if e < -1.0 else (4.0 if e > 4.0 else e)
        else:
            g = 0.0
            e = 0.0
        u = ctrl[i]
        if esc:
            # The flight controller: T = kT u^2 [N] -> normalised thrust, battery-scaled
            # -> throttle; the ESC and motor: the steady speed of that throttle.
            tn = kt * u * u / k[K_TREF] * st[S_SCALE] if u > 0.0 else 0.0
            thr = throttle_for_thrust(tn, k[K_FAC])
            st[S_U + i] = thr
            vm = thr * st[S_VB]
            u = motor_steady_speed(vm, mkt, mr, mi0, mimax, kq)
            if (u < lo or u > hi) and st[S_VB] > 0.0:
                # The ESC's idle floor and speed ceiling: the throttle that holds the limit.
                u = lo if u < lo else hi
                thr = motor_voltage_for_speed(u, mkt, mr, mi0, kq) / st[S_VB]
                thr = 1.0 if thr > 1.0 else thr
                st[S_U + i] = thr
                vm = thr * st[S_VB]
            ctrl[i] = u
        if inflow_map and u > 0.0:
            # The static command u = sqrt(T / kT) asks for T = kT u^2; the speed that gives
            # it here: kT g (u' / wm)^e u'^2 = kT u^2.
            if g > 0.0:
                x = u / wm
                u = wm * (x * x / g) ** (1.0 / (2.0 + e))
            else:
                u = hi
            ctrl[i] = u
        u = lo if u < lo else (hi if u > hi else u)
        w0 = act[i]
        if esc:
            u, tau = motor_step(w0, vm, mkt, mr, mi0, mimax, kq, k[K_JR], lo, hi)
            ctrl[i] = u
            e1 = math.exp(-k[K_DT] / tau)
            en = e1 ** k[K_N]
            mf = e1 * (1.0 - en) / (k[K_N] * (1.0 - e1))
        elif u > w0:
            tau, en, mf = k[K_UP_TAU], k[K_UP_EN], k[K_UP_MF]
        else:
            tau, en, mf = k[K_DN_TAU], k[K_DN_EN], k[K_DN_MF]
        dynprm[i] = tau
        om = u + (w0 - u) * mf
        gainprm[i] = kt * om
        st[S_W + i] = om
        if esc:
            im = motor_current(vm, om, mkt, mr, mimax)
            st[S_I + i] = im
            ib += st[S_U + i] * im
        fi = g * (om / wm) ** e if g > 0.0 else 0.0
        gx, gy, gz = -om * kd * vx, -om * kd * vy, kt * om * om * (fi - 1.0)
        fx, fy, fz = fx + gx, fy + gy, fz + gz
        tx += py * gz - pz * gy
        ty += pz * gx - px * gz
        # Reaction of the rotor's acceleration, mean over the interval: (w_end - w0) / h.
        tz += px * gy - py * gx + s * jr_h * (u - w0) * (1.0 - en)
        hz -= s * om
    hz *= k[K_JR]
    # Flat-plate drag of the airframe along body z (at the centre of mass).
    fz -= k[K_PLATE] * math.sqrt(ux * ux + uy * uy + uz * uz) * bz
    # Gyroscopic torque of the spinning rotors carried by the body: -w_b x (0, 0, hz).
    tx -= q * hz
    ty += p * hz
    xfrc[0] = r0 * fx + r1 * fy + r2 * fz
    xfrc[1] = r3 * fx + r4 * fy + r5 * fz
    xfrc[2] = r6 * fx + r7 * fy + r8 * fz
    xfrc[3] = r0 * tx + r1 * ty + r2 * tz
    xfrc[4] = r3 * tx + r4 * ty + r5 * tz
    xfrc[5] = r6 * tx + r7 * ty + r8 * tz
    if esc:
        battery_update(ib, k, st)
    vh = k[K_VH]
    if uz < -0.5 * vh and ux * ux + uy * uy < vh * vh:
        st[S_VR] = 1.0
        st[S_VR_TIME] += k[K_H]
    else:
        st[S_VR] = 0.0


@kernel_set
def compiled(numba) -> dict:
    """:func:`interval_update` (with blade_element's :func:`~standoff_mj.world.blade_element.
    inflow`) compiled by numba, once per process, when the model is constructed (the build,
    ~2 s, or its cache load, ~0.6 s, never in the loop's first tick: a paced run would
    stall). Any 1-D float64 layout, as MuJoCo's strided ``dynprm`` / ``gainprm`` columns."""
    f, v, m = numba.float64, numba.float64[:], numba.float64[:, :]
    return {
        inflow: numba.types.UniTuple(f, 2)(f, f, f, f, f),
        throttle_for_thrust: f(f, f),
        battery_scale: f(f, f, f),
        px4_soc: f(f, f, f),
        cell_ocv: f(f, v),
        motor_current: f(f, f, f, f, f),
        motor_net_torque: f(f, f, f, f, f, f, f),
        motor_steady_speed: f(f, f, f, f, f, f),
        motor_step: numba.types.UniTuple(f, 2)(f, f, f, f, f, f, f, f, f, f),
        motor_voltage_for_speed: f(f, f, f, f, f),
        battery_update: numba.void(f, v, v),
        interval_update: numba.void(v, v, v, v, v, v, v, v, v, m, v),
    }
