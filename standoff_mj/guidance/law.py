"""The guidance block: UAV position and target estimate -> velocity setpoint (eqs. 26/33).

:class:`GuidanceLaw` flies the corrected field of :mod:`standoff_mj.guidance.fields`
(eq. 19/31 with the speed correction of eq. 29, ERRATA #4-6) in the plain-float arithmetic
of :mod:`standoff_mj.guidance.command`, compiled; its commands equal the vectorised
functions to rounding (tested). It adds an acceleration feed-forward (the derivative of the
command along its own flow, ERRATA #3) and a yaw setpoint facing the target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from standoff_mj.guidance.command import (
    corrected_command,
    corrected_command_acceleration,
    speed_correction_root,
)
from standoff_mj.jit import kernel_set
from standoff_mj.kernel_layout import Fields, Layout
from standoff_mj.params import key
from standoff_mj.signals import VelocitySetpoint
from standoff_mj.validate import positive_number


# --------------------------------------------------------------------------- block
@dataclass(frozen=True, slots=True)
class GuidanceParams:
    """Guidance parameters.

    radius R: standoff distance, horizontal [m]. height H: standoff height above
    the target [m] (3-D only). speed v0: commanded speed [m/s] (2-D: horizontal
    ground speed). kappa: vertical convergence gain of eq. (31) [-].
    direction: +1 counter-clockwise, -1 clockwise (seen from above).
    dimension: 2 (constant altitude, eqs. 19/26) or 3 (eqs. 31/33).
    altitude: 2-D flight altitude above the world origin [m].
    altitude_gain: 2-D altitude-hold gain [1/s]; climb_rate_max [m/s] bounds it.
    feedforward_dt: time step of the forward difference of the command along its
    flow that gives the acceleration feed-forward [s]; 0 disables feed-forward.
    feedforward: ``difference`` (that forward difference) or ``analytic`` (the exact
    derivative, :func:`corrected_command_acceleration`; feedforward_dt = 0 still disables).
    target_speed_margin: estimated target velocities are scaled down to at most
    this fraction of v0 so that eq. (29) keeps a root on a noisy estimate [-].
    wind: ``none`` (the paper's assumption, Sec. 4.1: no wind; v0 is the ground speed) or
    ``observer``: eqs. 11-13's wind term with the vehicle's wind-observer estimate w (world,
    horizontal): the field is solved for the target's velocity relative to the air,
    ``v_t - w``, so v0 is the airspeed, and the command is that air velocity plus w. An
    orbit then asks v0 of airspeed all round (the envelope's figure, not v0 + |w|) and
    needs ``|v_t - w| < v0``. wind_time_constant: the wind term takes the estimate's mean,
    a first-order low-pass of this time constant [s] >= 0 (0: the estimate itself): the
    velocity loop rejects the turbulence; flown by the guidance, every gust would carry the
    vehicle along (30 s: above the Dryden scales' L / V of 10-25 s at 100 m). The
    kinematic model flies in still air (eq. 11 with w = 0), where both are the same.
    """

    radius: float = field(default=300.0, metadata=key("m", "standoff radius R (horizontal)"))
    height: float = field(
        default=100.0, metadata=key("m", "standoff height H above the target (3-D)")
    )
    speed: float = field(default=20.0, metadata=key("m/s", "commanded speed v0"))
    kappa: float = field(
        default=1.0, metadata=key("-", "vertical convergence gain of eq. 31 (3-D)")
    )
    direction: int = field(
        default=1, metadata=key("", "+1 counter-clockwise, -1 clockwise orbit (seen from above)")
    )
    dimension: int = field(
        default=2, metadata=key("", "2 (constant altitude, eq. 19) or 3 (eq. 31)")
    )
    altitude: float = field(default=100.0, metadata=key("m", "flight altitude in 2-D"))
    altitude_gain: float = field(default=1.0, metadata=key("1/s", "2-D altitude-hold gain"))
    climb_rate_max: float = field(
        default=5.0, metadata=key("m/s", "2-D altitude-hold climb/descent limit")
    )
    feedforward_dt: float = field(
        default=0.02, metadata=key("s", "step of the acceleration feed-forward difference; 0 off")
    )
    target_speed_margin: float = field(
        default=0.9, metadata=key("-", "target speed estimates clipped to this fraction of v0")
    )
    feedforward: str = field(
        default="difference",
        metadata=key("", "acceleration feed-forward: 'difference' (forward) or 'analytic'"),
    )
    wind: str = field(
        default="none",
        metadata=key("", "wind term of eqs. 11-13: 'none' (v0 = ground speed) or 'observer'"),
    )
    wind_time_constant: float = field(
        default=30.0,
        metadata=key("s", "low-pass of the wind estimate the wind term takes (0: none)"),
    )

    def __post_init__(self) -> None:
        for name in ("radius", "height", "speed", "kappa", "altitude", "altitude_gain",
                     "climb_rate_max"):  # fmt: skip
            positive_number(f"guidance.{name}", getattr(self, name))
        if self.direction not in (1, -1):
            raise ValueError(f"guidance.direction must be +1 or -1, got {self.direction!r}")
        if self.dimension not in (2, 3):
            raise ValueError(f"guidance.dimension must be 2 or 3, got {self.dimension!r}")
        if not (math.isfinite(self.feedforward_dt) and self.feedforward_dt >= 0):
            raise ValueError(f"guidance.feedforward_dt must be >= 0, got {self.feedforward_dt!r}")
        if self.feedforward not in ("difference", "analytic"):
            raise ValueError(
                f"guidance.feedforward must be 'difference' or 'analytic', got {self.feedforward!r}"
            )
        if not (math.isfinite(self.wind_time_constant) and self.wind_time_constant >= 0):
            raise ValueError(
                f"guidance.wind_time_constant must be >= 0 s, got {self.wind_time_constant!r}"
            )
        if self.wind not in ("none", "observer"):
            raise ValueError(f"guidance.wind must be 'none' or 'observer', got {self.wind!r}")
        if not (0 < self.target_speed_margin < 1):
            raise ValueError(
                f"guidance.target_speed_margin must be in (0, 1), got {self.target_speed_margin!r}"
            )


class GuidanceLaw:
    """Closed-loop guidance block: ``update(uav_pos_w, target_pos_w, target_vel_w)``.

    Returns a :class:`VelocitySetpoint`: velocity of eq. (26)/(33) [m/s, world],
    acceleration feed-forward = derivative of that command along its own flow
    (forward difference, ERRATA #3) [m/s^2], yaw facing the target [rad] and the
    bearing rate as yaw-rate feed-forward [rad/s].
    """

    rate_hz = None  # runs with the flight controller's velocity loop (the Guidance contract)

    def __init__(self, params: GuidanceParams) -> None:
        self._st = ST.zeros()
        self.params = params
        self._update = compiled().guidance_update
        self.reset()

    @property
    def params(self) -> GuidanceParams:
        """The parameters; assigning new ones takes effect at the next update (the speed v0
        stays as set)."""
        return self._params

    @params.setter
    def params(self, params: GuidanceParams) -> None:
        self._params = params
        self._prm = PRM.pack(
            params=params, feedforward_analytic=1.0 if params.feedforward == "analytic" else 0.0
        )

    @property
    def kernel_params(self) -> np.ndarray:
        """The compiled update's parameter vector (:data:`PRM` layout, packed from
        :attr:`params`), live: read it, do not write it."""
        return self._prm

    def reset(self) -> None:
        """Forget the last yaw (used while the UAV is right above the target) and the wind
        estimate; the speed back to ``params.speed``."""
        self._st[S_YAW] = 0.0
        self._wind: tuple[float, float] | None = None
        # The speed v0 of eqs. 19/29/31 [m/s]: a fleet's phase coordinator sets it per
        # vehicle (standoff_mj.guidance.coordination); alone it is params.speed.
        self.speed = self.params.speed

    @property
    def speed(self) -> float:
        """The speed v0 of eqs. 19/29/31 [m/s] this block flies."""
        return float(self._st[S_SPEED])

    @speed.setter
    def speed(self, v0: float) -> None:
        self._st[S_SPEED] = v0

    def command(self, rx: float, ry: float, rz: float, vtx: float, vty: float, vtz: float):
        """Corrected command (eq. 26/33) [m/s] for a relative position [m] and target velocity."""
        p = self.params
        return corrected_command(rx, ry, rz, vtx, vty, vtz, p.radius, self.speed,
                                 p.direction, p.dimension, p.height, p.kappa)  # fmt: skip

    def set_wind_estimate(self, wind_w) -> None:
        """The wind estimate [m/s, world ENU] (its horizontal part is used) with
        ``params.wind = "observer"``; ignored otherwise."""
        if self._params.wind == "observer":
            self._wind = (float(wind_w[0]), float(wind_w[1]))

    def update(self, uav_pos_w, target_pos_w, target_vel_w) -> VelocitySetpoint:
        """Velocity setpoint for the UAV at ``uav_pos_w`` and the (estimated) target state."""
        w = self._wind
        if w is not None:
            # Eq. 13: relative to the air the target moves at v_t - w; the field's command
            # is then an air velocity, the ground velocity that plus w.
            tvx, tvy, tvz = target_vel_w[0] - w[0], target_vel_w[1] - w[1], target_vel_w[2]
            cx, cy, cz, ax, ay, az, yaw, yaw_rate = self._update(
                uav_pos_w[0], uav_pos_w[1], uav_pos_w[2], target_pos_w[0], target_pos_w[1],
                target_pos_w[2], tvx, tvy, tvz, self._prm, self._st,
            )  # fmt: skip
            return VelocitySetpoint((cx + w[0], cy + w[1], cz), (ax, ay, az), yaw, yaw_rate)
        cx, cy, cz, ax, ay, az, yaw, yaw_rate = self._update(
            uav_pos_w[0], uav_pos_w[1], uav_pos_w[2], target_pos_w[0], target_pos_w[1],
            target_pos_w[2], target_vel_w[0], target_vel_w[1], target_vel_w[2], self._prm,
            self._st,
        )  # fmt: skip
        return VelocitySetpoint((cx, cy, cz), (ax, ay, az), yaw, yaw_rate)


# Parameters (``prm``) and state (``st``) of :func:`guidance_update`, laid out from the
# parameters' fields (standoff_mj.kernel_layout).
PRM = Layout(
    "guidance parameters",
    Fields(
        "params",
        GuidanceParams,
        derived={"feedforward": "feedforward_analytic"},  # 1: analytic, 0: difference
        host={
            "speed": "v0 is state (st), set per vehicle by a fleet's phase coordinator",
            "wind": "the block's choice to fly the wind estimate (Python, update)",
            "wind_time_constant": "the rollout's low-pass of that estimate",
        },
    ),
)
(
    P_RADIUS, P_HEIGHT, P_KAPPA, P_DIRECTION, P_DIMENSION, P_ALTITUDE, P_ALT_GAIN, P_CLIMB_MAX,
    P_FF_DT, P_MARGIN, P_ANALYTIC,
) = PRM.offsets(
    "radius", "height", "kappa", "direction", "dimension", "altitude", "altitude_gain",
    "climb_rate_max", "feedforward_dt", "target_speed_margin", "feedforward_analytic",
)  # fmt: skip
P_SIZE = PRM.size
ST = Layout("guidance state", "yaw", "speed")  # the last yaw [rad], v0 [m/s]
S_YAW, S_SPEED = ST.offsets("yaw", "speed")
S_SIZE = ST.size


def guidance_update(
    ux: float, uy: float, uz: float, tx: float, ty: float, tz: float,
    tvx: float, tvy: float, tvz: float, prm: np.ndarray, st: np.ndarray,
) -> tuple[float, float, float, float, float, float, float, float]:  # fmt: skip
    """:meth:`GuidanceLaw.update` (a kernel): UAV position (ux, uy, uz) [m, world ENU],
    target estimate position (tx, ty, tz) [m] and velocity (tvx, tvy, tvz) [m/s]; ``prm``
    the ``P_*`` parameters, ``st`` the last yaw and v0 (updated). Returns the velocity
    command [m/s], its acceleration feed-forward [m/s^2], yaw [rad] and yaw rate [rad/s]."""
    rx, ry, rz = ux - tx, uy - ty, uz - tz
    vtx, vty, vtz = tvx, tvy, tvz
    dim = prm[P_DIMENSION]
    if dim == 2:
        vtz = 0.0
    v0 = st[S_SPEED]
    big_r, d, hgt, kap = prm[P_RADIUS], prm[P_DIRECTION], prm[P_HEIGHT], prm[P_KAPPA]
    vt = math.sqrt(vtx * vtx + vty * vty + vtz * vtz)
    vmax = prm[P_MARGIN] * v0
    if vt > vmax:  # a noisy estimate must not leave eq. (29) without a root
        s = vmax / vt
        vtx, vty, vtz = vtx * s, vty * s, vtz * s
    cx, cy, cz = corrected_command(rx, ry, rz, vtx, vty, vtz, big_r, v0, d, dim, hgt, kap)

    ax = ay = az = 0.0
    h = prm[P_FF_DT]
    if h > 0 and prm[P_ANALYTIC] != 0.0:
        ax, ay, az = corrected_command_acceleration(
            rx, ry, rz, vtx, vty, vtz, big_r, v0, d, dim, hgt, kap
        )
    elif h > 0:
        # Flow of the relative position under the command: d rel/dt = v_d - v_t. A
        # forward difference over h: relative error ~ h w / 2 (w = the command's turn
        # rate, <= 0.2 rad/s), 0.2 % at the default 20 ms, for one extra evaluation.
        wx, wy, wz = cx - vtx, cy - vty, cz - vtz
        fx, fy, fz = corrected_command(
            rx + h * wx, ry + h * wy, rz + h * wz, vtx, vty, vtz, big_r, v0, d, dim, hgt, kap
        )
        inv = 1.0 / h
        ax, ay, az = (fx - cx) * inv, (fy - cy) * inv, (fz - cz) * inv

    if dim == 2:
        # Constant altitude (section 4): hold it with a bounded proportional climb rate.
        lim = prm[P_CLIMB_MAX]
        cz = prm[P_ALT_GAIN] * (prm[P_ALTITUDE] - uz)
        cz = cz if cz > -lim else -lim  # min(lim, max(-lim, .)) with the builtins' semantics
        cz = cz if cz < lim else lim
        az = 0.0

    # Face the target; bearing rate of the line of sight as feed-forward.
    dx, dy = -rx, -ry
    d2 = dx * dx + dy * dy
    if d2 > 1.0:
        st[S_YAW] = math.atan2(dy, dx)
        dvx, dvy = tvx - cx, tvy - cy
        yaw_rate = (dx * dvy - dy * dvx) / d2
    else:
        yaw_rate = 0.0
    return cx, cy, cz, ax, ay, az, st[S_YAW], yaw_rate


@kernel_set
def compiled(numba) -> dict:
    """:func:`guidance_update` compiled by numba with its callees (:mod:`standoff_mj.
    guidance.command`'s eq. 29 and corrected command with its analytic feed-forward), once
    per process (:mod:`standoff_mj.jit`)."""
    f, v = numba.float64, numba.float64[:]
    t3 = numba.types.UniTuple(f, 3)
    return {
        speed_correction_root: numba.types.UniTuple(f, 2)(*(f,) * 7),
        corrected_command_acceleration: t3(*(f,) * 12),
        corrected_command: t3(*(f,) * 12),
        guidance_update: numba.types.UniTuple(f, 8)(*(f,) * 9, v, v),
    }
