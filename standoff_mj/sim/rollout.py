"""The composition root and the closed loop of one run.

:func:`build_rollout` is the one place where a run is wired: it builds every block the
scenario asks for, unless you pass your own (``guidance=``, ``estimator=``,
``controller=``, ``sensor=``, ``target=``; contracts in :mod:`standoff_mj.interfaces`),
then derives from the blocks actually used the loop rates, the hand-off cue and the
gimbal's first aim. :class:`Rollout` holds one chain of blocks per vehicle over one
MuJoCo world (``vehicles.count``, :mod:`standoff_mj.world.fleet`), turns them into
scheduler tasks, runs them with :class:`standoff_mj.sim.scheduler.Scheduler` and packs the
log from the columns the blocks declare. :mod:`standoff_mj.sim.result` computes status and metrics.

Per tick, due tasks run in the order of the data flow: target truth, log (the state the
tick starts from), health, then every vehicle's sensing + estimation, the fleet's fusion
and phase coordination (``vehicles.count > 1``, at ``coop.comm_rate_hz``), then every
vehicle's guidance, velocity loop, inner loop (:mod:`standoff_mj.sim.chain`), then the
world blocks (:class:`standoff_mj.interfaces.WorldBlock`: a varying wind, the rotor-speed
model). Observers run right after the log. With one vehicle the tasks and their order are
those of a single chain, as before the fleet.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from functools import reduce

import mujoco
import numpy as np

from standoff_mj.control import inner_kernel
from standoff_mj.control.cascade import Cascade
from standoff_mj.estimation.ekf import TargetEKF
from standoff_mj.estimation.fusion import CentralFusion, CIFusion
from standoff_mj.estimation.nav import InsGnssNavigator, navigator_from_scenario
from standoff_mj.estimation.truth import TruthEstimator
from standoff_mj.estimation.wind import WindObserver, WindObserverParams
from standoff_mj.frames import quat_from_yaw_array
from standoff_mj.guidance.coordination import PhaseCoordinator, orbit_phase
from standoff_mj.guidance.law import GuidanceLaw
from standoff_mj.interfaces import (
    Coordinator,
    DetectionSink,
    Estimator,
    FlightController,
    Fusion,
    Guidance,
    LogSource,
    Navigator,
    Observer,
    Sensor,
    SpeedCommanded,
    TargetMotion,
    WorldBlock,
)
from standoff_mj.sensing.build import build_sensor
from standoff_mj.sensing.camera import CameraIntrinsics, back_project_to_plane, camera_pose
from standoff_mj.sensing.imu import Imu, sensor_slice
from standoff_mj.signals import Detection, Frame, TrackStatus, extrapolate
from standoff_mj.sim import fleet_log, instep, kinematic
from standoff_mj.sim import result as _result
from standoff_mj.sim.chain import VehicleChain
from standoff_mj.sim.fleet_metrics import min_pair_distance
from standoff_mj.sim.health import HealthMonitor
from standoff_mj.sim.instep import InStepPhysics
from standoff_mj.sim.log import SERIES, Log, LogBuffer
from standoff_mj.sim.result import Result
from standoff_mj.sim.scheduler import Scheduler, Task, period_steps
from standoff_mj.world.fleet import fleet_simulations, vehicle_prefix
from standoff_mj.world.physics import Simulation
from standoff_mj.world.rotors import RotorSpeedModel
from standoff_mj.world.scenes import distractors, load_world
from standoff_mj.world.wind import WindField

__all__ = ["Rollout", "build_rollout", "run", "run_kinematic"]


class Rollout:
    """A closed-loop 6-DOF run of a scenario over wired blocks; build it with
    :func:`build_rollout`, then :meth:`run` it once.

    One :class:`~standoff_mj.sim.chain.VehicleChain` per vehicle (``chains``) over one
    MuJoCo world; the world's tasks (target truth, log, health; with a fleet also fusion and
    phase coordination) run once. The blocks are read-only attributes of vehicle 0
    (``target``, ``sensor``, ``estimator``, ``guidance``, ``controller``, ``navigator``;
    ``sensor`` may be ``None`` when the estimator needs none): replacing one after wiring
    would leave rates and cue stale, so a replacement goes to :func:`build_rollout`.
    ``periods`` maps each task to its period in physics steps; ``cue`` is the hand-off
    position the estimators started from [m, world ENU].
    """

    def __init__(
        self,
        scenario,
        sim: Simulation,
        *,
        target: TargetMotion,
        sensor: Sensor | None,
        estimator: Estimator,
        guidance: Guidance,
        controller: FlightController,
        cue: tuple[float, float, float],
        rate_names: dict[str, str] | None = None,
        observers: Sequence[Observer] = (),
        navigator: Navigator | None = None,
        fleet: Sequence[VehicleChain] = (),
        fusion: Fusion | None = None,
        coordinator: Coordinator | None = None,
        world: Sequence[WorldBlock] = (),
        vehicle_world: Sequence[Sequence[WorldBlock]] = (),
        wind_observer=None,
        specific_force: Callable[[], tuple[float, float, float]] | None = None,
        rotor_drag: Callable[[], float] | None = None,
    ) -> None:
        self.scenario = s = scenario
        self.sim = sim
        self._target = target
        self.cue = cue
        dt = sim.dt
        c0 = VehicleChain(
            0, sim, self._truth, sensor=sensor, estimator=estimator, guidance=guidance,
            controller=controller, navigator=navigator, names=rate_names,
            wind_observer=wind_observer, specific_force=specific_force, rotor_drag=rotor_drag,
        )  # fmt: skip
        self.chains: tuple[VehicleChain, ...] = (c0, *fleet)
        self._c0 = c0
        p: dict[str, int] = {}
        p["log"] = period_steps("output.log_hz", s.output.log_hz, dt)
        p.update(c0.periods)
        readers = [r for c in self.chains for r in c.truth_readers]
        # The target body has no contacts: it only matters to the blocks that read the
        # truth, so it moves at their rate (the gcd of their periods), not every step.
        p["target"] = reduce(math.gcd, readers) if readers else p["guidance"]
        self._fusion = fusion
        self._coordinator = coordinator
        if fusion is not None or coordinator is not None:
            p["coop"] = period_steps("coop.comm_rate_hz", s.coop.comm_rate_hz, dt)
        if fusion is not None:
            for c in self.chains:
                c.shared = fusion
                if isinstance(fusion, DetectionSink):
                    c.sink = fusion.send
        self.periods = p
        self.n_steps = int(round(s.duration / dt))
        n_det = self.n_steps // p["sensor"] + 2 if sensor is not None else 0
        self._sources: list[LogSource] = [self._vehicle_source(), self._target_source()]
        self._sources += [self._setpoint_source(), self._estimate_source()]
        # The world blocks of the whole world (wind), then each vehicle's (its rotor-speed
        # model), in vehicle order: all run after the controllers.
        own_world = [tuple(vw) for vw in vehicle_world]
        self._world = (*world, *(wb for vw in own_world for wb in vw))
        for i, wb in enumerate(self._world):
            p[f"world{i}"] = period_steps(f"{type(wb).__name__}.rate_hz", wb.rate_hz, dt)
        first_world = own_world[0] if own_world else ()
        for block in (controller, sensor, navigator, wind_observer, guidance, estimator,
                      *world, *first_world):  # fmt: skip
            if isinstance(block, LogSource):
                self._sources.append(block)
        self._sources.append(self._fleet_source())
        # Every vehicle's blocks of one kind with a vehicle axis (fleet_<name>, sim.fleet_log).
        taken = frozenset(self._sources[-1].log_columns)
        kinds = ("controller", "sensor", "navigator", "wind_observer", "guidance", "estimator")
        per_kind = [[getattr(c, k) for c in self.chains] for k in kinds]
        if len(own_world) == len(self.chains):
            per_kind += [list(blocks) for blocks in zip(*own_world, strict=True)]
        for blocks in per_kind:
            st = fleet_log.stack(blocks, taken)
            if st is not None:
                self._sources.append(st)
        series: dict[str, tuple] = {}
        for src in self._sources:
            for name, shape in src.log_columns.items():
                if name in series:
                    raise ValueError(f"log column {name!r} is declared by two blocks")
                series[name] = tuple(shape)
        self.buf = LogBuffer(self.n_steps // p["log"] + 2, n_det, series)
        c0.buf = self.buf
        # Every further vehicle's detections in an event buffer of its own (fleet_detections).
        for c in self.chains[1:]:
            if c.sensor is not None:
                c.buf = LogBuffer(0, self.n_steps // p["sensor"] + 2, {})
        self._rows = [src.log_row for src in self._sources]
        self.health = HealthMonitor(sim)
        # A frame's optional parts, resolved once (runtime Protocol checks cost ~10 us).
        self._rotor_src = controller.log_row if isinstance(controller, LogSource) else None
        has_gimbal = isinstance(sensor, LogSource) and "gimbal" in sensor.log_columns
        self._gimbal_src = sensor.log_row if has_gimbal else None
        self._observers = tuple(observers)
        for i, ob in enumerate(self._observers):
            p[f"observer{i}"] = period_steps(f"{type(ob).__name__}.rate_hz", ob.rate_hz, dt)
        self.intrinsics = CameraIntrinsics.from_model(sim.model)
        self._center_dz = sim.target_center_offset[2]
        self._ran = False

    # ------------------------------------------------------------------ blocks (read-only)
    target = property(lambda self: self._target, doc="The target's motion.")
    sensor = property(lambda self: self._c0.sensor, doc="The sensor (None: none runs).")
    estimator = property(lambda self: self._c0.estimator, doc="The target estimator.")
    guidance = property(lambda self: self._c0.guidance, doc="The guidance law.")
    controller = property(lambda self: self._c0.controller, doc="The flight controller.")
    navigator = property(
        lambda self: self._c0.navigator, doc="The own-state estimator (None: fly on the truth)."
    )
    fusion = property(lambda self: self._fusion, doc="The shared estimate (None: none).")
    world = property(lambda self: self._world, doc="The world blocks (wind, rotors).")

    # ------------------------------------------------------------------ log sources
    def _vehicle_source(self) -> LogSource:
        c0 = self._c0

        class _Vehicle:
            log_columns = {"t": (), "uav_pos": (3,), "uav_vel": (3,), "uav_quat": (4,),
                           "uav_rate": (3,)}  # fmt: skip

            def log_row(self, t: float) -> tuple:
                st = c0.tick_state()
                return (st.t, *st.position_w, *st.velocity_w, *st.quat_wb, *st.rate_b)

        return _Vehicle()

    def _target_source(self) -> LogSource:
        ro = self

        class _Truth:
            log_columns = {"target_pos": (3,), "target_vel": (3,), "target_yaw": ()}

            def log_row(self, t: float) -> tuple:
                ts = ro._truth(t)
                return (*ts.position_w, *ts.velocity_w, ts.yaw)

        return _Truth()

    def _setpoint_source(self) -> LogSource:
        c0 = self._c0

        class _Setpoint:
            log_columns = {"vel_cmd": (3,)}

            def log_row(self, t: float) -> tuple:
                return c0.vel_sp.velocity_w

        return _Setpoint()

    def _estimate_source(self) -> LogSource:
        c0 = self._c0

        class _Estimate:
            log_columns = {"target_est_pos": (3,), "target_est_vel": (3,),
                           "target_est_std": (6,), "track_status": ()}  # fmt: skip

            def log_row(self, t: float) -> tuple:
                e = c0.est if c0.shared is None else c0.shared.estimate()
                # At the log time: the constant-velocity extrapolation guidance uses.
                code = float(TrackStatus(e.status).code)
                return (*extrapolate(e, t), *e.velocity_w, *e.std, code)

        return _Estimate()

    def _fleet_source(self) -> LogSource:
        chains = self.chains
        n = len(chains)
        observers = [c.wind_observer for c in chains if c.wind_observer is not None]
        # Every vehicle's wind observer (control.velocity.wind_estimate = "observer"), or none.
        winds = observers if len(observers) == n else []
        navs = [c.navigator for c in chains if c.navigator is not None]
        # Every vehicle's navigator (navigation.source = "estimate" in a fleet), or none.
        navs = [_nav_position(nav) for nav in navs] if len(navs) == n and n > 1 else []

        class _Fleet:
            # fleet_phase is filled after the run (finish), from fleet_pos and the truth.
            log_columns = {"fleet_pos": (n, 3), "fleet_vel": (n, 3), "fleet_phase": (n,),
                           "fleet_speed": (n,), "fleet_est_pos": (n, 3)}  # fmt: skip
            if winds:
                log_columns["fleet_wind_est"] = (n, 3)  # [m/s, world ENU] per vehicle
            if navs:
                log_columns["fleet_nav_pos"] = (n, 3)  # [m, world ENU] per vehicle
            nan = (math.nan,) * n

            def log_row(self, t: float) -> tuple:
                pos: tuple = ()
                vel: tuple = ()
                spd: tuple = ()
                est: tuple = ()
                for c in chains:
                    st = c.tick_state()
                    pos += st.position_w
                    vel += st.velocity_w
                    spd += (getattr(c.guidance, "speed", math.nan),)
                    est += extrapolate(c.est, t)
                for w in winds:
                    est += w.estimate
                for nav in navs:
                    est += nav(t)
                return pos + vel + self.nan + spd + est

        return _Fleet()

    # ------------------------------------------------------------------ world tasks
    def _tick_state(self):
        return self._c0.tick_state()

    def _truth(self, t: float):
        ts = self._ts
        return ts if ts.t == t else self._target.state(t)

    def _task_target(self) -> None:
        ts = self._target.state(self._data.time)
        self._ts = ts
        self.sim.set_target(ts.position_w, ts.yaw)

    def _task_log(self) -> None:
        b = self.buf
        i = b.n
        if i >= b.capacity:
            return
        t = self._data.time
        row: tuple = ()
        for fn in self._rows:
            row += fn(t)
        b.rows[i] = row  # one numpy assignment per sample
        b.n = i + 1

    def _task_health(self) -> None:
        if self._stop is None:
            self._stop = self.health.check(self._c0.tick_state(), self.buf.n)
            if len(self.chains) > 1:
                self._fleet_health()

    def _fleet_health(self) -> None:
        # Every other vehicle's crash ends the run too; the separation of every pair.
        pos = [c.tick_state().position_w for c in self.chains]
        for c in self.chains[1:]:
            if self._stop is None:
                self._stop = self.health.check(c.tick_state(), 1, vehicle=c.index)
        t = self._data.time
        for i in range(len(pos)):
            for j in range(i + 1, len(pos)):
                a, b = pos[i], pos[j]
                d = math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)
                if d < self.min_separation:
                    self.min_separation = d
                    self.min_separation_at = (t, i, j)

    def _task_fusion(self) -> None:
        self._fusion.update(self._data.time)

    def _task_coordination(self) -> None:
        t = self._data.time
        s = self.scenario
        chains = self.chains
        k = s.vehicles.drop_index
        if k >= 0 and t >= s.vehicles.drop_time and not chains[k].dropped:
            chains[k].dropped = True  # its camera fails and it leaves the ring
        pos, est, active = [], [], []
        for c in chains:
            pos.append(c.nav_state().position_w)
            e = c.flown()
            est.append((extrapolate(e, t), e.velocity_w))
            active.append(not c.dropped)
        for c, v in zip(chains, self._coordinator.speeds(t, pos, est, active), strict=True):
            c.guidance.speed = v

    def tasks(self) -> list[Task]:
        """The scheduler's tasks, in data-flow order (see the module docstring)."""
        p = self.periods
        out = [
            Task("target", p["target"], self._task_target),
            Task("log", p["log"], self._task_log),
            Task("health", p["log"], self._task_health),
        ]
        for i, ob in enumerate(self._observers):
            # Beside the log: an observer sees what the log records at that instant (the
            # state the tick starts from, the commands in force) and changes nothing.
            fn = lambda ob=ob: ob.observe(self.frame())  # noqa: E731
            out.append(Task(f"observer{i}", p[f"observer{i}"], fn))
        for c in self.chains:
            out += c.sensing_tasks()
        if self._fusion is not None:
            out.append(Task("fusion", p["coop"], self._task_fusion))
        if self._coordinator is not None:
            out.append(Task("coordination", p["coop"], self._task_coordination))
        for c in self.chains:
            out += c.control_tasks()
        data = self.sim.data
        # Controllers without a wind observer get the true wind (control.velocity.wind_estimate).
        wind_ests = [e for c in self.chains if c.wind_observer is None and (e := getattr(
            c.controller, "set_wind_estimate", None)) is not None]  # fmt: skip
        for i, wb in enumerate(self._world):
            # After the controllers: a world block sees this tick's rotor commands.
            fn = lambda wb=wb: wb.update(data.time)  # noqa: E731
            if wind_ests and isinstance(wb, WindField):
                # The wind at the vehicle as the controllers' wind estimate (an ideal one, with
                # control.velocity.wind_estimate = "truth"); used with drag_airspeed.
                def fn(wb=wb):
                    wb.update(data.time)
                    for est in wind_ests:
                        est(wb.wind_w)

            out.append(Task(f"world{i}", p[f"world{i}"], fn))
        return out

    # ------------------------------------------------------------------ run
    def _finish_events(self, b: LogBuffer | None = None) -> None:
        """Back-project every logged detection (of ``b``, by default vehicle 0's) onto the
        target's plane (the paper's raw position measurement), after the run rather than in
        the loop."""
        b = self.buf if b is None else b
        dz = self._center_dz
        for i in range(b.m):
            row = b.event_rows[i]
            t_cap = float(row[0])
            det = Detection(
                t_cap, float(row[1]), float(row[2]), float(row[3]),
                tuple(row[6:9].tolist()), tuple(row[9:18].tolist()), bool(row[5]),
            )  # fmt: skip
            z = self._target.state(t_cap).position_w[2] + dz
            g = back_project_to_plane(det, self.intrinsics, z)
            if g is not None:
                b.det_ground[i] = (g[0], g[1], g[2] - dz)

    def _finish_phases(self) -> None:
        """The orbit phase of every vehicle around the true target, per sample."""
        b = self.buf
        n = b.n
        if n == 0:
            return
        g = self.scenario.guidance
        rel = b.fleet_pos[:n, :, :2] - b.target_pos[:n, None, :2]
        b.fleet_phase[:n] = orbit_phase(rel, b.target_vel[:n], g.speed, g.direction)

    def meta(self) -> dict:
        """The log's metadata (:func:`standoff_mj.sim.result.run_meta`)."""
        s = self.scenario
        meta = _result.run_meta(s, log_hz=s.output.log_hz, physics_dt=self.sim.dt, model="6dof")
        if len(self.chains) > 1:
            meta["min_separation"] = self.min_separation
        warnings = [w for w in (getattr(wb, "warning", None) for wb in self._world) if w]
        if warnings:  # e.g. the vortex-ring regime entered (world.rotors)
            meta["warnings"] = "; ".join(warnings)
        return meta

    def _fleet_events(self, log: Log) -> Log:
        """Add the further vehicles' detections: ``fleet_detections`` (M, 7): the vehicle's
        index, then the six ``detections`` columns; ``fleet_det_ground`` (M, 3) as
        ``det_ground``. In vehicle order, each vehicle's in capture order."""
        bufs = [(c.index, c.buf) for c in self.chains[1:] if c.buf is not None]
        if not bufs:
            return log
        det, ground = [], []
        for i, b in bufs:
            self._finish_events(b)
            d = b.detections[: b.m]
            det.append(np.column_stack([np.full(len(d), float(i)), d]))
            ground.append(b.det_ground[: b.m])
        log.arrays["fleet_detections"] = np.concatenate(det).reshape(-1, 7)
        log.arrays["fleet_det_ground"] = np.concatenate(ground).reshape(-1, 3)
        return log

    def partial_log(self) -> Log:
        """The log of the samples written so far (after a failure inside :meth:`run`)."""
        self._finish_phases()
        return self._fleet_events(self.buf.finish(self.meta()))

    def start(self) -> None:
        """Reset the world and every block to the scenario's start (t = 0). :meth:`run`
        calls it; a step-wise user (an environment) calls :meth:`start`, then
        :meth:`advance` per control step, then :meth:`finish`."""
        if self._ran:
            raise RuntimeError(
                "a Rollout runs once (its buffers and random streams are spent): build a new one"
            )
        self._ran = True
        s = self.scenario
        self._t_wall = time.perf_counter()
        u = s.uav
        sim = self.sim
        if len(self.chains) == 1:
            sim.reset(u.position, u.yaw, u.velocity)
        else:
            sim.reset_world()
            for c in self.chains:
                c.sim.place(start_position(s, c.index), u.yaw, u.velocity)
            mujoco.mj_forward(sim.model, sim.data)
        sim.set_wind(s.wind.velocity)
        for c in self.chains:
            c.start(u.yaw)
            if c.wind_observer is None and hasattr(c.controller, "set_wind_estimate"):
                c.controller.set_wind_estimate(s.wind.velocity)  # the steady wind (ideal)
        self.health.reset()
        for wb in self._world:
            wb.reset()
        for ob in self._observers:
            ob.reset()
        self._stop: tuple[str, str] | None = None
        self._data = sim.data
        self.min_separation = math.inf
        self.min_separation_at: tuple[float, int, int] | None = None
        self._task_target()
        for c in self.chains:
            c.first_estimate()
        if self._fusion is not None:
            self._fusion.reset()
            self._fusion.start(sim.data.time)
        tasks, self._physics = self._in_step(self.tasks())
        self._scheduler = Scheduler(sim.model, sim.data, tasks, self._physics)

    def _in_step(self, tasks: list[Task]) -> tuple[list[Task], InStepPhysics | None]:
        """The inner loops moved into ``mj_step`` (:mod:`standoff_mj.sim.instep`) where they
        may be: every vehicle on our compiled fast path, no world block, the inner period
        dividing every other task's; else the tasks as they are."""
        fasts = [c._inner_fast for c in self.chains]
        # Thrust actuators only (a rotor-speed model is a world block anyway).
        if self._world or not all(
            isinstance(f, inner_kernel.BoundTick) and f.kt == 0.0 for f in fasts
        ):
            return tasks, None
        period = self.periods["inner"]
        inner = {"inner" if c.index == 0 else f"inner[{c.index}]" for c in self.chains}
        rest = [t for t in tasks if t.name not in inner]
        if any(t.period % period for t in rest) or not instep.available(self.sim.model, len(fasts)):
            return tasks, None
        physics = InStepPhysics(self.sim.model, self.sim.data, [f.arrays for f in fasts],
                                period, fasts)  # fmt: skip
        return rest, physics

    @property
    def in_step(self) -> bool:
        """Whether the inner loops tick inside ``mj_step`` (:mod:`standoff_mj.sim.instep`);
        decided by :meth:`start`, False before it."""
        return getattr(self, "_physics", None) is not None

    @property
    def stopped(self) -> tuple[str, str] | None:
        """``(status, reason)`` once the health monitor ended the run (crash, divergence)."""
        return self._stop

    @property
    def steps(self) -> int:
        """Physics steps taken since :meth:`start`."""
        return self._scheduler.steps

    def advance(self, n_steps: int, progress: Callable[[float], None] | None = None) -> int:
        """Run the loop ``n_steps`` physics steps further (fewer if it stops or reaches the
        scenario's duration); returns the steps taken."""
        n = min(int(n_steps), self.n_steps - self._scheduler.steps)
        if n <= 0:
            return 0
        return self._scheduler.run(n, lambda: self._stop is not None, progress)

    def finish(self) -> Result:
        """The final sample, the detections' back-projection and the :class:`Result`."""
        if self._stop is None:
            self._task_log()  # final sample at the end time
            self._task_health()
        if self._c0.sensor is not None:
            self._finish_events()
        self._finish_phases()
        if self._physics is not None:
            self._physics.close()
        log = self._fleet_events(self.buf.finish(self.meta()))
        return _result.finish(self.scenario, log, self._t_wall, self._stop)

    def run(self, progress: Callable[[float], None] | None = None) -> Result:
        """Fly the scenario; ``progress(t_sim)`` is called about once per simulated second."""
        self.start()
        self.advance(self.n_steps, progress)
        return self.finish()

    # ------------------------------------------------------------------ observers
    def frame(self) -> Frame:
        """What the loop holds now (an observer's input) for vehicle 0: vehicle state, target
        truth, the estimate guidance flies on (extrapolated to now), rotor commands [N] and
        gimbal angles [rad] (``None`` if the block does not report them)."""
        t = self._data.time
        c0 = self._c0
        st = c0.tick_state()
        e = c0.flown()
        rotors = self._rotor_src(t) if self._rotor_src is not None else None
        gimbal = self._gimbal_src(t) if self._gimbal_src is not None else None
        return Frame(t, st, self._truth(t), e, extrapolate(e, t), rotors, gimbal)

    @property
    def latest_detection(self) -> tuple[Detection, bool] | None:
        """Vehicle 0's newest detection and whether its estimator accepted it (None before
        the first)."""
        return self._c0.latest_det


