"""The inner loop (attitude P -> rate PID -> mixer) on flat arrays, interpreted or compiled.

The maths of :mod:`standoff_mj.control.attitude`, :mod:`~standoff_mj.control.rate` and
:mod:`~standoff_mj.control.mixer` lives here once, as plain Python on floats and float64
arrays: those classes call these functions, and :class:`standoff_mj.control.cascade.Cascade`
runs :func:`inner_tick_views` compiled by numba (:func:`compiled`) at the inner-loop rate
(250 Hz). The same source runs interpreted (the functions themselves) and compiled; no
fastmath, so both give the same bits (tests/test_inner_kernel.py checks it on random states
that reach every branch). Compiled and bound to MuJoCo's arrays (:class:`BoundTick`), one tick
costs 0.6-1.2 us, most of it numba's dispatch, against 3.5-3.6 us for the tuple-based Python
it replaced (BENCHMARKS.md); inside ``mj_step`` (:mod:`standoff_mj.sim.instep`) no Python
call at all.

Parameters ``prm`` (float64, constant after construction) and state ``st`` (float64,
mutable): the layouts :data:`PRM` and :data:`ST` (:mod:`standoff_mj.kernel_layout`), the
parameters generated from the fields of :class:`~standoff_mj.control.gains.AttitudeGains`
(``A_*``) and :class:`~standoff_mj.control.gains.RateGains` (``R_*``, with the rate loop's
period and the inertia), then the mixer's ``M_*`` (thrust_max [N], B^-1 column by column:
``M_C + 4 j + i`` is rotor i's thrust per unit of input j = T, tau_x, tau_y, tau_z) and the
cascade's ``C_*`` (attitude every k-th tick, freeze on saturation). The state: rate
integrals, last rates and filtered derivative, the mixer's saturation flags, the cascade's
tick count, rate and attitude setpoints, feed-forward, collective and rotor thrusts (units
beside :data:`ST`'s slots).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from standoff_mj.control.gains import AttitudeGains, RateGains
from standoff_mj.jit import kernel_set
from standoff_mj.kernel_layout import Fields, Layout

__all__ = [
    "BoundTick",
    "compiled",
    "inner_tick",
    "inner_tick_views",
    "make_params",
    "mix",
    "rate_command",
    "rate_torque",
]

# The vectors, laid out from the gains' fields (standoff_mj.kernel_layout).
PRM = Layout(
    "inner-loop parameters",
    Fields("attitude", AttitudeGains, optional=True, prefix="att_"),
    Fields(
        "rate",
        RateGains,
        derived={
            "integrator_limit_yaw": "integrator_limit_z",  # min(limit, limit_yaw)
            "d_cutoff_hz": "d_alpha",  # the derivative low-pass factor [-] at dt
            "freeze_on_saturation": "freeze",  # 1/0, the compiled cascade's; 0 alone
        },
        optional=True,
        extra=("dt", ("inertia_b", 3)),  # the rate loop's period [s]; Jx, Jy, Jz [kg m^2]
        prefix="rate_",
    ),
    "thrust_max",  # [N] per rotor
    ("inv_allocation", 16),  # B^-1 column by column: M_C + 4 j + i, rotor i, input j
    "att_every",  # the attitude loop runs every k-th inner tick [-]
)
A_KP_RP, A_KP_YAW, A_RMAX_RP, A_RMAX_YAW = PRM.offsets(
    "att_kp_rp", "att_kp_yaw", "att_rate_max_rp", "att_rate_max_yaw"
)
(
    R_KP_RP, R_KI_RP, R_KD_RP, R_KP_YAW, R_KI_YAW, R_KD_YAW, R_LIM, R_LIM_Z, R_ALPHA, R_DT,
    R_J,
) = PRM.offsets(
    "rate_kp_rp", "rate_ki_rp", "rate_kd_rp", "rate_kp_yaw", "rate_ki_yaw", "rate_kd_yaw",
    "rate_integrator_limit", "rate_integrator_limit_z", "rate_d_alpha", "rate_dt",
    "rate_inertia_b",
)  # fmt: skip
R_JX, R_JY, R_JZ = R_J, R_J + 1, R_J + 2
M_UMAX, M_C, C_ATT_EVERY, C_FREEZE = PRM.offsets(
    "thrust_max", "inv_allocation", "att_every", "rate_freeze"
)
P_SIZE = PRM.size

ST = Layout(
    "inner-loop state",
    ("integral", 3),  # rate integrals [rad/s^2]
    ("prev_rate", 3),  # last body rates [rad/s]
    "has_prev",  # 1/0
    ("d_filtered", 3),  # filtered derivative [rad/s^2]
    "sat_rp",  # the last mix saturated roll/pitch/collective (1/0)
    "sat_yaw",  # ... yaw (1/0)
    "tick",  # inner ticks so far [-]
    ("rate_sp", 3),  # the attitude loop's last output [rad/s, body FLU]
    "rate_sp_thrust",  # ... with its collective thrust [N]
    ("q_sp", 4),  # attitude setpoint (wxyz, body FLU -> world ENU)
    "yaw_rate_ff",  # [rad/s]
    "thrust_sp",  # the velocity loop's last collective thrust [N]
    ("rotor_thrust", 4),  # rotor thrust commands [N]
)
S_I, S_PREV, S_HAS_PREV, S_D, S_SAT_RP, S_SAT_YAW = ST.offsets(
    "integral", "prev_rate", "has_prev", "d_filtered", "sat_rp", "sat_yaw"
)
S_K, S_WSP, S_TSP, S_QSP, S_YAWFF, S_THRUST, S_F = ST.offsets(
    "tick", "rate_sp", "rate_sp_thrust", "q_sp", "yaw_rate_ff", "thrust_sp", "rotor_thrust"
)
S_SIZE = ST.size


def make_params(attitude, rate, inertia_b, dt: float, inv_allocation, thrust_max: float,
                att_every: int = 1, freeze: bool = False) -> np.ndarray:  # fmt: skip
    """The ``prm`` vector (:data:`PRM`) from :class:`~standoff_mj.control.gains.AttitudeGains`
    ``attitude`` (or ``None``: zeros), :class:`~standoff_mj.control.gains.RateGains` ``rate``
    (or ``None``: zeros, with ``dt`` and the inertia), inertia [kg m^2], the rate loop's
    period ``dt`` [s], B^-1 (4 x 4, or ``None``: zeros), ``thrust_max`` [N], the attitude
    loop's decimation and whether the compiled cascade freezes the rate integrators on
    saturation (``freeze``; needs ``rate``)."""
    extra = {}
    if rate is not None:
        fc = rate.d_cutoff_hz
        # Discrete first-order low-pass on the derivative: a = dt / (dt + 1 / (2 pi fc)).
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * fc)) if math.isfinite(fc) else 1.0
        extra = dict(
            rate_integrator_limit_z=min(rate.integrator_limit, rate.integrator_limit_yaw),
            rate_d_alpha=alpha, rate_freeze=1.0 if freeze else 0.0, rate_dt=dt,
            rate_inertia_b=inertia_b,
        )  # fmt: skip
    elif freeze:
        raise ValueError("make_params: freeze needs the rate gains")
    inv = np.zeros((4, 4)) if inv_allocation is None else np.asarray(inv_allocation, float)
    return PRM.pack(
        attitude=attitude, rate=rate, thrust_max=thrust_max, inv_allocation=inv.T,
        att_every=att_every, **extra,
    )  # fmt: skip


def rate_command(
    w: float, x: float, y: float, z: float,
    sw: float, sx: float, sy: float, sz: float,
    yaw_rate_ff: float, prm: np.ndarray,
) -> tuple[float, float, float]:  # fmt: skip
    """Attitude loop: body-rate setpoint [rad/s, FLU] from attitude (w, x, y, z) to the
    setpoint (sw, sx, sy, sz) (wxyz, body FLU -> world ENU), P on the quaternion error's
    rotation vector (the shorter way), limited per axis, plus the heading-rate feed-forward
    [rad/s] on body z (cos tilt ignored: orbit tilts stay under 35 deg and P corrects it)."""
    ew = w * sw + x * sx + y * sy + z * sz
    s = 2.0 if ew >= 0.0 else -2.0
    ex = s * (w * sx - x * sw - y * sz + z * sy)
    ey = s * (w * sy + x * sz - y * sw - z * sx)
    ez = s * (w * sz - x * sy + y * sx - z * sw)
    rm, ry = prm[A_RMAX_RP], prm[A_RMAX_YAW]
    kp = prm[A_KP_RP]
    wx = kp * ex
    wy = kp * ey
    wz = prm[A_KP_YAW] * ez + yaw_rate_ff
    wx = rm if wx > rm else (-rm if wx < -rm else wx)
    wy = rm if wy > rm else (-rm if wy < -rm else wy)
    wz = ry if wz > ry else (-ry if wz < -ry else wz)
    return (wx, wy, wz)


def rate_torque(
    p: float, q: float, r: float, sx: float, sy: float, sz: float,
    hold_rp: bool, hold_yaw: bool, prm: np.ndarray, st: np.ndarray,
) -> tuple[float, float, float]:  # fmt: skip
    """Rate loop: body torque [N m, FLU] from the body rates (p, q, r) and their setpoint
    (sx, sy, sz) [rad/s]: ``J (kp e + ki int e - kd d omega/dt) + omega x J omega``, the
    derivative on the measurement, low-passed; ``hold_rp`` / ``hold_yaw`` freeze the
    integrators (the mixer saturated those axes last tick). Updates ``st``'s rate section."""
    dt = prm[R_DT]
    ex, ey, ez = sx - p, sy - q, sz - r
    if st[S_HAS_PREV] != 0.0:
        pp, pq, pr = st[S_PREV], st[S_PREV + 1], st[S_PREV + 2]
    else:
        pp, pq, pr = p, q, r
    dp, dq, dr = (p - pp) / dt, (q - pq) / dt, (r - pr) / dt
    st[S_PREV], st[S_PREV + 1], st[S_PREV + 2] = p, q, r
    st[S_HAS_PREV] = 1.0
    a = prm[R_ALPHA]
    if a < 1.0:
        fp, fq, fr = st[S_D], st[S_D + 1], st[S_D + 2]
        dp, dq, dr = fp + a * (dp - fp), fq + a * (dq - fq), fr + a * (dr - fr)
        st[S_D], st[S_D + 1], st[S_D + 2] = dp, dq, dr
    lim = prm[R_LIM]
    limz = prm[R_LIM_Z]
    ix, iy, iz = st[S_I], st[S_I + 1], st[S_I + 2]
    if not hold_rp:
        ix += prm[R_KI_RP] * ex * dt
        iy += prm[R_KI_RP] * ey * dt
    if not hold_yaw:
        iz += prm[R_KI_YAW] * ez * dt
    ix = lim if ix > lim else (-lim if ix < -lim else ix)
    iy = lim if iy > lim else (-lim if iy < -lim else iy)
    iz = limz if iz > limz else (-limz if iz < -limz else iz)
    st[S_I], st[S_I + 1], st[S_I + 2] = ix, iy, iz
    jx, jy, jz = prm[R_JX], prm[R_JY], prm[R_JZ]
    kp, kd = prm[R_KP_RP], prm[R_KD_RP]
    ax = kp * ex + ix - kd * dp
    ay = kp * ey + iy - kd * dq
    az = prm[R_KP_YAW] * ez + iz - prm[R_KD_YAW] * dr
    # Gyroscopic term omega x J omega cancels the coupling between axes.
    return (
        jx * ax + (jz - jy) * q * r,
        jy * ay + (jx - jz) * p * r,
        jz * az + (jy - jx) * p * q,
    )


