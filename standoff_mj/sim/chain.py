"""One vehicle's chain of blocks and its scheduler tasks (sensor, estimator, guidance,
flight controller, optional navigator) over a shared MuJoCo world.

:class:`standoff_mj.sim.rollout.Rollout` holds one :class:`VehicleChain` per vehicle and
adds the world's tasks (target truth, log, health, coordination, fusion). A chain reads the
target's truth only through the rollout's ``truth(t)`` (what its camera sees) and writes
only its own vehicle's rotors.

Per tick a chain's due tasks run in the data-flow order: navigator, wind observer (its
estimate goes to the controller's ``set_wind_estimate``), sensor + estimator, guidance,
velocity loop, inner loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from standoff_mj.interfaces import Estimator, FlightController, Guidance, Navigator, Sensor
from standoff_mj.signals import TargetEstimate, VelocitySetpoint, extrapolate
from standoff_mj.sim.scheduler import Task, period_steps
from standoff_mj.world.physics import Simulation

__all__ = ["VehicleChain"]


class VehicleChain:
    """The blocks of vehicle ``index`` and their tasks.

    ``truth(t)`` -> the target's :class:`~standoff_mj.signals.TargetState` at ``t`` [s]
    (the rollout's, shared by every chain). ``names``: rate-error names per task (the
    scenario key of our blocks, ``Class.attribute`` of yours). ``buf``: the log buffer whose
    detection events this chain fills (vehicle 0's), or ``None``. After wiring, the rollout
    may set ``shared`` (an object with ``estimate()``: the fused estimate this vehicle flies
    on and aims with, instead of its own estimator's) and ``sink`` (``sink(det, t)``: where
    its detections also go, e.g. a central filter's inbox).

    wind_observer: a :class:`standoff_mj.estimation.wind.WindObserver` (or ``None``), fed
    at its rate with the state the vehicle flies on (:meth:`nav_state`),
    ``specific_force()`` [m/s^2, body FLU] and ``rotor_drag()`` [N/(m/s)] (the rotors'
    linear drag at their current speeds; ``None``: the observer's constant); its estimate
    goes to the controller's ``set_wind_estimate`` (if it has one) before the velocity loop
    of the same tick.
    """

    def __init__(
        self,
        index: int,
        sim: Simulation,
        truth: Callable[[float], object],
        *,
        sensor: Sensor | None,
        estimator: Estimator,
        guidance: Guidance,
        controller: FlightController,
        navigator: Navigator | None = None,
        names: dict[str, str] | None = None,
        buf=None,
        wind_observer=None,
        specific_force: Callable[[], tuple[float, float, float]] | None = None,
        rotor_drag: Callable[[], float] | None = None,
        wind_mean_time_constant: float = 0.0,
    ) -> None:
        self.index = index
        self.sim = sim
        self._truth = truth
        self.sensor, self.estimator, self.guidance = sensor, estimator, guidance
        self.controller, self.navigator = controller, navigator
        self.buf = buf
        self.wind_observer = wind_observer
        self._specific_force = specific_force
        self._rotor_drag = rotor_drag
        if wind_observer is not None and specific_force is None:
            raise ValueError("a wind observer needs specific_force (the accelerometer)")
        self._set_wind = getattr(controller, "set_wind_estimate", None)
        # The same accelerometer sample feeds the controller's thrust-efficiency estimate.
        self._set_specific_force = getattr(controller, "set_specific_force", None)
        # The guidance's wind term (guidance.wind = "observer") and the fleet's phase take
        # the estimate's mean: first-order low-pass of time constant
        # wind_mean_time_constant [s] (0: the estimate itself). The velocity loop rejects
        # the turbulence; flown by the guidance it would carry the vehicle with every gust.
        self._set_guidance_wind = getattr(guidance, "set_wind_estimate", None)
        self._wind_tau = float(wind_mean_time_constant)
        self.shared = None
        self.sink: Callable | None = None
        self.dropped = False  # its camera failed / it left the ring (coop.drop_*)
        self.latest_det = None  # (Detection, accepted) of the newest frame with one
        self._inner_fast = None  # the controller's bind_inner, bound by start()
        self._inner_nav_fast = None  # the same on the navigator's estimate (start())
        dt = sim.dt
        n = {
            "sensor": f"{type(sensor).__name__}.rate_hz",
            "estimator": f"{type(estimator).__name__}.rate_hz",
            "guidance": f"{type(guidance).__name__}.rate_hz",
            "velocity": f"{type(controller).__name__}.velocity_rate_hz",
            "inner": f"{type(controller).__name__}.inner_rate_hz",
        }
        n.update(names or {})
        p: dict[str, int] = {}
        p["velocity"] = period_steps(n["velocity"], controller.velocity_rate_hz, dt)
        p["inner"] = period_steps(n["inner"], controller.inner_rate_hz, dt)
        g_rate = getattr(guidance, "rate_hz", None)  # optional: None = velocity loop rate
        p["guidance"] = p["velocity"] if g_rate is None else period_steps(n["guidance"], g_rate, dt)
        readers = []  # periods of the blocks that read the target's truth
        if sensor is not None:
            p["sensor"] = period_steps(n["sensor"], sensor.rate_hz, dt)
            readers.append(p["sensor"])
        e_rate = getattr(estimator, "rate_hz", None)  # optional: None = on sensor frames
        self._est_on_frames = e_rate is None
        if e_rate is not None:
            p["estimator"] = period_steps(n["estimator"], e_rate, dt)
            readers.append(p["estimator"])
        elif sensor is None:
            raise ValueError(
                f"{type(estimator).__name__} runs on sensor frames (rate_hz is None) but the "
                "rollout "
                "has no sensor: pass a sensor, or an estimator with its own rate_hz"
            )
        if navigator is not None:
            p["navigator"] = period_steps(f"{type(navigator).__name__}.rate_hz",
                                          navigator.rate_hz, dt)  # fmt: skip
        if wind_observer is not None:
            p["wind_observer"] = period_steps(f"{type(wind_observer).__name__}.rate_hz",
                                              wind_observer.rate_hz, dt)  # fmt: skip
        self.periods = p
        self.truth_readers = readers
        self._center_dz = sim.target_center_offset[2]

    @property
    def specific_force(self) -> Callable[[], tuple[float, float, float]] | None:
        """The wind observer's accelerometer, ``() -> specific force [m/s^2, body FLU]``
        (None without an observer)."""
        return self._specific_force

    @property
    def rotor_drag(self) -> Callable[[], float] | None:
        """``() -> the rotors' linear drag [N/(m/s)]`` at their current speeds (None: the
        wind observer's constant)."""
        return self._rotor_drag

    @property
    def inner_fast(self):
        """The controller's compiled inner tick bound by :meth:`start` (its ``bind_inner``),
        or None: the inner loop then runs as the Python task."""
        return self._inner_fast

    # ------------------------------------------------------------------ state
    def start(self, yaw: float) -> None:
        """Reset the blocks (the world was reset and this vehicle placed by the rollout)."""
        self.controller.reset(yaw)
        self.guidance.reset()
        if self.sensor is not None:
            self.sensor.reset()
        self.estimator.reset()
        if self.navigator is not None:
            self.navigator.reset(self.sim.state())
        if self.wind_observer is not None:
            self.wind_observer.reset()
        self._data = self.sim.data
        # The inner loop's inputs and output, bound once: it runs every few physics steps.
        qv, wv = self.sim.attitude_views()
        self._read_q, self._read_w = qv.tolist, wv.tolist
        self._update_inner = upd = self.controller.update_inner
        self._set_thrusts = self.sim.set_rotor_thrusts
        # The controller's compiled fast path (FlightController's bind_inner), if it has one
        # that is its own update_inner's: no Python signals between MuJoCo's arrays.
        bind = getattr(self.controller, "bind_inner", None)
        self._inner_fast = None
        # Not with a navigator: the fast path reads MuJoCo's true attitude and rates. With
        # ours, the same compiled tick bound to the navigator's estimate (its live views):
        # the inner task itself, no VehicleState or Python cascade per tick.
        self._inner_nav_fast = None
        owner = getattr(bind, "__self__", None)
        ours = bind is not None and owner is not None and getattr(upd, "__self__", None) is owner
        if ours and self.navigator is None:
            out, kt = self.sim.rotor_ctrl_view()
            self._inner_fast = bind(qv, wv, out, kt)
        elif ours:
            views = getattr(self.navigator, "attitude_views", lambda: None)()
            if views is not None:
                out, kt = self.sim.rotor_ctrl_view()
                self._inner_nav_fast = bind(views[0], views[1], out, kt)
        self._state_t = -1.0
        self.vel_sp = VelocitySetpoint((0.0, 0.0, 0.0), yaw=yaw)
        self.dropped = False
        self.latest_det = None
        # The wind the guidance and the phase take [m/s, world]: the observer's estimate, or
        # its mean (wind_mean_time_constant).
        self.wind_w = (0.0, 0.0, 0.0)
        self._wind_n = 0
        wo = self.wind_observer
        self._wind_alpha = (
            1.0 - math.exp(-1.0 / (wo.rate_hz * self._wind_tau))
            if wo is not None and self._wind_tau > 0.0
            else 1.0
        )

    def first_estimate(self) -> None:
        """Give the estimator its start time, so every estimate carries a time (the cue's)."""
        self.estimator.predict(self._data.time)
        self.est = self.estimator.estimate()
        self.tick_state()

    def tick_state(self):
        """The vehicle's true state, read once per tick and shared by the tasks due then."""
        t = self._data.time
        if t != self._state_t:
            self._state_t = t
            self._state_cache = self.sim.state()
        return self._state_cache

    def flown(self) -> TargetEstimate:
        """The estimate this vehicle flies on: the shared (fused) one, else its own."""
        return self.est if self.shared is None else self.shared.estimate()

    def nav_state(self):
        """What the vehicle believes it is: the truth, or its navigator's estimate."""
        nav = self.navigator
        return self.tick_state() if nav is None else nav.estimate()

    # ------------------------------------------------------------------ tasks
    def _task_sensor(self) -> None:
        t = self._data.time
        st = self.tick_state()
        est = self.estimator
        runs_on_frames = self._est_on_frames
        # Aim at the last estimate extrapolated to now: the gimbal is pointed before this
        # frame's update, from the estimate actually flown.
        dz = self._center_dz
        ax, ay, az = extrapolate(self.est if self.shared is None else self.shared.estimate(), t)
        if runs_on_frames:
            est.predict(t)
        if self.dropped:  # its camera failed: no frames any more
            if runs_on_frames:
                self.est = est.estimate()
            return
        ts = self._truth(t)
        p = ts.position_w
        det = self.sensor.capture(t, st, (ax, ay, az + dz), (p[0], p[1], p[2] + dz))
        if det is not None:
            accepted = est.update(det) if runs_on_frames else False
            # A data-associating estimator may have fed another candidate of the frame
            # (Detection.others): log the one it used.
            used = getattr(est, "associated", None) if runs_on_frames else None
            if used is not None:
                det = used
            self.latest_det = (det, accepted)
            if self.sink is not None:
                self.sink(det, t)
            b = self.buf
            if b is not None:
                m = b.m
                if m < b.event_capacity:
                    # One row in EVENTS order; det_ground is filled after the run.
                    b.event_rows[m, :18] = (
                        det.t_capture, det.u_px, det.v_px, det.size_px,
                        1.0 if accepted else 0.0, 1.0 if det.is_outlier else 0.0,
                        *det.cam_pos_w, *det.R_wc,
                    )  # fmt: skip
                    b.m = m + 1
        if runs_on_frames:
            self.est = est.estimate()

    def _task_estimator(self) -> None:
        est = self.estimator
        est.predict(self._data.time)
        self.est = est.estimate()

    def _task_navigator(self) -> None:
        self.navigator.update(self._data.time)

    def _task_wind_observer(self) -> None:
        rd = self._rotor_drag
        c = None if rd is None else rd()
        f = self._specific_force()
        w = self.wind_observer.update(self.nav_state(), f, c)
        if self._set_specific_force is not None:
            self._set_specific_force(f)
        if self._set_wind is not None:
            self._set_wind(w)
        tau = self._wind_tau
        if tau > 0.0:
            if self._wind_n == 0:
                m = tuple(w)
            else:
                a = self._wind_alpha
                m = tuple(x + a * (y - x) for x, y in zip(self.wind_w, w, strict=True))
            self._wind_n += 1
            w = m
        self.wind_w = w
        if self._set_guidance_wind is not None:
            self._set_guidance_wind(w)

    def _task_guidance(self) -> None:
        st = self.nav_state()
        # Between estimator updates: the estimate's constant-velocity extrapolation (the
        # same mean as a predict(), without its matrices).
        e = self.est if self.shared is None else self.shared.estimate()
        self.vel_sp = self.guidance.update(st.position_w, extrapolate(e, st.t), e.velocity_w)

    def _task_guidance_velocity(self) -> None:
        # Guidance and the velocity loop at the same rate: one task.
        self._task_guidance()
        st = self._state_cache if self.navigator is None else self.navigator.estimate()
        self.controller.update_velocity(st, self.vel_sp)

    def _task_velocity(self) -> None:
        self.controller.update_velocity(self.nav_state(), self.vel_sp)

    def _task_inner(self) -> None:
        # sim.attitude() and set_rotor_thrusts(update_inner(...)) with the lookups hoisted.
        self._set_thrusts(self._update_inner(tuple(self._read_q()), tuple(self._read_w())))

    def _task_inner_nav(self) -> None:
        e = self.navigator.estimate()
        self.sim.set_rotor_thrusts(self.controller.update_inner(e.quat_wb, e.rate_b))

    def sensing_tasks(self) -> list[Task]:
        """Navigator, sensor and estimator: what runs before the world's coordination."""
        p = self.periods
        sfx = "" if self.index == 0 else f"[{self.index}]"
        out = []
        if self.navigator is not None:
            out.append(Task("navigator" + sfx, p["navigator"], self._task_navigator))
        if self.wind_observer is not None:
            out.append(Task("wind_observer" + sfx, p["wind_observer"], self._task_wind_observer))
        if self.sensor is not None:
            out.append(Task("sensor" + sfx, p["sensor"], self._task_sensor))
        if "estimator" in p:
            out.append(Task("estimator" + sfx, p["estimator"], self._task_estimator))
        return out

    def control_tasks(self) -> list[Task]:
        """Guidance, velocity loop and inner loop (after :meth:`start`: the inner loop's
        compiled fast path where the controller has one)."""
        p = self.periods
        sfx = "" if self.index == 0 else f"[{self.index}]"
        out = []
        if p["guidance"] == p["velocity"]:
            out.append(Task("guidance+velocity" + sfx, p["velocity"], self._task_guidance_velocity))
        else:
            out.append(Task("guidance" + sfx, p["guidance"], self._task_guidance))
            out.append(Task("velocity" + sfx, p["velocity"], self._task_velocity))
        if self.navigator is not None:
            inner = self._inner_nav_fast or self._task_inner_nav
        else:
            # The compiled fast path itself when there is one (start() binds it): no Python
            # frame of ours per tick.
            inner = self._inner_fast or self._task_inner
        out.append(Task("inner" + sfx, p["inner"], inner))
        return out