def start_position(scenario, i: int) -> tuple[float, float, float]:
    """Start position of vehicle ``i`` [m, world ENU]: ``uav.position + i * start_offset``,
    raised by ``i * altitude_step``."""
    u, v = scenario.uav, scenario.vehicles
    p, o = u.position, v.start_offset
    return (p[0] + i * o[0], p[1] + i * o[1], p[2] + i * (o[2] + v.altitude_step))


def _cue(scenario, target: TargetMotion, rng: np.random.Generator) -> tuple[float, float, float]:
    """The hand-off position [m, world ENU]: the target's start plus a cue error per axis
    (horizontal only in 2-D)."""
    s = scenario
    t0 = target.state(0.0)
    vertical = 0.0 if s.guidance.dimension == 2 else 1.0
    cue = np.asarray(t0.position_w) + rng.normal(0.0, s.target.cue_error, 3) * (
        1.0,
        1.0,
        vertical,
    )
    return (float(cue[0]), float(cue[1]), float(cue[2]))


def _per_vehicle(key: str, block, n: int) -> dict:
    """``{vehicle index: block}`` from one of :func:`build_rollout`'s block arguments:
    ``None`` -> none given; a mapping -> as given (``None`` values dropped), each index in
    ``0 .. n - 1`` (``ValueError`` naming the index otherwise); any other value -> vehicle
    0's block."""
    if block is None:
        return {}
    if not isinstance(block, Mapping):
        return {0: block}
    for i in block:
        if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < n:
            raise ValueError(
                f"{key}= names vehicle {i!r}: the vehicles are 0 .. {n - 1} (vehicles.count = {n})"
            )
    return {i: b for i, b in block.items() if b is not None}