def mix(
    t: float, tx: float, ty: float, tz: float, prm: np.ndarray
) -> tuple[float, float, float, float, bool, bool]:
    """Mixer: rotor thrusts [N] in [0, thrust_max] for collective thrust ``t`` [N] and body
    torque (tx, ty, tz) [N m, FLU], roll/pitch first, then collective, then yaw with the
    headroom left; and whether roll/pitch/collective and yaw were saturated."""
    c = M_C
    umax = prm[M_UMAX]
    # Rotor i's share of input j is prm[M_C + 4 j + i] (B^-1 column j).
    d0 = tx * prm[c + 4] + ty * prm[c + 8]
    d1 = tx * prm[c + 5] + ty * prm[c + 9]
    d2 = tx * prm[c + 6] + ty * prm[c + 10]
    d3 = tx * prm[c + 7] + ty * prm[c + 11]
    u0, u1, u2, u3 = t * prm[c] + d0, t * prm[c + 1] + d1, t * prm[c + 2] + d2, t * prm[c + 3] + d3
    lo = u0 if u0 < u1 else u1
    lo = lo if lo < u2 else u2
    lo = lo if lo < u3 else u3
    hi = u0 if u0 > u1 else u1
    hi = hi if hi > u2 else u2
    hi = hi if hi > u3 else u3
    sat_rp = lo < 0.0 or hi > umax
    if sat_rp:
        # min()/max() semantics: the first extreme is kept on ties.
        dmin = d0
        if d1 < dmin:
            dmin = d1
        if d2 < dmin:
            dmin = d2
        if d3 < dmin:
            dmin = d3
        dmax = d0
        if d1 > dmax:
            dmax = d1
        if d2 > dmax:
            dmax = d2
        if d3 > dmax:
            dmax = d3
        spread = dmax - dmin
        if spread > umax:
            # Roll/pitch alone exceed the range: scale them and centre in the range.
            s = umax / spread
            u0, u1, u2, u3 = (d0 - dmin) * s, (d1 - dmin) * s, (d2 - dmin) * s, (d3 - dmin) * s
        else:
            # Keep roll/pitch, give up collective thrust: shift all rotors together.
            shift = -lo if lo < 0.0 else umax - hi
            u0, u1, u2, u3 = u0 + shift, u1 + shift, u2 + shift, u3 + shift
    # Yaw with what headroom is left on every rotor.
    y0, y1, y2, y3 = tz * prm[c + 12], tz * prm[c + 13], tz * prm[c + 14], tz * prm[c + 15]
    lam = 1.0
    if y0 > 0.0:
        if umax - u0 < lam * y0:
            lam = (umax - u0) / y0
    elif y0 < 0.0 and u0 < -lam * y0:
        lam = -u0 / y0
    if y1 > 0.0:
        if umax - u1 < lam * y1:
            lam = (umax - u1) / y1
    elif y1 < 0.0 and u1 < -lam * y1:
        lam = -u1 / y1
    if y2 > 0.0:
        if umax - u2 < lam * y2:
            lam = (umax - u2) / y2
    elif y2 < 0.0 and u2 < -lam * y2:
        lam = -u2 / y2
    if y3 > 0.0:
        if umax - u3 < lam * y3:
            lam = (umax - u3) / y3
    elif y3 < 0.0 and u3 < -lam * y3:
        lam = -u3 / y3
    if lam < 0.0:
        lam = 0.0
    f0, f1, f2, f3 = u0 + lam * y0, u1 + lam * y1, u2 + lam * y2, u3 + lam * y3
    # Clamp against rounding only: the branches above keep every rotor in range.
    return (
        0.0 if f0 < 0.0 else (umax if f0 > umax else f0),
        0.0 if f1 < 0.0 else (umax if f1 > umax else f1),
        0.0 if f2 < 0.0 else (umax if f2 > umax else f2),
        0.0 if f3 < 0.0 else (umax if f3 > umax else f3),
        sat_rp,
        lam < 1.0,
    )


