"""The closed loop of one run.

:class:`Rollout` holds one :class:`~standoff_mj.sim.chain.VehicleChain` per vehicle over
one MuJoCo world (``vehicles.count``, :mod:`standoff_mj.world.fleet`), the fleet's blocks
(fusion, coordination) and the world blocks; it turns them into scheduler tasks, runs them
with :class:`standoff_mj.sim.scheduler.Scheduler` and packs the log from the columns the
blocks declare (:mod:`standoff_mj.sim.log_sources`, :mod:`standoff_mj.sim.fleet_log`).
:func:`standoff_mj.sim.build.build_rollout` wires it (served here too, as before the split);
:mod:`standoff_mj.sim.result` computes status and metrics.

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
from collections.abc import Callable, Sequence
from functools import reduce

import mujoco
import numpy as np

from standoff_mj.config.envelope import mean_wind_at
from standoff_mj.control import inner_kernel
from standoff_mj.guidance.coordination import orbit_phase
from standoff_mj.interfaces import (
    Coordinator,
    DetectionSink,
    Fusion,
    LogSource,
    Observer,
    TargetMotion,
    WorldBlock,
)
from standoff_mj.sensing.camera import CameraIntrinsics, back_project_to_plane
from standoff_mj.signals import Detection, Frame, extrapolate
from standoff_mj.sim import fleet_log, instep
from standoff_mj.sim import result as _result
from standoff_mj.sim.chain import VehicleChain
from standoff_mj.sim.health import HealthMonitor
from standoff_mj.sim.instep import InStepPhysics
from standoff_mj.sim.log import Log, LogBuffer
from standoff_mj.sim.log_sources import (
    estimate_source,
    fleet_source,
    setpoint_source,
    target_source,
    vehicle_source,
)
from standoff_mj.sim.placement import start_position
from standoff_mj.sim.result import Result
from standoff_mj.sim.scheduler import Scheduler, Task, period_steps
from standoff_mj.world.physics import Simulation
from standoff_mj.world.wind import WindField

__all__ = ["Rollout", "TargetTruth"]  # build_rollout, run, run_kinematic: served lazily (below)


class TargetTruth:
    """``truth(t)`` -> the target's true state at ``t`` [s]: the one of this tick (moved
    once by the rollout's target task, shared by every block that reads the truth), else
    ``target.state(t)``."""

    def __init__(self, target: TargetMotion) -> None:
        self.target = target
        self._ts = None

    def move(self, t: float):
        """The state at ``t`` [s], kept as this tick's."""
        self._ts = ts = self.target.state(t)
        return ts

    def __call__(self, t: float):
        ts = self._ts
        return ts if ts is not None and ts.t == t else self.target.state(t)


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
        truth: TargetTruth,
        chains: Sequence[VehicleChain],
        cue: tuple[float, float, float],
        observers: Sequence[Observer] = (),
        fusion: Fusion | None = None,
        coordinator: Coordinator | None = None,
        world: Sequence[WorldBlock] = (),
        vehicle_world: Sequence[Sequence[WorldBlock]] = (),
    ) -> None:
        self.scenario = s = scenario
        self.sim = sim
        self._target = target
        self._truth = truth
        self.cue = cue
        dt = sim.dt
        self.chains: tuple[VehicleChain, ...] = tuple(chains)
        self._c0 = c0 = self.chains[0]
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
        n_det = self.n_steps // p["sensor"] + 2 if c0.sensor is not None else 0
        self._sources: list[LogSource] = [vehicle_source(c0), target_source(self._truth)]
        self._sources += [setpoint_source(c0), estimate_source(c0)]
        # The world blocks of the whole world (wind), then each vehicle's (its rotor-speed
        # model), in vehicle order: all run after the controllers.
        own_world = [tuple(vw) for vw in vehicle_world]
        self._world = (*world, *(wb for vw in own_world for wb in vw))
        for i, wb in enumerate(self._world):
            p[f"world{i}"] = period_steps(f"{type(wb).__name__}.rate_hz", wb.rate_hz, dt)
        first_world = own_world[0] if own_world else ()
        for block in (c0.controller, c0.sensor, c0.navigator, c0.wind_observer, c0.guidance,
                      c0.estimator, *world, *first_world, coordinator):  # fmt: skip
            if isinstance(block, LogSource):
                self._sources.append(block)
        self._sources.append(fleet_source(self.chains))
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
        # A controller that is disarmed, taking off or landing (the offboard endpoint's
        # arming switch) says so: ground contact is then a landing, not a crash.
        self._grounded = [_grounded_reader(c.controller, c.guidance) for c in self.chains]
        # A frame's optional parts, resolved once (runtime Protocol checks cost ~10 us).
        self._rotor_src = [_column_reader(c.controller, "rotor_cmd") for c in self.chains]
        self._gimbal_src = [_column_reader(c.sensor, "gimbal") for c in self.chains]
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

    # ------------------------------------------------------------------ world tasks
    def _task_target(self) -> None:
        ts = self._truth.move(self._data.time)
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
            c0 = self._c0
            self._stop = self.health.check(c0.tick_state(), self.buf.n,
                                           grounded=self._grounded[0]())  # fmt: skip
            if len(self.chains) > 1:
                self._fleet_health()

    def _fleet_health(self) -> None:
        # Every other vehicle's crash ends the run too; the separation of every pair.
        pos = [c.tick_state().position_w for c in self.chains]
        for c in self.chains[1:]:
            if self._stop is None:
                self._stop = self.health.check(c.tick_state(), 1, vehicle=c.index,
                                               grounded=self._grounded[c.index]())  # fmt: skip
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
        air = s.guidance.wind == "observer"
        for c in chains:
            pos.append(c.nav_state().position_w)
            e = c.flown()
            v = e.velocity_w
            if air:
                # With the wind term a vehicle flies v0 relative to the air around a target
                # that moves at v_t - w there: the phase it traverses uniformly is that one.
                w = c.wind_w
                v = (v[0] - w[0], v[1] - w[1], v[2])
            est.append((extrapolate(e, t), v))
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
            if hasattr(ob, "observe_fleet"):  # every vehicle's frame (one system each)
                fn = lambda ob=ob: ob.observe_fleet(self.frames())  # noqa: E731
            else:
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
        s = self.scenario
        g = s.guidance
        rel = b.fleet_pos[:n, :, :2] - b.target_pos[:n, None, :2]
        vt = b.target_vel[:n]
        if g.wind == "observer":
            # Relative to the air (the mean wind at the flight altitude, as the coordinator
            # flies it on the observer's estimate): see _task_coordination.
            w = mean_wind_at(s.wind, g.altitude if g.dimension == 2 else g.height)
            vt = vt - np.array([w[0], w[1], 0.0])
        b.fleet_phase[:n] = orbit_phase(rel, vt, g.speed, g.direction)

    def meta(self) -> dict:
        """The log's metadata (:func:`standoff_mj.sim.result.run_meta`)."""
        s = self.scenario
        meta = _result.run_meta(s, log_hz=s.output.log_hz, physics_dt=self.sim.dt, model="6dof")
        if len(self.chains) > 1:
            meta["min_separation"] = self.min_separation
        for ob in self._observers:  # a link that records what it did (the offboard endpoint)
            more = getattr(ob, "meta", None)
            if callable(more):
                meta.update(more())
        events = _failsafe_events(self.chains)
        if events:  # every failsafe action with its reason and time (standoff_mj.faults)
            meta["failsafe_events"] = "; ".join(events)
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
    def frame(self, vehicle: int = 0) -> Frame:
        """What the loop holds now (an observer's input) for ``vehicle`` (an index of
        ``chains``): its state, the target truth, the estimate it flies on (extrapolated to
        now), its rotor commands [N] and gimbal angles [rad] (``None`` if its blocks do not
        report them)."""
        t = self._data.time
        c = self.chains[vehicle]
        st = c.tick_state()
        e = c.flown()
        rotors = self._rotor_src[vehicle]
        gimbal = self._gimbal_src[vehicle]
        return Frame(t, st, self._truth(t), e, extrapolate(e, t),
                     rotors(t) if rotors is not None else None,
                     gimbal(t) if gimbal is not None else None)  # fmt: skip

    def frames(self) -> list[Frame]:
        """:meth:`frame` of every vehicle, in vehicle order."""
        return [self.frame(i) for i in range(len(self.chains))]

    @property
    def latest_detection(self) -> tuple[Detection, bool] | None:
        """Vehicle 0's newest detection and whether its estimator accepted it (None before
        the first)."""
        return self._c0.latest_det