def _rate_names(s, *, sensor, estimator, controller) -> dict[str, str]:
    """The scenario keys of the rates of our blocks (those not passed), for rate errors."""
    names: dict[str, str] = {}
    if controller is None:
        names.update(velocity="control.velocity_hz", inner="control.rate_hz")
    truth_fed = estimator is None and s.estimation.source == "truth"
    on_frames = estimator is None or getattr(estimator, "rate_hz", None) is None
    if sensor is None and not truth_fed and on_frames:
        names["sensor"] = "camera.rate_hz"
    return names


def _ours(names: dict[str, str], *, guidance, estimator) -> set[str]:
    """The blocks of one vehicle the composition root builds (loss handling wraps only
    those): "guidance", "estimator", "sensor"."""
    ours = {k for k, b in (("guidance", guidance), ("estimator", estimator)) if b is None}
    if "sensor" in names:
        ours.add("sensor")
    return ours


def build_rollout(
    scenario,
    *,
    guidance: Guidance | Mapping[int, Guidance] | None = None,
    estimator: Estimator | Mapping[int, Estimator] | None = None,
    controller: FlightController | Mapping[int, FlightController] | None = None,
    sensor: Sensor | Mapping[int, Sensor] | None = None,
    target: TargetMotion | None = None,
    sim: Simulation | None = None,
    observers: Sequence[Observer] = (),
    navigator: Navigator | Mapping[int, Navigator] | None = None,
    world: Sequence[WorldBlock] | None = None,
    fusion: Fusion | None = None,
    coordinator: Coordinator | None = None,
) -> Rollout:
    """Wire a :class:`Rollout` for ``scenario``: the blocks you pass, ours for the rest.

    ``guidance``, ``estimator``, ``controller``, ``sensor``: one block (vehicle 0's) or, for
    a fleet (``vehicles.count > 1``), a mapping ``{vehicle index: block}`` (an index outside
    ``0 .. vehicles.count - 1`` is a ``ValueError``). A vehicle given no block of a kind gets
    ours, built as for vehicle 0 (vehicle ``i``'s guidance at its own altitude, see
    ``vehicles.altitude_step``). Only vehicle 0's blocks are log sources (their columns
    would clash), and in a fleet every guidance needs a ``speed`` attribute (the phase
    coordinator sets it). Loss handling (``initiation.enabled``, ``search.enabled``,
    :func:`standoff_mj.sim.loss.wrap_loss_handling`) wraps every vehicle's own blocks, those
    built here only.

    Defaults: target from ``[target]``; the gimbal camera (``[camera]``) and the EKF
    (``[ekf]``), or with ``estimation.source = "truth"`` no camera and a
    :class:`~standoff_mj.estimation.truth.TruthEstimator` at the guidance rate;
    :class:`~standoff_mj.guidance.law.GuidanceLaw` (``[guidance]``);
    :class:`~standoff_mj.control.cascade.Cascade` (``[control]``). The random streams
    (camera noise, cue, a random target) are children of ``numpy.random.default_rng(seed)``
    in that order, so a replaced block does not shift the others' streams. ``observers``
    (:class:`standoff_mj.interfaces.Observer`: live links, real-time pacing) read a
    :class:`standoff_mj.signals.Frame` at their own rate and never change the run.
    ``world`` (:class:`standoff_mj.interfaces.WorldBlock`), by default: a
    :class:`~standoff_mj.world.wind.WindField` if the wind varies (turbulence, shear, gusts;
    a steady wind is set once), then, for a rotor-speed model (``rotors.model = "speed"``,
    ``models/scene_rotors.xml``), its :class:`~standoff_mj.world.rotors.RotorSpeedModel` at
    the controller's inner rate.

    ``navigator`` (one, vehicle 0's, or ``{index: navigator}``): by default, with
    ``navigation.source = "estimate"``, every vehicle gets its own
    :func:`~standoff_mj.estimation.nav.navigator_from_scenario` on its own sensors, flies on
    it (guidance, velocity and inner loops, phase coordination), points its camera through
    it and reports the camera pose from it (``[sensors]``); the log's ``fleet_nav_pos``
    holds every vehicle's estimated position when every vehicle has a navigator.

    ``fusion`` (:class:`standoff_mj.interfaces.Fusion`) and ``coordinator``
    (:class:`standoff_mj.interfaces.Coordinator`): a fleet's shared estimate and speed
    coordination in place of ours (``coop.fusion``; the phase coordinator of ``[coop]``); a
    fusion that is a :class:`~standoff_mj.interfaces.DetectionSink` gets every vehicle's
    detections. Both need ``vehicles.count > 1`` (``ValueError`` otherwise).

    Random streams, children of the seed in this order so that adding a feature never
    shifts an older stream: camera, cue, target; with a fleet, one per further vehicle plus
    the links'; then navigator, camera pose, wind, the wind observer's IMU; with a fleet,
    one wind-observer IMU per further vehicle, then a (navigator, camera pose) pair per
    further vehicle.
    """
    s = scenario
    n = s.vehicles.count
    args = {"guidance": guidance, "estimator": estimator, "controller": controller,
            "sensor": sensor}  # fmt: skip
    given = {k: _per_vehicle(k, b, n) for k, b in args.items()}  # {kind: {index: block}}
    kinds = tuple(given)
    guidance, estimator, controller, sensor = (given[k].get(0) for k in kinds)
    if sim is None:
        w = s.world.scene
        sim = Simulation(load_world(w, s.rotors.model, n), movers=distractors(w))
    # Vehicles 1.. share the world (model and data) of vehicle 0's Simulation.
    sims = fleet_simulations(n, first=sim)
    sim = sims[0]
    rng = np.random.default_rng(s.seed)
    cam_rng, cue_rng, target_rng = rng.spawn(3)
    # Streams after vehicle 0's three, so a fleet leaves vehicle 0's draws alone.
    extra = rng.spawn(n) if n > 1 else []
    nav_rng, pose_rng = rng.spawn(2)
    (wind_rng,) = rng.spawn(1)
    (wind_obs_rng,) = rng.spawn(1)
    # The further vehicles' streams, after every older one: their wind observers' IMUs,
    # then (navigator, camera pose) per vehicle. Spawned whether used or not, so that the
    # position of a later stream does not depend on the features a run uses.
    obs_rngs = rng.spawn(n - 1) if n > 1 else []
    nav_rngs = [rng.spawn(2) for _ in range(1, n)]
    navs = _per_vehicle("navigator", navigator, n)
    for i in range(n):
        if i not in navs and s.navigation.source == "estimate":
            navs[i] = navigator_from_scenario(s, sims[i], nav_rng if i == 0 else nav_rngs[i - 1][0])
    navigator = navs.get(0)
    if target is None:
        target = s.target.build(target_rng, s.duration)
    cue = _cue(s, target, cue_rng)
    truth_fed = estimator is None and s.estimation.source == "truth"
    names = _rate_names(s, sensor=sensor, estimator=estimator, controller=controller)
    ours = _ours(names, guidance=guidance, estimator=estimator)
    sensor, estimator, guidance, controller = _vehicle_blocks(
        s, sim, 0, target, cue, cam_rng, s.guidance,
        sensor=sensor, estimator=estimator, guidance=guidance, controller=controller,
        pose=camera_pose(s.sensors, navigator, pose_rng),
    )  # fmt: skip
    loss = s.initiation.enabled or s.search.enabled
    if loss:
        from standoff_mj.sim.loss import wrap_loss_handling

        guidance, estimator, sensor = wrap_loss_handling(s, sim, guidance, estimator, sensor,
                                                         ours=ours)  # fmt: skip
    if n == 1 and (fusion is not None or coordinator is not None):
        raise ValueError("fusion= and coordinator= are a fleet's blocks: vehicles.count = 1")
    user_fusion, user_coordinator = fusion, coordinator
    fleet: list[VehicleChain] = []
    fusion = coordinator = None
    # A vehicle without a drag model has no drag feed-forward to correct (and no drag to
    # observe): no observer then, whatever control.velocity.wind_estimate says.
    vc = sims[0].vehicle_constants()
    observe = s.control.velocity.wind_estimate == "observer" and (
        vc.drag_coefficient > 0.0 or vc.rotor_drag > 0.0
    )
    if n > 1:
        comm_rng = extra[0]
        dim = s.guidance.dimension
        for i in range(1, n):
            gp = _vehicle_guidance(s, i)
            mine = {k: given[k].get(i) for k in kinds}
            names_i = _rate_names(s, **{k: mine[k] for k in ("sensor", "estimator", "controller")})
            nav = navs.get(i)
            pose = camera_pose(s.sensors, nav, nav_rngs[i - 1][1])
            blocks = _vehicle_blocks(s, sims[i], i, target, cue, extra[i], gp, **mine, pose=pose)
            if loss:  # each vehicle's own loss handling, around its own blocks
                ours_i = _ours(names_i, guidance=mine["guidance"], estimator=mine["estimator"])
                g_i, e_i, s_i = wrap_loss_handling(s, sims[i], blocks[2], blocks[1], blocks[0],
                                                   ours=ours_i)  # fmt: skip
                blocks = (s_i, e_i, g_i, blocks[3])
            wo = _wind_observer(s, sims[i], nav, obs_rngs[i - 1], i) if observe else (None,) * 3
            fleet.append(VehicleChain(i, sims[i], None, sensor=blocks[0], estimator=blocks[1],
                                      guidance=blocks[2], controller=blocks[3], navigator=nav,
                                      names=names_i, wind_observer=wo[0], specific_force=wo[1],
                                      rotor_drag=wo[2]))  # fmt: skip
        c = s.coop
        # Any estimator's estimates fuse (CI), any camera's detections (central); a truth-fed
        # run has neither (refused by the scenario check, coop.fusion).
        if user_fusion is not None:
            fusion = user_fusion
        elif c.fusion == "central" and not truth_fed:
            central = _ekf(s, sim, cue)
            if s.initiation.enabled:  # the central tracker confirms tracks as each vehicle's
                from standoff_mj.estimation.initiation import GatedInitiation

                central = GatedInitiation(central, s.initiation)
            fusion = CentralFusion(central, c.latency_s, c.loss_probability, comm_rng)
        elif c.fusion == "ci" and not truth_fed:
            srcs = [lambda: estimator.estimate()] + [ch.estimator.estimate for ch in fleet]
            fusion = CIFusion(srcs, dim, s.ekf.accel_intensity, c.latency_s,
                              c.loss_probability, comm_rng)  # fmt: skip
        if fusion is not None and s.search.enabled:
            from standoff_mj.sim.loss import search_on_shared

            # A vehicle flies the fused estimate, so it searches when that one is lost.
            for g in [guidance] + [ch.guidance for ch in fleet]:
                search_on_shared(g, fusion)
        g0 = s.guidance
        for blk in [guidance] + [ch.guidance for ch in fleet]:
            if not isinstance(blk, SpeedCommanded):
                raise ValueError(
                    f"{type(blk).__name__} has no 'speed' attribute: a fleet's phase "
                    "coordinator sets each vehicle's speed through it"
                )
        coordinator = user_coordinator or PhaseCoordinator(
            g0.speed, c.gain, c.speed_band, c.spacing, g0.direction
        )
    vehicle_world: list[list[WorldBlock]] = []
    if world is None:
        world = []
        wind = s.wind
        if wind.varies:
            world.append(WindField(wind, sim, s.duration, wind_rng))
        if sim.rotors is not None:
            # Each vehicle's rotors, at its own controller's inner rate.
            r = s.rotors
            ctrls = [controller] + [ch.controller for ch in fleet]
            vehicle_world = [
                [RotorSpeedModel(si, ci.inner_rate_hz, r.tau_up, r.tau_down, r.thrust_map)]
                for si, ci in zip(sims, ctrls, strict=True)
            ]
    wind_observer = specific_force = rotor_drag = None
    if observe:
        wind_observer, specific_force, rotor_drag = _wind_observer(s, sim, navigator, wind_obs_rng)
    ro = Rollout(
        s,
        sim,
        target=target,
        sensor=sensor,
        estimator=estimator,
        guidance=guidance,
        controller=controller,
        cue=cue,
        rate_names=names,
        observers=observers,
        navigator=navigator,
        fleet=fleet,
        fusion=fusion,
        coordinator=coordinator,
        world=world,
        vehicle_world=vehicle_world,
        wind_observer=wind_observer,
        specific_force=specific_force,
        rotor_drag=rotor_drag,
    )
    for ch in fleet:
        ch._truth = ro._truth
    return ro