def inner_tick(
    w: float, x: float, y: float, z: float, p: float, q: float, r: float,
    prm: np.ndarray, st: np.ndarray,
) -> None:  # fmt: skip
    """One inner tick of the cascade from attitude (w, x, y, z) (wxyz) and body rates
    (p, q, r) [rad/s, FLU]: the attitude loop (on every ``C_ATT_EVERY``-th tick; its rate
    setpoint and thrust held in between), the rate loop and the mixer; the rotor thrusts [N]
    go to ``st[S_F:S_F + 4]``."""
    k = st[S_K]
    st[S_K] = k + 1.0
    every = prm[C_ATT_EVERY]
    if every <= 1.0 or k % every == 0.0:
        wx, wy, wz = rate_command(
            w, x, y, z, st[S_QSP], st[S_QSP + 1], st[S_QSP + 2], st[S_QSP + 3],
            st[S_YAWFF], prm,
        )  # fmt: skip
        st[S_WSP], st[S_WSP + 1], st[S_WSP + 2] = wx, wy, wz
        st[S_TSP] = st[S_THRUST]
    freeze = prm[C_FREEZE] != 0.0
    tx, ty, tz = rate_torque(
        p, q, r, st[S_WSP], st[S_WSP + 1], st[S_WSP + 2],
        freeze and st[S_SAT_RP] != 0.0, freeze and st[S_SAT_YAW] != 0.0, prm, st,
    )  # fmt: skip
    f0, f1, f2, f3, sat_rp, sat_yaw = mix(st[S_TSP], tx, ty, tz, prm)
    st[S_SAT_RP] = 1.0 if sat_rp else 0.0
    st[S_SAT_YAW] = 1.0 if sat_yaw else 0.0
    st[S_F], st[S_F + 1], st[S_F + 2], st[S_F + 3] = f0, f1, f2, f3


