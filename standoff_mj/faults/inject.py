"""Faults injected around a vehicle's blocks, and the monitors that detect them.

Each fault is a wrapper of the block it breaks, put in place by ``build_rollout``'s
``wrap`` hook (:func:`fault_wraps`), active on ``start <= t < start + duration`` of the
vehicle's simulated time:

- ``motor_degraded`` / ``motor_failed``: :class:`MotorFault` around the flight controller
  scales what one rotor delivers (the command is the controller's, the thrust [N] is
  ``magnitude`` times it: a damaged propeller or a failing ESC).
- ``gnss_outage`` / ``gnss_degraded`` / ``gnss_spoofed``: :class:`FaultyReceiver` in place
  of the navigator's GNSS receiver: no fixes; the wandering bias and the white noise
  ``magnitude`` times larger; a position offset drifting east at ``magnitude`` [m/s] (and
  the velocity by as much, so the two stay consistent: a plausible spoof).
- ``imu_spike`` / ``imu_stuck`` / ``mag_disturbed``: :class:`FaultyImu` and
  :class:`FaultyMag` in place of the navigator's IMU and magnetometer: an offset on one
  gyro axis [rad/s]; that axis frozen at its value; a field offset on one axis [T].
- ``camera_blackout`` / ``camera_frozen``: :class:`CameraFault` around the camera: no
  detections; every detection carries the box of the last frame before the fault (the
  image is stale, the gimbal's pose is live).

Monitors (installed with any fault, so a run without faults is unchanged):

- :class:`ReceiverWatch` between the receiver and the navigator flags ``gnss_lost`` when
  no fix has come for three fix periods (PX4's EKF2 GPS timeout idea);
- :class:`FrozenImageMonitor` around the target estimator flags ``camera_frozen`` when a
  box repeats bit for bit twice (a live image's noise never repeats a box exactly) and
  keeps the repeated boxes out of the filter, which then coasts.

The flags are log columns (``fault_flags`` for the estimator side, ``nav_flags`` for the
navigator side; ``fleet_*`` with a fleet), so detection times are read from the log
(:mod:`standoff_mj.faults.score`).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np
from scipy.stats import chi2

from standoff_mj.faults.links import SILENT_AFTER_PERIODS, LinkCoordinator, LinkState, link_fleet
from standoff_mj.faults.spec import FailsafeSpec, FaultSpec
from standoff_mj.guidance.search import SEARCH, SearchGuidance
from standoff_mj.sensing.gnss import GnssFix
from standoff_mj.signals import VelocitySetpoint
from standoff_mj.world.wind import WindField

__all__ = [
    "MotorFault",
    "FaultyReceiver",
    "ReceiverWatch",
    "FaultyImu",
    "FaultyMag",
    "CameraFault",
    "FrozenImageMonitor",
    "NavigatorFlags",
    "GnssFailsafe",
    "fault_wraps",
    "FLAG_CAMERA_FROZEN",
    "FLAG_GNSS_LOST",
    "FLAG_GNSS_INCONSISTENT",
    "FLAG_MAG_INCONSISTENT",
]

FLAG_CAMERA_FROZEN = 1  # bit of fault_flags
FLAG_GNSS_LOST = 1  # bit of nav_flags
FLAG_GNSS_INCONSISTENT = 2  # bit of nav_flags
NIS_WINDOW = 10  # GNSS fixes (2 s at 5 Hz)
NIS_GATE = float(chi2.isf(1e-6, 6 * NIS_WINDOW))  # 120.3
FLAG_MAG_INCONSISTENT = 4  # bit of nav_flags
MAG_WINDOW = 25  # magnetometer fusions (1 s at 25 Hz)
MAG_GATE = float(chi2.isf(1e-6, 3 * MAG_WINDOW))
FROZEN_REPEATS = 2  # identical boxes in a row that say "frozen"
GNSS_TIMEOUT_PERIODS = 3.0  # fix periods without a fix that say "lost"


class _Delegate:
    """Passes every attribute it does not define to the wrapped block (``inner``)."""

    def __getattr__(self, name: str):
        if name == "bind_inner":  # a compiled inner path would bypass the wrapper
            raise AttributeError(name)
        return getattr(self.__dict__["inner"], name)


class MotorFault(_Delegate):
    """A :class:`standoff_mj.interfaces.FlightController` whose rotor ``fault.motor``
    delivers ``fault.level`` times its command [N] while a fault is active."""

    def __init__(self, inner, faults: Sequence[FaultSpec], clock: Callable[[], float]) -> None:
        self.inner, self.faults, self._clock = inner, tuple(faults), clock
        self.velocity_rate_hz = inner.velocity_rate_hz
        self.inner_rate_hz = inner.inner_rate_hz
        if hasattr(inner, "log_columns") and hasattr(inner, "log_row"):
            self.log_columns = inner.log_columns
            self.log_row = inner.log_row

    def reset(self, yaw: float) -> None:
        self.inner.reset(yaw)

    def update_velocity(self, state, setpoint):
        return self.inner.update_velocity(state, setpoint)

    def update_inner(self, quat_wb, rate_b):
        thrusts = self.inner.update_inner(quat_wb, rate_b)
        t = self._clock()
        out = None
        for f in self.faults:
            if f.active(t):
                out = list(thrusts) if out is None else out
                out[f.motor] *= f.level
        return thrusts if out is None else tuple(out)


class FaultyReceiver:
    """A GNSS receiver (``poll(t) -> GnssFix | None``) with the GNSS faults of its vehicle.

    inner: the healthy receiver (:class:`standoff_mj.sensing.gnss.Gnss`); rng: the extra
    noise of ``gnss_degraded`` (its own stream)."""

    def __init__(self, inner, faults: Sequence[FaultSpec], rng: np.random.Generator) -> None:
        self.inner, self.faults, self._rng = inner, tuple(faults), rng
        self.rate_hz = inner.rate_hz
        self.spec = inner.spec

    def __getattr__(self, name: str):
        return getattr(self.__dict__["inner"], name)

    def reset(self) -> None:
        if hasattr(self.inner, "reset"):
            self.inner.reset()

    def poll(self, t: float) -> GnssFix | None:
        fix = self.inner.poll(t)  # the receiver runs on (its own noise stream unchanged)
        if fix is None:
            return None
        p, v = np.array(fix.position_w), np.array(fix.velocity_w)
        sp = self.spec
        for f in self.faults:
            if not f.active(fix.t_fix):
                continue
            if f.kind == "gnss_outage":
                return None
            if f.kind == "gnss_degraded":
                k = f.level - 1.0  # the bias and the noise, k + 1 times as large
                sig = np.array([sp.horizontal_noise_m, sp.horizontal_noise_m, sp.vertical_noise_m])
                p = p + k * np.asarray(self.inner.bias) + k * sig * self._rng.standard_normal(3)
                v = v + k * sp.velocity_noise_m_s * self._rng.standard_normal(3)
            elif f.kind == "gnss_spoofed":
                p = p + np.array([f.level * (fix.t_fix - f.start), 0.0, 0.0])
                v = v + np.array([f.level, 0.0, 0.0])
        return dataclasses.replace(fix, position_w=tuple(p.tolist()), velocity_w=tuple(v.tolist()))


class FaultyImu:
    """The navigator's IMU (``read() -> (rate [rad/s], specific force [m/s^2])``, body
    FLU) with ``imu_spike`` (an offset on one gyro axis) and ``imu_stuck`` (that axis keeps
    the value it had when the fault began)."""

    def __init__(self, inner, faults: Sequence[FaultSpec], clock: Callable[[], float]) -> None:
        self.inner, self.faults, self._clock = inner, tuple(faults), clock
        self._stuck: dict[int, float] = {}

    def __getattr__(self, name: str):
        return getattr(self.__dict__["inner"], name)

    def read(self):
        w, f = self.inner.read()
        t = self._clock()
        w = list(w)
        for k, flt in enumerate(self.faults):
            if not flt.active(t):
                self._stuck.pop(k, None)
                continue
            if flt.kind == "imu_spike":
                w[flt.axis] += flt.level
            else:  # imu_stuck
                w[flt.axis] = self._stuck.setdefault(k, w[flt.axis])
        return tuple(w), f


class FaultyMag:
    """The navigator's magnetometer (``read() -> field [T]``, body FLU) with
    ``mag_disturbed``: an offset on one axis (a motor current's field, a steel structure)."""

    def __init__(self, inner, faults: Sequence[FaultSpec], clock: Callable[[], float]) -> None:
        self.inner, self.faults, self._clock = inner, tuple(faults), clock

    def __getattr__(self, name: str):
        return getattr(self.__dict__["inner"], name)

    def read(self):
        m = list(self.inner.read())
        t = self._clock()
        for flt in self.faults:
            if flt.active(t):
                m[flt.axis] += flt.level
        return tuple(m)


class ReceiverWatch:
    """The navigator's side of its receiver: passes fixes through and flags ``lost`` when
    none has come for :data:`GNSS_TIMEOUT_PERIODS` fix periods (``lost_since`` [s])."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.rate_hz = inner.rate_hz
        self.spec = inner.spec
        self._timeout = GNSS_TIMEOUT_PERIODS / inner.rate_hz + inner.spec.latency_s
        self._last = 0.0
        self.lost = False
        self.lost_since: float | None = None
        self.distrusted = False  # set by the consistency test: no fix passes any more

    def __getattr__(self, name: str):
        return getattr(self.__dict__["inner"], name)

    def poll(self, t: float) -> GnssFix | None:
        fix = self.inner.poll(t)
        if self.distrusted:
            fix = None  # a receiver found lying is not believed again in this run
        if fix is not None:
            self._last = t
            self.lost = False
        elif not self.lost and t - self._last > self._timeout:
            self.lost, self.lost_since = True, t
        return fix


class _StuckGimbal:
    """A gimbal (:class:`standoff_mj.sensing.camera.Gimbal`) whose ``point`` does nothing
    while ``stuck``: pan and tilt keep the values they had (the stabilisation still holds
    them in the world frame: a seized pointing drive, not a lost stabiliser)."""

    def __init__(self, inner) -> None:
        self.__dict__["inner"] = inner
        self.__dict__["stuck"] = False

    def __getattr__(self, name: str):
        return getattr(self.__dict__["inner"], name)

    def __setattr__(self, name: str, value) -> None:
        if name == "stuck":
            self.__dict__["stuck"] = value
        else:
            setattr(self.__dict__["inner"], name, value)

    def point(self, mount_pos_w, aim_w, dt=None) -> None:
        if not self.__dict__["stuck"]:
            self.__dict__["inner"].point(mount_pos_w, aim_w, dt)


class CameraFault(_Delegate):
    """A :class:`standoff_mj.interfaces.Sensor` with the camera and gimbal faults of its
    vehicle."""

    def __init__(self, inner, faults: Sequence[FaultSpec]) -> None:
        self.inner, self.faults = inner, tuple(faults)
        self.rate_hz = inner.rate_hz
        if hasattr(inner, "log_columns") and hasattr(inner, "log_row"):
            self.log_columns = inner.log_columns
            self.log_row = inner.log_row
        self._frozen = None
        self._gimbal = None
        if any(f.kind == "gimbal_stuck" for f in self.faults):
            if not hasattr(inner, "gimbal"):
                raise ValueError(f"gimbal_stuck: {type(inner).__name__} has no gimbal")
            self._gimbal = inner.gimbal = _StuckGimbal(inner.gimbal)

    def reset(self) -> None:
        self.inner.reset()
        self._frozen = None

    def capture(self, t, vehicle, aim_w, target_center_w):
        if self._gimbal is not None:
            self._gimbal.stuck = any(f.kind == "gimbal_stuck" and f.active(t) for f in self.faults)
        det = self.inner.capture(t, vehicle, aim_w, target_center_w)
        if det is None:
            return None
        for f in self.faults:
            if f.active(det.t_capture):
                if f.kind == "camera_blackout":
                    return None
                if f.kind == "camera_frozen":
                    if self._frozen is None:
                        self._frozen = det  # the last frame the camera took
                    # The stale image's box, with the gimbal's live pose.
                    fz = self._frozen
                    return dataclasses.replace(det, u_px=fz.u_px, v_px=fz.v_px,
                                               size_px=fz.size_px, others=())  # fmt: skip
        self._frozen = None  # no freeze now: the next one freezes its own last frame
        return det


class FrozenImageMonitor(_Delegate):
    """A :class:`standoff_mj.interfaces.Estimator` around ``inner`` that refuses a box
    repeated bit for bit :data:`FROZEN_REPEATS` times in a row and flags the camera frozen
    (``frozen_since`` [s]); the flag clears at the first fresh box."""

    log_columns_own = {"fault_flags": ()}

    def __init__(self, inner) -> None:
        self.inner = inner
        self.rate_hz = getattr(inner, "rate_hz", None)
        # The inner block's columns only where it declares them (the EKF has a log_row
        # but declares its columns only with ekf.log_covariance).
        own_cols = hasattr(inner, "log_columns") and hasattr(inner, "log_row")
        cols = dict(inner.log_columns) if own_cols else {}
        cols.update(self.log_columns_own)
        self.log_columns = cols
        self._inner_row = inner.log_row if own_cols else None
        self.reset_monitor()

    def reset_monitor(self) -> None:
        self._last: tuple[float, float, float] | None = None
        self._repeats = 0
        self.frozen = False
        self.frozen_since: float | None = None

    def reset(self) -> None:
        self.inner.reset()
        self.reset_monitor()

    def predict(self, t: float) -> None:
        self.inner.predict(t)

    def estimate(self):
        return self.inner.estimate()

    def update(self, detection) -> bool:
        box = (detection.u_px, detection.v_px, detection.size_px)
        if box == self._last:
            self._repeats += 1
        else:
            self._repeats, self._last, self.frozen = 0, box, False
        if self._repeats >= FROZEN_REPEATS - 1:
            if not self.frozen:
                self.frozen, self.frozen_since = True, detection.t_capture
            return False  # a stale image: the filter coasts
        return self.inner.update(detection)

    def log_row(self, t: float) -> tuple:
        own = (float(FLAG_CAMERA_FROZEN if self.frozen else 0),)
        return (self._inner_row(t) + own) if self._inner_row is not None else own


class NavigatorFlags(_Delegate):
    """A :class:`standoff_mj.interfaces.Navigator` around ``inner`` (whose receiver is a
    :class:`ReceiverWatch`) adding the log column ``nav_flags``: bit 0 GNSS lost; bit 1
    GNSS inconsistent with the INS, the sum of the last :data:`NIS_WINDOW` fixes'
    normalised innovations (6 dof each, the navigator's ``last_gnss_nis``) above
    :data:`NIS_GATE` (chi2 of 6 * NIS_WINDOW dof at 1e-6: one false alarm in a million
    windows of a consistent filter). Once inconsistent, the receiver is distrusted for the
    rest of the run: no further fix is fused, so the navigator coasts on the INS, the "lost"
    flag follows after the watch's timeout, and the GNSS failsafe takes over from there."""

    def __init__(self, inner, watch: ReceiverWatch) -> None:
        self.inner, self.watch = inner, watch
        self.rate_hz = inner.rate_hz
        cols = dict(inner.log_columns) if hasattr(inner, "log_columns") else {}
        cols["nav_flags"] = ()
        self.log_columns = cols
        self._nis: deque = deque(maxlen=NIS_WINDOW)
        self._seen = 0
        self.inconsistent = False
        self.inconsistent_since: float | None = None
        self._mag_nis: deque = deque(maxlen=MAG_WINDOW)
        self._mag_seen = 0
        self.mag_inconsistent = False
        self.mag_inconsistent_since: float | None = None

    def reset(self, initial) -> None:
        self.inner.reset(initial)
        self._nis.clear()
        self._seen, self.inconsistent, self.inconsistent_since = 0, False, None
        self._mag_nis.clear()
        self._mag_seen, self.mag_inconsistent, self.mag_inconsistent_since = 0, False, None

    def update(self, t: float) -> None:
        self.inner.update(t)
        n = getattr(self.inner, "n_gnss", None)
        if n is not None and n != self._seen:
            self._seen = n
            self._nis.append(self.inner.last_gnss_nis)
            bad = len(self._nis) == NIS_WINDOW and sum(self._nis) > NIS_GATE
            if bad and not self.inconsistent:
                self.inconsistent, self.inconsistent_since = True, t
                self.watch.distrusted = True  # from now on the INS coasts: "lost" follows
        m = getattr(self.inner, "n_mag", None)
        if m is not None and m != self._mag_seen:
            self._mag_seen = m
            self._mag_nis.append(self.inner.last_mag_nis)
            bad = len(self._mag_nis) == MAG_WINDOW and sum(self._mag_nis) > MAG_GATE
            if bad and not self.mag_inconsistent:  # flagged only: the heading needs it
                self.mag_inconsistent, self.mag_inconsistent_since = True, t

    def estimate(self):
        return self.inner.estimate()

    def log_row(self, t: float) -> tuple:
        flags = (
            (FLAG_GNSS_LOST if self.watch.lost else 0)
            | (FLAG_GNSS_INCONSISTENT if self.inconsistent else 0)
            | (FLAG_MAG_INCONSISTENT if self.mag_inconsistent else 0)
        )
        return self.inner.log_row(t) + (float(flags),)


FAILSAFE_NONE, FAILSAFE_HOLD, FAILSAFE_LAND = 0, 1, 2  # the ``failsafe`` log column


class _FailsafeGuidance(_Delegate):
    """What the failsafes around a :class:`standoff_mj.interfaces.Guidance` share: the
    inner guidance's log columns plus the failsafe's own ``COLUMN`` (its ``mode``), its
    ``events`` ((t [s], text)), the phase coordinator's ``speed`` passed to the mission's
    law, ``reset`` (the inner's and the failsafe's own ``reset_failsafe``)."""

    COLUMN = ""

    def _wrap(self, inner, clock: Callable[[], float]) -> None:
        self.inner, self._clock = inner, clock
        self.rate_hz = getattr(inner, "rate_hz", None)
        own = hasattr(inner, "log_columns") and hasattr(inner, "log_row")
        self.log_columns = {**(inner.log_columns if own else {}), self.COLUMN: ()}
        self._inner_row = inner.log_row if own else None
        self.reset_failsafe()

    def reset_failsafe(self) -> None:
        self.mode = 0
        self.events: list[tuple[float, str]] = []
        self._z_hold = 0.0
        self._yaw = 0.0

    @property
    def speed(self) -> float:
        return self.inner.speed

    @speed.setter
    def speed(self, v0: float) -> None:  # the phase coordinator's, to the mission's law
        self.inner.speed = v0

    def reset(self) -> None:
        self.inner.reset()
        self.reset_failsafe()

    def log_row(self, t: float) -> tuple:
        own = (float(self.mode),)
        return (self._inner_row(t) + own) if self._inner_row is not None else own


class GnssFailsafe(_FailsafeGuidance):
    """A :class:`standoff_mj.interfaces.Guidance` around the mission's ``inner`` guidance:
    while the GNSS is lost (``watch``, a :class:`ReceiverWatch`) the vehicle flies on as
    before (coasting on the INS) for ``spec.gnss_hold_after_s``, then holds (zero ground
    velocity, the altitude it had), then after ``spec.gnss_land_after_s`` lands where it is
    at ``spec.land_speed`` (PX4's order). Back to the mission if the fixes return before
    the landing; a landing is never undone. ``mode`` (log column ``failsafe``: 0 none,
    1 hold, 2 land), ``events`` ((t [s], text)); ``may_touch_ground`` while landing."""

    COLUMN = "failsafe"
    ALTITUDE_GAIN = 1.0  # [1/s] hold's altitude P term (the 2-D guidance's altitude_gain)

    def __init__(self, inner, watch: ReceiverWatch, spec, clock: Callable[[], float]) -> None:
        self.watch, self.spec = watch, spec
        self._wrap(inner, clock)

    @property
    def may_touch_ground(self) -> bool:
        return self.mode == FAILSAFE_LAND

    def update(self, uav_pos_w, target_pos_w, target_vel_w):

        t = self._clock()
        w, sp = self.watch, self.spec
        lost_for = t - w.lost_since if w.lost and w.lost_since is not None else 0.0
        if self.mode != FAILSAFE_LAND:
            if lost_for >= sp.gnss_land_after_s:
                self.mode = FAILSAFE_LAND
                self.events.append((t, f"land: GNSS lost for {lost_for:.1f} s"))
            elif lost_for >= sp.gnss_hold_after_s and self.mode == FAILSAFE_NONE:
                self.mode, self._z_hold = FAILSAFE_HOLD, uav_pos_w[2]
                self.events.append((t, f"hold: GNSS lost for {lost_for:.1f} s"))
            elif lost_for == 0.0 and self.mode == FAILSAFE_HOLD:
                self.mode = FAILSAFE_NONE
                self.events.append((t, "mission: GNSS back"))
        if self.mode == FAILSAFE_NONE:
            out = self.inner.update(uav_pos_w, target_pos_w, target_vel_w)
            self._yaw = out.yaw
            return out
        if self.mode == FAILSAFE_HOLD:
            vz = self.ALTITUDE_GAIN * (self._z_hold - uav_pos_w[2])
            return VelocitySetpoint((0.0, 0.0, vz), yaw=self._yaw)
        return VelocitySetpoint((0.0, 0.0, -sp.land_speed), yaw=self._yaw)


MOTOR_MONITOR_HZ = 50.0  # [Hz] the allocation residual's rate
GUST_RATE_HZ = 50.0  # [Hz] the gust's update (a 1-cosine of seconds: 50 samples a second)
# The battery's and the search's failsafe columns: 0 none, FAILSAFE_WARN, FAILSAFE_RETURN,
# FAILSAFE_LAND (2, as the GNSS failsafe's).
FAILSAFE_WARN, FAILSAFE_RETURN = 1, 3


class BatteryFault(_Delegate):
    """The world block ``rotors`` (a :class:`standoff_mj.world.rotors.RotorSpeedModel` with
    the power train) whose pack drops to the state of charge ``fault.level`` at
    ``fault.start`` (a cell gone, a pack not charged: the charge is gone, the voltage
    follows), once, before the rotors' interval update of that tick. Its log columns are
    the rotor model's (a fleet's columns stack)."""

    def __init__(self, rotors, faults: Sequence[FaultSpec]) -> None:
        self.inner, self.faults = rotors, tuple(faults)
        self.rate_hz = rotors.rate_hz
        self.log_columns = rotors.log_columns
        self.log_row = rotors.log_row
        self._done: set[int] = set()

    def reset(self) -> None:
        self.inner.reset()
        self._done = set()

    def update(self, t: float) -> None:
        for k, f in enumerate(self.faults):
            if k not in self._done and t >= f.start:
                self._done.add(k)
                soc = self.inner.battery["soc"]
                self.inner.set_state_of_charge(min(soc, f.level))
        self.inner.update(t)


class GustFault:
    """World block: a ``wind_gust`` on top of whatever sets ``option/wind`` (a steady wind
    set once, or a :class:`standoff_mj.world.wind.WindField` before it in the tick): a
    1-cosine gust of peak ``fault.level`` [m/s] along world axis ``fault.axis`` (0 east,
    1 north, 2 up) over ``fault.duration`` (MIL-HDBK-1797's discrete gust shape). The wind
    is one field here, so a gust hits every vehicle (``vehicle`` -1 or 0)."""

    def __init__(self, sim, faults: Sequence[FaultSpec], rate_hz: float) -> None:
        self.faults = tuple(faults)
        self._wind = sim.model.opt.wind
        self.rate_hz = float(rate_hz)
        self.reset()

    def reset(self) -> None:
        self._applied = np.zeros(3)
        self._written: np.ndarray | None = None

    def gust_w(self, t: float) -> np.ndarray:
        """The gust's wind at ``t`` [m/s, world ENU]."""
        g = np.zeros(3)
        for f in self.faults:
            if f.active(t):
                g[f.axis] += (
                    0.5 * f.level * (1.0 - math.cos(2.0 * math.pi * (t - f.start) / f.duration))
                )
        return g

    def update(self, t: float) -> None:
        w = self._wind
        # Nobody wrote the wind since our last write: take our gust back off it first.
        base = (
            w - self._applied
            if self._written is not None and np.array_equal(w, self._written)
            else w.copy()
        )
        self._applied = self.gust_w(t)
        w[:] = base + self._applied
        self._written = w.copy()


class _ReturnOrLand(_FailsafeGuidance):
    """A :class:`standoff_mj.interfaces.Guidance` around ``inner`` that, once a subclass's
    ``_level`` says so, returns to the launch point (the first position guidance saw) at
    ``spec.return_speed`` at the altitude it had and lands there, or lands where it is
    (:class:`standoff_mj.faults.spec.FailsafeSpec`). Landing descends at ``descent_speed``
    above ``land_altitude`` [m above the ground plane], ``land_speed`` below. ``mode`` (the
    log column ``COLUMN``: 0 none, 1 warn, 3 return, 2 land; levels only rise), ``events``
    ((t [s], text)); ``may_touch_ground`` while landing."""

    POSITION_GAIN = 0.5  # [1/s] horizontal P term towards the return / landing point
    ALTITUDE_GAIN = 1.0  # [1/s] the return's altitude hold
    ARRIVED_M = 1.0  # [m] the return is over the launch point: land

    def __init__(self, inner, spec, clock: Callable[[], float]) -> None:
        self.spec = spec
        self._wrap(inner, clock)

    def reset_failsafe(self) -> None:
        super().reset_failsafe()
        self.home: tuple[float, float] | None = None
        self._goal: tuple[float, float] = (0.0, 0.0)

    @property
    def may_touch_ground(self) -> bool:
        return self.mode == FAILSAFE_LAND or bool(getattr(self.inner, "may_touch_ground", False))

    def _level(self, t: float, uav_pos_w) -> None:
        """Raise ``mode`` (with an event) where the trigger says so."""

    def _land_here(self, t: float, uav_pos_w, why: str) -> None:
        self.mode, self._goal = FAILSAFE_LAND, (uav_pos_w[0], uav_pos_w[1])
        self.events.append((t, f"land: {why}"))

    def _return(self, t: float, uav_pos_w, why: str) -> None:
        self.mode, self._goal, self._z_hold = FAILSAFE_RETURN, self.home, uav_pos_w[2]
        self.events.append((t, f"return: {why}"))

    def update(self, uav_pos_w, target_pos_w, target_vel_w):

        t = self._clock()
        if self.home is None:
            self.home = (uav_pos_w[0], uav_pos_w[1])
        if self.mode != FAILSAFE_LAND:
            self._level(t, uav_pos_w)
        if self.mode in (0, FAILSAFE_WARN):
            out = self.inner.update(uav_pos_w, target_pos_w, target_vel_w)
            self._yaw = out.yaw
            return out
        dx, dy = self._goal[0] - uav_pos_w[0], self._goal[1] - uav_pos_w[1]
        dist = math.hypot(dx, dy)
        sp = self.spec
        v = min(sp.return_speed, self.POSITION_GAIN * dist)
        vx, vy = (v * dx / dist, v * dy / dist) if dist > 1e-9 else (0.0, 0.0)
        if self.mode == FAILSAFE_RETURN:
            if dist <= self.ARRIVED_M:
                self.mode = FAILSAFE_LAND
                self.events.append((t, "land: over the launch point"))
            else:
                vz = self.ALTITUDE_GAIN * (self._z_hold - uav_pos_w[2])
                return VelocitySetpoint((vx, vy, vz), yaw=self._yaw)
        vz = -(sp.descent_speed if uav_pos_w[2] > sp.land_altitude else sp.land_speed)
        return VelocitySetpoint((vx, vy, vz), yaw=self._yaw)


class BatteryFailsafe(_ReturnOrLand):
    """:class:`_ReturnOrLand` on the flight controller's state-of-charge estimate
    (``battery()`` -> the rotor model's ``battery`` dict, or None) with PX4's levels
    (``spec``): below ``battery_low`` warn; below ``battery_critical`` return to launch and
    land; below ``battery_emergency`` land where it is (PX4 latches them: the voltage
    recovers when the load drops). Log column ``battery_failsafe``."""

    COLUMN = "battery_failsafe"

    def __init__(self, inner, battery: Callable[[], dict | None], spec,
                 clock: Callable[[], float]) -> None:  # fmt: skip
        self._battery = battery
        super().__init__(inner, spec, clock)

    def _level(self, t: float, uav_pos_w) -> None:
        b = self._battery()
        if b is None:
            return
        soc, sp = b["soc_estimate"], self.spec
        if soc <= sp.battery_emergency:
            self._land_here(t, uav_pos_w, f"battery at {soc:.1%} (emergency)")
        elif soc <= sp.battery_critical and self.mode != FAILSAFE_RETURN:
            self._return(t, uav_pos_w, f"battery at {soc:.1%} (critical)")
        elif soc <= sp.battery_low and self.mode == 0:
            self.mode = FAILSAFE_WARN
            self.events.append((t, f"warn: battery at {soc:.1%} (low)"))


class TargetLostFailsafe(_ReturnOrLand):
    """:class:`_ReturnOrLand` on the search (``search``, a
    :class:`standoff_mj.guidance.search.SearchGuidance`): searching for longer than
    ``spec.search_budget_s`` [s], it returns to launch and lands (``spec.target_lost_action
    = "return"``) or lands where it is (``"land"``). Log column ``search_failsafe``."""

    COLUMN = "search_failsafe"

    def __init__(self, inner, search, spec, clock: Callable[[], float]) -> None:
        self._search = search
        super().__init__(inner, spec, clock)

    def _level(self, t: float, uav_pos_w) -> None:
        s, sp = self._search, self.spec
        if self.mode == 0 and s.phase == SEARCH and s.elapsed >= sp.search_budget_s:
            why = f"target lost: searched {s.elapsed:.1f} s"
            if sp.target_lost_action == "land":
                self._land_here(t, uav_pos_w, why)
            else:
                self._return(t, uav_pos_w, why)


class LandDisarm(_Delegate):
    """A :class:`standoff_mj.interfaces.FlightController` around ``inner`` that disarms (zero
    thrust [N], latched) once a failsafe landing has touched down, as PX4's land detector
    and ``COM_DISARM_LAND`` do: while ``landing()`` is true, a descent commanded and the
    (estimated) vertical speed under ``STILL_M_S`` for ``DISARM_AFTER_S``. Without it the
    loops keep fighting the ground contact. ``disarmed``, ``disarmed_at`` [s]."""

    STILL_M_S = 0.2  # [m/s]
    DISARM_AFTER_S = 2.0  # [s] PX4 COM_DISARM_LAND

    def __init__(self, inner, landing: Callable[[], bool], sim) -> None:
        self.inner, self._landing, self._sim = inner, landing, sim
        self.velocity_rate_hz = inner.velocity_rate_hz
        self.inner_rate_hz = inner.inner_rate_hz
        if hasattr(inner, "log_columns") and hasattr(inner, "log_row"):
            self.log_columns = inner.log_columns
            self._inner_row = inner.log_row
            # The cascade's rotor_cmd: what reaches the rotors, zero once disarmed.
            self._zeros = (0.0,) * 4 if list(inner.log_columns) == ["rotor_cmd"] else None
        self.disarmed, self.disarmed_at, self._down_since = False, None, None
        self.events: list[tuple[float, str]] = []

    def log_row(self, t: float) -> tuple:
        if self.disarmed and self._zeros is not None:
            return self._zeros
        return self._inner_row(t)

    def reset(self, yaw: float) -> None:
        self.inner.reset(yaw)
        self.disarmed, self.disarmed_at, self._down_since = False, None, None
        self.events: list[tuple[float, str]] = []

    def terminate(self, t: float, why: str) -> None:
        """Flight termination: every motor cut now (latched), ``why`` logged."""
        if not self.disarmed:
            self.disarmed = True
            self.events.append((t, f"terminate: {why}"))

    def bind_inner(self, quat_wb, rate_b, out, kt):
        """The wrapped controller's compiled inner tick, then the rotors' ``ctrl`` zeroed once
        disarmed; None where it has no fast path."""
        bind = getattr(self.inner, "bind_inner", None)
        tick = bind(quat_wb, rate_b, out, kt) if bind is not None else None
        if tick is None:
            return None
        me = self

        def switched() -> None:
            tick()
            if me.disarmed:
                out[:] = 0.0

        return switched

    def update_velocity(self, state, setpoint):
        if not self.disarmed and self._landing():
            t = self._sim.data.time
            # PX4's land detector: not the altitude (a baro's metres of error), but a
            # descent commanded and no vertical motion.
            if setpoint.velocity_w[2] < 0.0 and abs(state.velocity_w[2]) < self.STILL_M_S:
                self._down_since = t if self._down_since is None else self._down_since
                if t - self._down_since >= self.DISARM_AFTER_S:
                    self.disarmed, self.disarmed_at = True, t
            else:
                self._down_since = None
        return self.inner.update_velocity(state, setpoint)

    def update_inner(self, quat_wb, rate_b):
        thrusts = self.inner.update_inner(quat_wb, rate_b)
        return (0.0, 0.0, 0.0, 0.0) if self.disarmed else thrusts


class MotorMonitor:
    """World block: the allocation residual of every vehicle (motor faults).

    At ``rate_hz`` it compares the roll and pitch torque the body shows, ``J w' + w x J w``
    (``w`` the rate gyro's signal, here the true body rate, differenced over the period),
    with the torque the flight controller's rotor commands should give through the
    MJCF's allocation (``sim.allocation`` rows 1-2); the difference, low-passed over
    ``TAU_S``, is the residual [N m]. Over ``THRESHOLD_NM`` the vehicle's motor fault flag
    is set (latched). Which rotor: a loss on rotor m and a gain on the one opposite give the
    same torque, so of the pair the residual points to, the one with the higher command
    (the rate loop pushes a weak rotor up). Log columns ``motor_residual`` [N m] and
    ``motor_fault`` (0: none, 1 + m: rotor m suspected) per vehicle (``fleet_`` with a
    vehicle axis in a fleet).

    ``commands``: per vehicle, ``(t) -> rotor commands [N]`` or None (no monitor).
    ``terminate``: per vehicle, ``(t, why)``: called once when the named rotor has lost
    ``FAILED_FRACTION`` of its command (a failed motor: flight termination), or None."""

    TAU_S = 0.5  # [s] residual low-pass: the 30 ms motor lag and rotor transients average out
    # [N m]: 2x the worst fault-free residual measured (0.20 N m in moderate turbulence and
    # on the rotor-speed model, whose rotor drag and inflow moments it leaves out; 0.018
    # N m on the force-lag model in still air); a 40 % loss on one rotor in hover gives
    # ~0.5 N m, measured 0.9 on fault-motor-degraded (the rate loop raises its command).
    THRESHOLD_NM = 0.4

    FAILED_FRACTION = 0.8  # the named rotor's lost share of its command: "failed"

    def __init__(self, sims, commands, rate_hz: float, terminate=None) -> None:
        self.sims, self.commands = list(sims), list(commands)
        self._terminate = terminate  # per vehicle: (t, why) -> None, or None
        self.rate_hz = float(rate_hz)
        n = len(self.sims)
        self._n = n
        self.log_columns = ({"motor_residual": (), "motor_fault": ()} if n == 1 else
                            {"fleet_motor_residual": (n,), "fleet_motor_fault": (n,)})  # fmt: skip
        self._j = [np.asarray(sm.inertia_b, dtype=float) for sm in self.sims]
        self._b = [np.asarray(sm.allocation[1:3], dtype=float) for sm in self.sims]
        self.reset()

    def reset(self) -> None:
        n = self._n
        self._prev: list[np.ndarray | None] = [None] * n
        self._res = [np.zeros(2) for _ in range(n)]
        self._uf: list[np.ndarray | None] = [None] * n
        self.fault = [0] * n
        self.detected_at: list[float | None] = [None] * n
        self._failed = [False] * n

    def update(self, t: float) -> None:
        dt = 1.0 / self.rate_hz
        a = dt / self.TAU_S
        for i, sm in enumerate(self.sims):
            cmd = self.commands[i]
            if cmd is None:
                continue
            w = np.asarray(sm.state().rate_b, dtype=float)
            prev, self._prev[i] = self._prev[i], w
            if prev is None:
                continue
            j = self._j[i]
            tau = j * (w - prev) / dt + np.cross(w, j * w)
            u = np.asarray(cmd(t)[:4], dtype=float)
            if self._uf[i] is None:
                self._uf[i] = u.copy()
            r = tau[:2] - self._b[i] @ u
            self._res[i] += a * (r - self._res[i])
            self._uf[i] += a * (u - self._uf[i])  # the commands through the same filter
            if self.fault[i] == 0 and np.linalg.norm(self._res[i]) > self.THRESHOLD_NM:
                # The pair whose lost thrust explains the residual: r = -dT_m B[:, m].
                b = self._b[i]
                loss = -(self._res[i] @ b) / np.einsum("ij,ij->j", b, b)
                m = int(np.argmax(loss))
                opposite = int(np.argmin(loss))
                m = m if u[m] >= u[opposite] else opposite
                self.fault[i], self.detected_at[i] = 1 + m, t
            m = self.fault[i] - 1
            if m >= 0 and self._terminate is not None and not self._failed[i]:
                # The named rotor's lost thrust against its command, both filtered alike:
                # ~1 for a stopped rotor, ~0.4 for a 60 % one.
                b = self._b[i][:, m]
                lost = -(self._res[i] @ b) / (b @ b) / max(self._uf[i][m], 1e-6)
                if lost >= self.FAILED_FRACTION:
                    self._failed[i] = True
                    self._terminate[i](t, f"rotor {m} failed ({lost:.0%} of its thrust lost)")

    def log_row(self, t: float) -> tuple:
        res = [float(np.linalg.norm(r)) for r in self._res]
        return (*res, *(float(x) for x in self.fault))


class _NavigatorFlagsWithForce(NavigatorFlags):
    """:class:`NavigatorFlags` of a navigator whose type has ``specific_force_b`` (the wind
    observer looks for it on the type, so the wrapper's type must have it too)."""

    @property
    def specific_force_b(self):
        return self.inner.specific_force_b


def fault_wraps(
    faults: Sequence[FaultSpec],
    rng: np.random.Generator,
    n: int,
    failsafe=None,
    battery: bool = False,
    comm_rate_hz: float = 10.0,
) -> dict:
    """``build_rollout``'s ``wrap`` for ``faults`` on ``n`` vehicles: per vehicle, the
    wrappers its faults need and the monitors (every vehicle gets the monitors, so a
    fleet's columns stack). ``rng``: the faults' own stream (a child per vehicle);
    ``battery``: the vehicles fly the power train (a battery failsafe on each);
    ``comm_rate_hz``: the fleet's broadcast rate (a link fault's message age,
    :mod:`standoff_mj.faults.links`)."""
    rngs = rng.spawn(n)
    (link_rng,) = rng.spawn(1)  # after the vehicles' (a link fault's losses)
    watches: dict[int, ReceiverWatch] = {}
    packs: dict[int, object] = {}  # vehicle -> its rotor model (the world wrap fills it)
    failsafes: dict[int, list] = {}  # vehicle -> its failsafe guidance blocks
    sims: list = []  # per vehicle, in order: its Simulation and rotor-command source
    commands: list = []
    disarms: list = []  # per vehicle: its LandDisarm (flight termination)
    if failsafe is None:
        failsafe = FailsafeSpec()

    def mine(i: int, prefix: str) -> list[FaultSpec]:
        return [f for f in faults if f.hits(i) and f.kind.startswith(prefix)]

    def controller(i, block, sim):
        # The monitor reads the flight controller's own commands (its rotor_cmd column,
        # before a motor fault scales what the rotor delivers).
        cols = list(getattr(block, "log_columns", {}))
        sims.append(sim)
        commands.append(block.log_row if cols[:1] == ["rotor_cmd"] else None)
        fs = mine(i, "motor")
        block = MotorFault(block, fs, lambda d=sim.data: d.time) if fs else block
        landing = lambda i=i: any(g.mode == FAILSAFE_LAND for g in failsafes.get(i, ()))  # noqa: E731
        disarm = LandDisarm(block, landing, sim)
        disarms.append(disarm)
        return disarm

    def sensor(i, block, sim):
        fs = mine(i, "camera") + mine(i, "gimbal")
        return CameraFault(block, fs) if fs and block is not None else block

    def estimator(i, block, sim):
        return FrozenImageMonitor(block)

    def navigator(i, block, sim):
        if block is None or not hasattr(block, "gnss"):
            return block
        clock = lambda d=sim.data: d.time  # noqa: E731
        if mine(i, "imu"):
            block.imu = FaultyImu(block.imu, mine(i, "imu"), clock)
        if mine(i, "mag"):
            block.mag = FaultyMag(block.mag, mine(i, "mag"), clock)
        fs = mine(i, "gnss")
        receiver = FaultyReceiver(block.gnss, fs, rngs[i]) if fs else block.gnss
        watch = ReceiverWatch(receiver)
        block.gnss = watch
        watches[i] = watch
        cls = (
            _NavigatorFlagsWithForce
            if hasattr(type(block), "specific_force_b")
            else (NavigatorFlags)
        )
        return cls(block, watch)

    def guidance(i, block, sim):

        clock = lambda d=sim.data: d.time  # noqa: E731
        search = block if isinstance(block, SearchGuidance) else None
        mine_fs = failsafes.setdefault(i, [])
        if i in watches:  # a navigator: GNSS to lose
            block = GnssFailsafe(block, watches[i], failsafe, clock)
            mine_fs.append(block)
        if battery:  # the pack is found when the world is built, after the chains
            pack = lambda i=i: packs[i].battery if i in packs else None  # noqa: E731
            block = BatteryFailsafe(block, pack, failsafe, clock)
            mine_fs.append(block)
        if search is not None and math.isfinite(failsafe.search_budget_s):
            block = TargetLostFailsafe(block, search, failsafe, clock)
            mine_fs.append(block)
        return block

    def world(i, blocks, sim):
        fs = mine(i, "battery")
        out = []
        for b in blocks:
            if getattr(b, "power", None) is not None:
                packs[i] = b
                b = BatteryFault(b, fs) if fs else b
            out.append(b)
        return out

    def scene(_, blocks, sim):
        gusts = [f for f in faults if f.kind == "wind_gust"]
        # At least the wind field's rate: a tick where the field rewrites option/wind and
        # the gust does not run would fly without the gust until its next update.
        rate = max([GUST_RATE_HZ, *(b.rate_hz for b in blocks if isinstance(b, WindField))])
        out = [*blocks, GustFault(sim, gusts, rate)] if gusts else list(blocks)
        if not sims:
            return out
        cut = failsafe.motor_failure_action == "terminate"
        stop = [d.terminate for d in disarms] if cut else None
        return [*out, MotorMonitor(sims, commands, MOTOR_MONITOR_HZ, stop)]

    out = {"controller": controller, "sensor": sensor, "estimator": estimator,
           "navigator": navigator, "guidance": guidance, "world": world,
           "scene": scene}  # fmt: skip
    if any(f.kind.startswith("link") for f in faults):
        links = LinkState(faults, n, link_rng)
        timeout = SILENT_AFTER_PERIODS / comm_rate_hz
        out["coordinator"] = lambda _, block, sim: LinkCoordinator(block, links, timeout)
        out["fleet"] = lambda _, ro, sim: link_fleet(ro, links)
    return out