def _nav_position(nav: Navigator) -> Callable[[float], tuple[float, float, float]]:
    """``(t)`` -> the navigator's position estimate [m, world ENU] at the log time ``t`` [s]:
    ours carried to ``t`` as its own ``nav_pos`` column is, any other its estimate."""
    if isinstance(nav, InsGnssNavigator):
        return lambda t: nav.carried(t)[0]
    return lambda t: nav.estimate().position_w


class _ImuSpecificForce:
    """``()`` -> the specific force of the next sample of ``imu`` [m/s^2, body FLU]."""

    def __init__(self, imu: Imu) -> None:
        self.imu = imu

    def __call__(self) -> tuple[float, float, float]:
        return self.imu.read()[1]


class _RotorDrag:
    """``()`` -> the rotors' linear drag ``kd * sum(omega_i)`` [N/(m/s)] at their current
    speeds: the rotor-speed model's state (each rotor actuator's activation [rad/s], found
    by the vehicle's actuator names), what ESC RPM telemetry gives a PX4 vehicle."""

    def __init__(self, sim: Simulation) -> None:
        m = sim.model
        adr = [int(m.actuator_actadr[a]) for a in sim.actuator_ids]
        if adr != list(range(adr[0], adr[0] + len(adr))):
            raise ValueError(f"rotor activations must be consecutive, got addresses {adr}")
        self._act = sim.data.act[adr[0] : adr[0] + len(adr)]
        self._kd = sim.rotors.drag_coefficient

    def __call__(self) -> float:
        return self._kd * sum(self._act.tolist())


