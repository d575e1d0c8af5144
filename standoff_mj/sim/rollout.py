"""The closed loop of one run, and its step-wise API.

:class:`Rollout` holds one :class:`~standoff_mj.sim.chain.VehicleChain` per vehicle over
one MuJoCo world (``vehicles.count``, :mod:`standoff_mj.world.fleet`), the fleet's blocks
(fusion, coordination) and the world blocks; it turns them into scheduler tasks and runs
them with :class:`standoff_mj.sim.scheduler.Scheduler` (:meth:`Rollout.run`, or
:meth:`~Rollout.start`, :meth:`~Rollout.advance`, :meth:`~Rollout.finish`). Its jobs live
beside it: wiring in :mod:`standoff_mj.sim.build` (each vehicle by
:mod:`standoff_mj.sim.vehicle`), the world's tasks in :mod:`standoff_mj.sim.world_tasks`,
health in :mod:`standoff_mj.sim.health`, the log's sources, buffers and post-processing in
:mod:`standoff_mj.sim.log_layout`, the in-step inner loop in :mod:`standoff_mj.sim.instep`;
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

from standoff_mj.interfaces import (
    Coordinator,
    DetectionSink,
    Fusion,
    LogSource,
    Observer,
    TargetMotion,
    WorldBlock,
)
from standoff_mj.sensing.camera import CameraIntrinsics
from standoff_mj.signals import Detection, Frame, extrapolate
from standoff_mj.sim import instep, log_layout
from standoff_mj.sim import result as _result
from standoff_mj.sim.chain import VehicleChain
from standoff_mj.sim.health import FleetHealth
from standoff_mj.sim.log import Log
from standoff_mj.sim.placement import start_position
from standoff_mj.sim.result import Result
from standoff_mj.sim.scheduler import Scheduler, Task, period_steps
from standoff_mj.sim.world_tasks import TargetTruth, coordinate, world_block_tasks
from standoff_mj.world.physics import Simulation

__all__ = ["Rollout", "TargetTruth"]  # build_rollout, run, run_kinematic: served lazily (below)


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
        # The world blocks of the whole world (wind), then each vehicle's (its rotor-speed
        # model), in vehicle order: all run after the controllers.
        own_world = [tuple(vw) for vw in vehicle_world]
        self._world = (*world, *(wb for vw in own_world for wb in vw))
        for i, wb in enumerate(self._world):
            p[f"world{i}"] = period_steps(f"{type(wb).__name__}.rate_hz", wb.rate_hz, dt)
        self._sources = log_layout.log_sources(self.chains, truth, world, own_world, coordinator)
        self.buf = log_layout.log_buffers(self._sources, self.chains, self.n_steps, p)
        self._rows = [src.log_row for src in self._sources]
        self.health = FleetHealth(sim, self.chains)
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
            self._stop = self.health.check(self._data.time, self.buf.n)

    def _task_fusion(self) -> None:
        self._fusion.update(self._data.time)

    def _task_coordination(self) -> None:
        coordinate(self.scenario, self.chains, self._coordinator, self._data.time)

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
        # After the controllers: a world block sees this tick's rotor commands.
        return out + world_block_tasks(self._world, self.chains, self.sim.data, p)

    # ------------------------------------------------------------------ run
    def meta(self) -> dict:
        """The log's metadata (:func:`standoff_mj.sim.log_layout.run_meta`)."""
        return log_layout.run_meta(self.scenario, self.sim.dt, self.chains, self._observers,
                                   self._world, self.health.min_separation)  # fmt: skip

    @property
    def min_separation(self) -> float:
        """The closest two vehicles came so far [m] (inf: one vehicle)."""
        return self.health.min_separation

    @property
    def min_separation_at(self) -> tuple[float, int, int] | None:
        """``(t [s], i, j)`` of :attr:`min_separation`."""
        return self.health.min_separation_at

    def _log(self) -> Log:
        log_layout.orbit_phases(self.buf, self.scenario)
        return log_layout.fleet_events(self.buf.finish(self.meta()), self.chains, self._target,
                                       self.intrinsics, self._center_dz)  # fmt: skip

    def partial_log(self) -> Log:
        """The log of the samples written so far (after a failure inside :meth:`run`)."""
        return self._log()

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
        self._task_target()
        for c in self.chains:
            c.first_estimate()
        if self._fusion is not None:
            self._fusion.reset()
            self._fusion.start(sim.data.time)
        tasks, self._physics = instep.split_tasks(
            self.sim, self.chains, bool(self._world), self.periods["inner"], self.tasks()
        )
        self._scheduler = Scheduler(sim.model, sim.data, tasks, self._physics)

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
            log_layout.back_project(self.buf, self._target, self.intrinsics, self._center_dz)
        if self._physics is not None:
            self._physics.close()
        log = self._log()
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


def _column_reader(block, name: str):
    """``block.log_row`` if ``block`` is a LogSource whose first column is ``name`` (the
    controller's ``rotor_cmd``, the camera's ``gimbal``), else None."""
    if not isinstance(block, LogSource):
        return None
    cols = list(block.log_columns)
    return block.log_row if cols and cols[0] == name else None
