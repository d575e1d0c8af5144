"""Attitude loop: attitude setpoint -> body-rate setpoint (quaternion error, P control).

The error quaternion ``q_e = q^-1 * q_sp`` is expressed in the body frame; its
vector part times ``2 sign(w)`` is the small-angle rotation vector that takes the
current attitude to the setpoint along the shorter way. Yaw gets its own (lower)
gain, as in PX4's ``mc_att_control``, because yaw authority is small.
"""

from __future__ import annotations

import functools

import numpy as np

from standoff_mj.control.gains import AttitudeGains
from standoff_mj.control.inner_kernel import make_params
from standoff_mj.control.inner_kernel import rate_command as _kernel_rate_command
from standoff_mj.control.setpoints import AttitudeSetpoint, RateSetpoint
from standoff_mj.frames import Quat, Vec3


def attitude_error(q: Quat, q_sp: Quat) -> Vec3:
    """Rotation vector [rad], body FLU, from attitude ``q`` to ``q_sp`` (both wxyz)."""
    w, x, y, z = q[0], -q[1], -q[2], -q[3]  # conjugate of q
    sw, sx, sy, sz = q_sp
    ew = w * sw - x * sx - y * sy - z * sz
    ex = w * sx + x * sw + y * sz - z * sy
    ey = w * sy - x * sz + y * sw + z * sx
    ez = w * sz + x * sy - y * sx + z * sw
    s = 2.0 if ew >= 0.0 else -2.0
    return (s * ex, s * ey, s * ez)


def rate_command(quat_wb: Quat, quat_sp: Quat, yaw_rate_ff: float, g: AttitudeGains) -> Vec3:
    """Body-rate setpoint [rad/s, FLU]: P on the quaternion error, limited per axis.

    ``quat_wb``, ``quat_sp``: current and desired attitude (wxyz); ``yaw_rate_ff``:
    heading-rate feed-forward [rad/s]. The maths: :func:`standoff_mj.control.inner_kernel.
    rate_command` (the compiled inner loop's).
    """
    w, x, y, z = quat_wb
    sw, sx, sy, sz = quat_sp
    return _kernel_rate_command(w, x, y, z, sw, sx, sy, sz, yaw_rate_ff, _params(g))


@functools.lru_cache(maxsize=64)
def _params(g: AttitudeGains) -> np.ndarray:
    return make_params(g, None, (0.0, 0.0, 0.0), 1.0, None, 0.0)


class AttitudeController:
    """``update(quat_wb, setpoint) -> RateSetpoint`` (body FLU rates, rad/s)."""

    def __init__(self, gains: AttitudeGains) -> None:
        self.gains = gains
        self.reset()

    def reset(self) -> None:
        """Stateless; present for a uniform loop interface."""

    def update(self, quat_wb: Quat, sp: AttitudeSetpoint) -> RateSetpoint:
        """One attitude-loop step."""
        return RateSetpoint(
            rate_command(quat_wb, sp.quat_wb, sp.yaw_rate_ff, self.gains), sp.thrust
        )
