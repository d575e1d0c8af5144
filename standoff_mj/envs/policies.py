"""Policies on the observations: the paper's guidance law for the ``velocity`` mode.

:class:`GuidancePolicy` is :class:`standoff_mj.guidance.law.GuidanceLaw` (eq. 26/33 with
the speed correction) evaluated on what the environment observes: the own position and the
target estimate carried to now (``target_position_w``, ``target_velocity_w``); never the
truth. Its velocity command is the action's velocity; the yaw the law wants (facing the
target) becomes a yaw rate: the law's bearing-rate feed-forward plus ``yaw_gain`` times
the heading error. Where the action has room for it (``velocity_feedforward=True``: 7
components), the law's acceleration feed-forward follows; without it the velocity loop
lags the turning command (tested: the same lag as our rollout with
``guidance.feedforward_dt = 0``).
"""

from __future__ import annotations

import numpy as np

from standoff_mj.frames import wrap_angle, yaw_from_quat
from standoff_mj.guidance.law import GuidanceLaw, GuidanceParams
from standoff_mj.validate import positive

__all__ = ["GuidancePolicy"]


class GuidancePolicy:
    """``policy(obs) -> action`` ``[vx, vy, vz, yaw_rate(, ax, ay, az)]`` [m/s, rad/s,
    m/s^2] for the velocity mode.

    params: the scenario's :class:`GuidanceParams`; low, high: the physical action bounds,
    4 or 7 components (the command is clipped into them); yaw_gain [1/s] > 0;
    normalized: return the action mapped onto [-1, 1] (the Gymnasium env's default action
    space, :func:`~standoff_mj.envs.actions.physical_to_normalized`). Call :meth:`reset` at
    each episode.
    """

    def __init__(
        self, params: GuidanceParams, low, high, yaw_gain: float = 1.0, normalized: bool = False
    ) -> None:
        positive("GuidancePolicy", "yaw_gain", yaw_gain)
        self.law = GuidanceLaw(params)
        self.low = np.asarray(low, dtype=np.float64)
        self.high = np.asarray(high, dtype=np.float64)
        self.yaw_gain = float(yaw_gain)
        self.normalized = bool(normalized)

    @classmethod
    def for_env(cls, env, yaw_gain: float = 1.0) -> GuidancePolicy:
        """The policy for a Gymnasium env's current episode (call after ``reset``), in the
        env's action space (normalised or physical)."""
        u = env.unwrapped
        if u.config.action_mode != "velocity":
            raise ValueError(f"GuidancePolicy flies the velocity mode, the env has "
                             f"{u.config.action_mode!r}")  # fmt: skip
        b = u.action_bounds
        return cls(u.scenario.guidance, b.low, b.high, yaw_gain, u.normalize_actions)

    def reset(self) -> None:
        """Forget the law's last yaw."""
        self.law.reset()

    def __call__(self, obs: dict) -> np.ndarray:
        """The action for one observation dict (:mod:`standoff_mj.envs.observations`)."""
        pos = tuple(obs["own_position_w"].tolist())
        sp = self.law.update(
            pos, tuple(obs["target_position_w"].tolist()), tuple(obs["target_velocity_w"].tolist())
        )
        yaw = yaw_from_quat(tuple(obs["own_quat_wb"].tolist()))
        yaw_rate = sp.yaw_rate_ff + self.yaw_gain * wrap_angle(sp.yaw - yaw)
        ff = sp.accel_ff_w if len(self.low) == 7 else ()
        a = np.array([*sp.velocity_w, yaw_rate, *ff], dtype=np.float64)
        a = np.clip(a, self.low, self.high)
        if self.normalized:  # actions.physical_to_normalized's map, on these bounds
            mid, half = 0.5 * (self.low + self.high), 0.5 * (self.high - self.low)
            return (a - mid) / half
        return a