def _never() -> bool:
    return False


def _grounded_reader(*blocks) -> Callable[[], bool]:
    """Whether any of ``blocks`` (a vehicle's controller, its guidance) says
    ``may_touch_ground`` now (always False where none has the attribute)."""
    says = [b for b in blocks if hasattr(b, "may_touch_ground")]
    if not says:
        return _never
    return lambda: any(b.may_touch_ground for b in says)


def __getattr__(name: str):
    # The building and running functions moved to sim.build and sim.kinematic_run; their
    # old home still serves them (``from standoff_mj.sim.rollout import build_rollout``).
    if name in ("build_rollout", "run"):
        from standoff_mj.sim import build

        return getattr(build, name)
    if name == "run_kinematic":
        from standoff_mj.sim.kinematic_run import run_kinematic

        return run_kinematic
    if name == "start_position":
        return start_position
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _failsafe_events(chains) -> list[str]:
    """``"v<i> <t> s: <text>"`` for every event of every vehicle's failsafe blocks (a
    guidance or controller wrapper with ``events`` or ``disarmed_at``, down its ``inner``
    chain), in time order."""
    out = []
    for i, c in enumerate(chains):
        for block in (c.guidance, c.controller):
            while block is not None:
                own = getattr(block, "__dict__", {})
                for t, text in own.get("events", ()):
                    out.append((t, f"v{i} {t:.2f} s: {text}"))
                if own.get("disarmed_at") is not None:
                    t = own["disarmed_at"]
                    out.append((t, f"v{i} {t:.2f} s: disarmed on the ground"))
                block = own.get("inner")
    return [text for _, text in sorted(out)]


def _column_reader(block, name: str):
    """``block.log_row`` if ``block`` is a LogSource whose first column is ``name`` (the
    controller's ``rotor_cmd``, the camera's ``gimbal``), else None."""
    if not isinstance(block, LogSource):
        return None
    cols = list(block.log_columns)
    return block.log_row if cols and cols[0] == name else None