def _wind_observer(s, sim: Simulation, navigator, rng: np.random.Generator | None, i: int = 0):
    """Vehicle ``i``'s wind observer (``control.velocity.wind_estimate = "observer"``) at the
    velocity loop's rate, its accelerometer and its rotor-drag reader.

    Accelerometer: the navigator's bias-corrected specific force if it has one; else, with
    accelerometer errors (``sensors.profile = "realistic"``), an
    :class:`~standoff_mj.sensing.imu.Imu` of its own (noisy, biased, stream ``rng``) on the
    vehicle's ``imu`` site, sampled at that rate; else MuJoCo's ``imu_accel`` of the vehicle.
    Rotor drag: with a rotor-speed model, ``kd`` times the sum of the rotors' current speeds
    (:class:`_RotorDrag`); with the force-lag model ``None`` (no rotor speeds: the observer
    keeps the MJCF's drag constant, ``VehicleConstants.rotor_drag`` = 0)."""
    v = s.control.velocity
    obs = WindObserver(WindObserverParams(v.wind_time_constant, s.control.velocity_hz),
                       sim.vehicle_constants())  # fmt: skip
    rotor_drag = _RotorDrag(sim) if sim.rotors is not None else None
    if navigator is not None and hasattr(type(navigator), "specific_force_b"):
        return obs, lambda: navigator.specific_force_b, rotor_drag
    pre = vehicle_prefix(i)
    if not s.sensors.accel.ideal:
        imu = Imu(sim.model, sim.data, s.sensors.gyro, s.sensors.accel, s.control.velocity_hz,
                  rng, prefix=pre)  # fmt: skip
        return obs, _ImuSpecificForce(imu), rotor_drag
    try:
        view = sim.data.sensordata[sensor_slice(sim.model, pre + "imu_accel")]
    except ValueError as e:
        raise ValueError(
            f'control.velocity.wind_estimate = "observer" needs an accelerometer: {e} '
            '(set control.velocity.wind_estimate = "truth")'
        ) from None
    return obs, lambda: tuple(view.tolist()), rotor_drag


