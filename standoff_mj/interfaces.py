"""Block contracts: what each block of the closed loop provides, and nothing more.

The loop, per vehicle (``sim/rollout.py`` wires it, ``sim/scheduler.py`` runs it)::

    TargetMotion --TargetState--> Sensor --Detection--> Estimator --TargetEstimate-->
    Guidance --VelocitySetpoint--> FlightController --rotor thrusts [N]--> MuJoCo

Each contract is a :class:`typing.Protocol` over the frozen signals of
:mod:`standoff_mj.signals`. A block states its rate (``rate_hz``; every period must be a
whole multiple of the physics step, or the rollout refuses it naming the value), has
``reset()``, and one update that takes its inputs as arguments and returns its output: no
block reads another block's private state. Pass your own to
:func:`standoff_mj.build_rollout` (``guidance=``, ``estimator=``, ``controller=``,
``sensor=``, ``target=``); loop rates, the hand-off cue and the gimbal's first aim then
come from the blocks actually used.

A block may also fill log columns (:class:`LogSource`): it declares their names and
shapes, and returns their values; columns of :data:`standoff_mj.sim.log.SERIES` that no
block fills are NaN in ``log.npz``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

from standoff_mj.frames import Quat, Vec3
from standoff_mj.signals import (
    Detection,
    Frame,
    TargetEstimate,
    TargetState,
    VehicleState,
    VelocitySetpoint,
)

__all__ = [
    "TargetMotion",
    "Sensor",
    "Estimator",
    "Guidance",
    "FlightController",
    "LogSource",
    "Observer",
    "Navigator",
    "WorldBlock",
    "Fusion",
    "DetectionSink",
    "Coordinator",
    "SpeedCommanded",
]


@runtime_checkable
class TargetMotion(Protocol):
    """The target's true motion: a deterministic function of time.

    ``state(t)`` [s] -> :class:`TargetState` (world ENU). Random profiles draw their whole
    realisation at construction from a ``numpy.random.Generator``. The loop moves the
    target body at the rate of the blocks that read the truth (sensor, truth estimator).
    """

    def state(self, t: float) -> TargetState: ...


@runtime_checkable
class Sensor(Protocol):
    """A camera-like detector on the vehicle: truth -> :class:`Detection` (or ``None``).

    rate_hz: capture rate [Hz]. ``capture`` is called once per frame with the time [s],
    the vehicle state, the point to aim at (the estimator's prediction, world ENU [m]) and
    the true target centre (world ENU [m], to simulate what the camera sees; an estimator
    never sees it). It returns the detection due now (after any latency) or ``None``.
    """

    rate_hz: float

    def reset(self) -> None: ...

    def capture(
        self, t: float, vehicle: VehicleState, aim_w: Vec3, target_center_w: Vec3
    ) -> Detection | None: ...


@runtime_checkable
class Estimator(Protocol):
    """Target state estimator: detections -> :class:`TargetEstimate`.

    rate_hz: ``None`` for an estimator that runs on the sensor's frames (each frame:
    ``predict(t)``, then ``update(detection)`` if there is one); a rate [Hz] for one that
    needs no sensor (e.g. :class:`standoff_mj.estimation.truth.TruthEstimator`), then only
    ``predict(t)`` runs, at that rate. ``update`` returns whether the detection was
    accepted (gated). ``estimate()`` is the latest posterior; its ``status`` is a
    :class:`standoff_mj.signals.TrackStatus`. Between updates, guidance, gimbal and log use
    its constant-velocity extrapolation (:func:`standoff_mj.signals.extrapolate`).
    """

    rate_hz: float | None

    def reset(self) -> None: ...

    def predict(self, t: float) -> None: ...

    def update(self, detection: Detection) -> bool: ...

    def estimate(self) -> TargetEstimate: ...


@runtime_checkable
class Guidance(Protocol):
    """Guidance law: UAV position and target estimate -> :class:`VelocitySetpoint`.

    rate_hz: update rate [Hz], or ``None`` to run with the flight controller's velocity
    loop. Inputs world ENU: UAV position [m], target position [m] and velocity [m/s].
    """

    rate_hz: float | None

    def reset(self) -> None: ...

    def update(
        self, uav_pos_w: Vec3, target_pos_w: Vec3, target_vel_w: Vec3
    ) -> VelocitySetpoint: ...


@runtime_checkable
class FlightController(Protocol):
    """Flight controller: velocity setpoint -> rotor thrusts [N], in two loops.

    velocity_rate_hz: outer loop [Hz], ``update_velocity(state, setpoint)``.
    inner_rate_hz: inner loop [Hz], ``update_inner(quat_wb, rate_b)`` -> the four rotor
    thrust commands [N] in the model's rotor order (quat wxyz body FLU -> world ENU, body
    rates FLU [rad/s]). Anything between (attitude, rate, mixer) is the controller's own
    business: a fused attitude+rate controller is one inner loop. ``reset(yaw)`` starts
    at level hover facing ``yaw`` [rad].

    Optional fast path: ``bind_inner(quat_wb, rate_b, out, kt)`` -> a callable with no
    arguments that does what ``update_inner`` then ``Simulation.set_rotor_thrusts`` do, on
    live arrays (quat (4,), rates (3,) read; the rotors' ``ctrl`` (4,) written: thrusts [N],
    or for ``kt`` > 0 speeds sqrt(T / kt) [rad/s]), or ``None``. The loop uses it where
    ``bind_inner`` and ``update_inner`` are methods of the same object (a wrapper that
    intercepts ``update_inner`` keeps the plain path) and no navigator is flown on.
    """

    velocity_rate_hz: float
    inner_rate_hz: float

    def reset(self, yaw: float) -> None: ...

    def update_velocity(self, state: VehicleState, setpoint: VelocitySetpoint) -> object: ...

    def update_inner(self, quat_wb: Quat, rate_b: Vec3) -> tuple[float, float, float, float]: ...


@runtime_checkable
class LogSource(Protocol):
    """A block that fills log columns.

    log_columns: ``{name: shape}`` in the order ``log_row`` returns them (shape ``()`` for
    a scalar, ``(3,)`` for a vector). ``log_row(t)`` returns the flattened values at the
    log time ``t`` [s] (a tuple of floats, ``sum(prod(shape))`` long).
    """

    log_columns: dict[str, tuple[int, ...]]

    def log_row(self, t: float) -> tuple[float, ...]: ...


@runtime_checkable
class Observer(Protocol):
    """Reads the loop without changing it (a live link, real-time pacing, a monitor).

    rate_hz: how often [Hz]; ``observe(frame)`` runs last in its tick with a
    :class:`standoff_mj.signals.Frame`. A run with and without observers is bit-identical.
    Optional: ``observe_fleet(frames)`` in place of ``observe``: every vehicle's frame, in
    vehicle order (a link with one system per vehicle).
    """

    rate_hz: float

    def reset(self) -> None: ...

    def observe(self, frame: Frame) -> None: ...


@runtime_checkable
class Navigator(Protocol):
    """The vehicle's own-state estimator (an autopilot's navigation filter, e.g. PX4 EKF2).

    rate_hz: how often ``update`` runs [Hz]. ``reset(initial)`` starts it from the true
    initial state; ``update(t)`` reads its sensors (from the world it was built on: IMU,
    GNSS, magnetometer, barometer) and fuses them; ``estimate()`` is the
    :class:`VehicleState` guidance, the flight controller and the gimbal pointing fly on.
    Without a navigator (the default) they fly on the true state.
    """

    rate_hz: float

    def reset(self, initial: VehicleState) -> None: ...

    def update(self, t: float) -> None: ...

    def estimate(self) -> VehicleState: ...


@runtime_checkable
class WorldBlock(Protocol):
    """Part of the world that changes the physics between steps (a varying wind, the
    rotor-speed model's per-interval update).

    rate_hz: how often [Hz]; ``update(t)`` [s] runs after the flight controller in its tick
    (it sees the tick's rotor commands) and may write the model (``option/wind``, actuator
    parameters, ``xfrc_applied``); ``reset()`` at the run's start, after the world reset.
    A world block that is also a :class:`LogSource` adds its columns to the log.
    """

    rate_hz: float

    def reset(self) -> None: ...

    def update(self, t: float) -> None: ...


# ------------------------------------------------------------------ fleet-level blocks
@runtime_checkable
class Fusion(Protocol):
    """A fleet's shared target estimate (``coop.fusion``; :mod:`standoff_mj.estimation.fusion`).

    ``update(t)`` [s] runs at ``coop.comm_rate_hz`` after every vehicle's sensing and
    estimation; ``estimate()`` is what every vehicle then flies on and aims with (a
    :class:`~standoff_mj.signals.TargetEstimate`, world ENU). ``start(t)`` publishes the
    first estimate at the run's start, after ``reset()``. What it fuses is its own: a CI
    fusion reads each vehicle's estimates (given at construction), a central tracker takes
    their detections (:class:`DetectionSink`).
    """

    def reset(self) -> None: ...

    def start(self, t: float) -> None: ...

    def update(self, t: float) -> None: ...

    def estimate(self) -> TargetEstimate: ...


@runtime_checkable
class DetectionSink(Protocol):
    """A fusion that takes every vehicle's detections: ``send(det, t)`` right after the
    vehicle's camera delivers ``det`` at ``t`` [s] (a central tracker's inbox)."""

    def send(self, det: Detection, t: float) -> None: ...


@runtime_checkable
class Coordinator(Protocol):
    """The fleet's speed coordination (ours: ``guidance.coordination.PhaseCoordinator``).

    ``speeds(t, positions_w, estimates, active)``: at ``t`` [s], from each vehicle's believed
    position [m, world ENU], the target estimate it flies on (position [m], velocity [m/s],
    world ENU) and whether it is in the ring, every vehicle's commanded speed [m/s], set on
    its guidance (:class:`SpeedCommanded`).
    """

    def speeds(
        self,
        t: float,
        positions_w: Sequence[Vec3],
        estimates: Sequence[tuple[Vec3, Vec3]],
        active: Sequence[bool],
    ) -> list[float]: ...


@runtime_checkable
class SpeedCommanded(Protocol):
    """A guidance whose commanded speed v0 [m/s] the fleet's :class:`Coordinator` sets."""

    speed: float


# A fleet's estimate sources for a CI fusion: one per vehicle, each () -> its estimate.
EstimateSource = Callable[[], TargetEstimate]