def inner_tick_views(
    quat: np.ndarray, rate: np.ndarray, prm: np.ndarray, st: np.ndarray, out: np.ndarray,
    kt: float,
) -> None:  # fmt: skip
    """:func:`inner_tick` reading the attitude ``quat`` (4,) and body rates ``rate`` (3,)
    from (live views of) MuJoCo's ``qpos`` / ``qvel``; the four thrusts [N] go to ``st`` and,
    as the actuators' commands, to ``out`` (a view of ``ctrl``): the thrusts themselves for
    ``kt`` = 0, else the rotor speeds sqrt(T / kt) [rad/s] (a rotor-speed model's static
    map, :meth:`standoff_mj.world.physics.Simulation.set_rotor_thrusts`)."""
    inner_tick(quat[0], quat[1], quat[2], quat[3], rate[0], rate[1], rate[2], prm, st)
    f0, f1, f2, f3 = st[S_F], st[S_F + 1], st[S_F + 2], st[S_F + 3]
    if kt > 0.0:
        out[0] = math.sqrt(f0 / kt) if f0 > 0.0 else 0.0
        out[1] = math.sqrt(f1 / kt) if f1 > 0.0 else 0.0
        out[2] = math.sqrt(f2 / kt) if f2 > 0.0 else 0.0
        out[3] = math.sqrt(f3 / kt) if f3 > 0.0 else 0.0
    else:
        out[0], out[1], out[2], out[3] = f0, f1, f2, f3


class BoundTick(functools.partial):
    """The compiled :func:`inner_tick_views` bound to its arrays: ``tick()`` runs one inner
    tick (a ``functools.partial``, so a call costs no Python frame). ``arrays``: (quat, rate,
    prm, st, out); ``kt``: the thrust-to-command map's coefficient (0: thrust commands)."""

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        return self.args[:5]

    @property
    def kt(self) -> float:
        return self.args[5]


@kernel_set
def compiled(numba) -> dict:
    """This module's functions compiled by numba (attributes of the same names), once per
    process, with their signatures given (any 1-D float64 layout), so the build (~2 s) or
    its on-disk cache load happens when a cascade is constructed, never in a loop's first
    tick."""
    f, v, b = numba.float64, numba.float64[:], numba.boolean
    t3 = numba.types.UniTuple(f, 3)
    return {
        rate_command: t3(f, f, f, f, f, f, f, f, f, v),
        rate_torque: t3(f, f, f, f, f, f, b, b, v, v),
        mix: numba.types.Tuple((f, f, f, f, b, b))(f, f, f, f, v),
        inner_tick: numba.void(f, f, f, f, f, f, f, v, v),
        inner_tick_views: numba.void(v, v, v, v, v, f),
    }