def _vehicle_guidance(s, i: int):
    """Vehicle ``i``'s guidance parameters: its altitude (2-D) or height (3-D) raised by
    ``i * vehicles.altitude_step`` (the separation rule)."""
    g, step = s.guidance, s.vehicles.altitude_step
    if g.dimension == 2:
        return replace(g, altitude=g.altitude + i * step)
    return replace(g, height=g.height + i * step)


def _ekf(s, sim: Simulation, cue) -> TargetEKF:
    # The size model needs the same bounding radius the camera uses (the model's).
    return TargetEKF(
        s.ekf_params(),
        CameraIntrinsics.from_model(sim.model),
        sim.target_center_offset[2],
        cue,
        target_radius_m=sim.target_radius,
    )


def _vehicle_blocks(s, sim, i, target, cue, cam_rng, gparams, *, sensor=None, estimator=None,
                    guidance=None, controller=None, pose=None):  # fmt: skip
    """Our blocks for vehicle ``i`` (those not passed): sensor, estimator, guidance,
    controller."""
    if controller is None:
        controller = Cascade.for_simulation(s.control, sim)
    if guidance is None:
        guidance = GuidanceLaw(gparams)
    truth_fed = estimator is None and s.estimation.source == "truth"
    on_frames = estimator is None or getattr(estimator, "rate_hz", None) is None
    if sensor is None and not truth_fed and on_frames:
        street = s.world.scene != "default"
        cars = distractors(s.world.scene) if street else None
        sensor = build_sensor(s.camera, sim, cam_rng, occlusion=street, pose=pose,
                              look_alikes=cars)  # fmt: skip
    if estimator is None:
        if truth_fed:
            g_rate = getattr(guidance, "rate_hz", None)
            rate = g_rate if g_rate is not None else controller.velocity_rate_hz
            estimator = TruthEstimator(target, rate)
        else:
            estimator = _ekf(s, sim, cue)
    return sensor, estimator, guidance, controller


def run_kinematic(scenario) -> Result:
    """The scenario in the paper's kinematic model (point mass or unicycle), on target truth;
    a fleet (``vehicles.count > 1``) phase-coordinated on the truth."""
    s = scenario
    t_wall = time.perf_counter()
    target = s.target.build(np.random.default_rng(s.seed).spawn(3)[2], s.duration)
    k = s.kinematic
    n_v = s.vehicles.count
    fleet = None
    if n_v > 1:
        g = s.guidance
        fleet = kinematic.simulate_fleet(
            [_vehicle_guidance(s, i) for i in range(n_v)], target,
            [start_position(s, i) for i in range(n_v)],
            PhaseCoordinator(g.speed, s.coop.gain, s.coop.speed_band, s.coop.spacing,
                             g.direction),
            1.0 / s.coop.comm_rate_hz, model=k.model, heading0=s.uav.yaw, w_max=k.w_max,
            k1=k.k1, duration=s.duration, dt=k.dt,
            drop=(s.vehicles.drop_index, s.vehicles.drop_time),
        )  # fmt: skip
        klog = fleet.vehicle(0)
    elif k.model == "unicycle":
        klog = kinematic.simulate_unicycle(
            s.guidance, target, s.uav.position[:2], s.uav.yaw, k.w_max, k.k1, s.duration, k.dt
        )
    else:
        klog = kinematic.simulate_point_mass(s.guidance, target, s.uav.position, s.duration, k.dt)
    every = max(1, int(round(1.0 / (s.output.log_hz * k.dt))))
    idx = np.arange(0, len(klog.t), every)
    fleet_cols = {"fleet_pos": (n_v, 3), "fleet_vel": (n_v, 3), "fleet_phase": (n_v,),
                  "fleet_speed": (n_v,), "fleet_est_pos": (n_v, 3)}  # fmt: skip
    buf = LogBuffer(len(idx), 0, {**SERIES, **fleet_cols})
    buf.t[:] = klog.t[idx]
    buf.uav_pos[:] = klog.uav_pos[idx]
    buf.uav_vel[:] = klog.uav_vel[idx]
    buf.vel_cmd[:] = klog.uav_vel[idx]
    buf.target_pos[:] = klog.target_pos[idx]
    buf.target_vel[:] = klog.target_vel[idx]
    buf.target_est_pos[:] = klog.target_pos[idx]
    buf.target_est_vel[:] = klog.target_vel[idx]
    buf.target_yaw[:] = np.arctan2(klog.target_vel[idx, 1], klog.target_vel[idx, 0])
    buf.uav_quat[:] = quat_from_yaw_array(klog.heading[idx])
    buf.track_status[:] = TrackStatus.TRUTH.code
    if fleet is not None:
        buf.fleet_pos[:] = fleet.fleet_pos[idx]
        buf.fleet_vel[:] = fleet.fleet_vel[idx]
        buf.fleet_speed[:] = fleet.fleet_speed[idx]
    else:
        buf.fleet_pos[:] = klog.uav_pos[idx, None]
        buf.fleet_vel[:] = klog.uav_vel[idx, None]
        buf.fleet_speed[:] = s.guidance.speed
    buf.fleet_est_pos[:] = klog.target_pos[idx, None]
    g = s.guidance
    rel = buf.fleet_pos[:, :, :2] - buf.target_pos[:, None, :2]
    buf.fleet_phase[:] = orbit_phase(rel, buf.target_vel, g.speed, g.direction)
    buf.n = len(idx)
    meta = _result.run_meta(
        s, log_hz=1.0 / (every * k.dt), physics_dt=k.dt, model=f"kinematic-{k.model}"
    )
    if fleet is not None:
        meta["min_separation"] = min_pair_distance(fleet.fleet_pos)
    log = buf.finish(meta)
    # Metrics on the full-rate record, over the same window rule as the 6-DOF run.
    return _result.finish(s, log, t_wall, metrics_log=klog, t_end=s.duration)


def run(scenario, progress: Callable[[float], None] | None = None) -> Result:
    """Run a scenario with the model it names (``6dof`` or ``kinematic``); the Result's wall
    time is the whole run's (building the model and its kernels included)."""
    t0 = time.perf_counter()
    if scenario.model == "kinematic":
        res = run_kinematic(scenario)
    else:
        res = build_rollout(scenario).run(progress)
    return replace(res, wall_time=time.perf_counter() - t0)
