"""The dm_control task: a :class:`dm_control.rl.control.Task` over one rollout per episode.

:class:`StandoffPhysics` is the ``Physics`` that ``dm_control.rl.control.Environment``
steps: it holds the episode's :class:`~standoff_mj.sim.rollout.Rollout` (built by
:func:`~standoff_mj.sim.rollout.build_rollout`, over one reused
:class:`~standoff_mj.world.physics.Simulation` whose ``model``/``data`` it exposes) and
its ``step(n_sub_steps)`` is one ``Rollout.advance(n_sub_steps)``: our scheduler, not
dm_control, steps MuJoCo and runs every block at its own rate inside the control step.
``load`` makes the environment with ``n_sub_steps`` = control step / physics step, so
one ``Environment.step`` = ``task.before_step`` (the action into the loop's block) ->
``physics.step`` (the loop, one control step) -> ``task.after_step`` (reward, end).

:class:`StandoffTask` samples each episode from an
:class:`~standoff_mj.envs.episodes.EpisodeDistribution` with its own
``numpy.random.Generator`` (``random``), feeds the action through the mode's block
(:mod:`standoff_mj.envs.actions`), and returns observations
(:mod:`standoff_mj.envs.observations`) and rewards (:mod:`standoff_mj.envs.reward`).
Episode end, dm_env style: ``get_termination`` returns 0.0 (terminated: crash, divergence,
or the track searching/lost for longer than ``track_loss_limit_s``) or 1.0 (truncated:
the scenario's duration, the episode time limit, reached). The Gymnasium environment
(:mod:`standoff_mj.envs.gym_env`) drives this same task.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from dm_control.rl import control

from standoff_mj.config.scenario import Scenario
from standoff_mj.control.cascade import Cascade
from standoff_mj.envs.actions import (
    ACTION_MODES,
    ActionBounds,
    ActionGuidance,
    ActionRateController,
    VelocityLimits,
    action_bounds,
    check_action,
)
from standoff_mj.envs.episodes import EpisodeDistribution
from standoff_mj.envs.observations import dm_spec, observation
from standoff_mj.envs.reward import RewardWeights, reward, reward_terms
from standoff_mj.signals import TrackStatus
from standoff_mj.sim.rollout import Rollout, build_rollout
from standoff_mj.validate import positive
from standoff_mj.world.fleet import fleet_simulations
from standoff_mj.world.physics import Simulation
from standoff_mj.world.scenes import scenario_look_alikes, scenario_world

__all__ = ["TaskConfig", "StandoffPhysics", "StandoffTask", "control_steps"]


@dataclass(frozen=True)
class TaskConfig:
    """One environment's settings.

    action_mode: ``velocity`` or ``attitude`` (:mod:`standoff_mj.envs.actions`).
    control_dt: control step [s], a whole multiple of the physics step and of the period
    of the loop the action enters (velocity loop, or rate loop in ``attitude``).
    episodes: the episode distribution. reward: the weights. velocity_limits: bounds of
    the ``velocity`` action. track_loss_limit_s: end the episode when the track has been
    searching or lost for longer than this [s]. vehicle: the vehicle of a fleet scenario
    (``vehicles.count > 1``) the policy flies (its observation, reward and end); the others
    fly our blocks, coordinated as in a run; an index >= the episode's count is an error.
    """

    action_mode: str = "velocity"
    control_dt: float = 0.04
    episodes: EpisodeDistribution = field(default_factory=EpisodeDistribution)
    reward: RewardWeights = field(default_factory=RewardWeights)
    velocity_limits: VelocityLimits = field(default_factory=VelocityLimits)
    track_loss_limit_s: float = 10.0
    velocity_feedforward: bool = False
    vehicle: int = 0

    def __post_init__(self) -> None:
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.action_mode!r}")
        if self.velocity_feedforward and self.action_mode != "velocity":
            raise ValueError("velocity_feedforward = True needs action_mode = 'velocity'")
        positive("TaskConfig", "control_dt", self.control_dt)
        positive("TaskConfig", "track_loss_limit_s", self.track_loss_limit_s)
        v = self.vehicle
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"TaskConfig.vehicle must be an int >= 0, got {v!r}")


def control_steps(control_dt: float, physics_dt: float) -> int:
    """Physics steps per control step; ValueError naming both unless a whole multiple."""
    ratio = control_dt / physics_dt
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"control_dt = {control_dt!r} s must be a whole multiple of the physics step "
            f"{physics_dt:g} s"
        )
    return n


class StandoffPhysics(control.Physics):
    """The episode's rollout as dm_control ``Physics`` (module docstring).

    ``model``, ``data``: the MuJoCo model and data of the episode's world; ``rollout``: the
    episode's rollout (None before the first). ``detection``: the newest detection of the
    policy's vehicle delivered in the last step, ``(u [px], v [px], size [px], accepted
    0/1)``, or None; ``detection_is_outlier``: its truth flag (for ``info`` only).

    Without ``sim``, each episode flies its scenario's world (:meth:`use_world`: scene,
    rotor model, vehicle count, traffic), built once per distinct world and reused; a
    ``sim`` given is flown by every episode (``build_rollout`` refuses a scenario whose
    rotor model or vehicle count it does not have).
    """

    def __init__(self, sim: Simulation | None = None) -> None:
        self._worlds: dict | None = None if sim is not None else {}
        self.sim = sim if sim is not None else Simulation()
        if self._worlds is not None:  # Simulation() loads the default scenario's world
            self._worlds[_world_key(Scenario())] = self.sim
        self._rollout: Rollout | None = None
        self._vehicle = 0
        self._period = 1  # the action loop's period [steps]; control steps must be multiples
        self.detection: tuple[float, float, float, float] | None = None
        self.detection_is_outlier = False

    model = property(lambda self: self.sim.model, doc="The MuJoCo model (MjModel).")
    data = property(lambda self: self.sim.data, doc="The MuJoCo data (MjData).")

    @property
    def rollout(self) -> Rollout | None:
        """The episode's rollout (None before the first episode)."""
        return self._rollout

    def use_world(self, scenario) -> Simulation:
        """The Simulation of ``scenario``'s world, made this physics' ``sim`` (built the
        first time that world is asked for; a ``sim`` given at construction stays)."""
        if self._worlds is None:
            return self.sim
        key = _world_key(scenario)
        sim = self._worlds.get(key)
        if sim is None:
            sim = self._worlds[key] = Simulation(
                scenario_world(scenario), movers=scenario_look_alikes(scenario)
            )
        self.sim = sim
        return sim

    def begin(self, rollout: Rollout, loop_period: int, vehicle: int = 0) -> None:
        """Start ``rollout`` (t = 0); ``loop_period`` [steps]: the loop the action enters;
        ``vehicle``: the chain whose detections :attr:`detection` reports."""
        rollout.start()
        self._rollout = rollout
        self._vehicle = int(vehicle)
        self._period = int(loop_period)
        self.detection = None
        self.detection_is_outlier = False

    def step(self, n_sub_steps: int = 1) -> None:
        """One control step: ``Rollout.advance(n_sub_steps)`` (fewer steps if it stops)."""
        ro = self._rollout
        if ro is None:
            raise RuntimeError("StandoffPhysics.step before an episode started (reset first)")
        n = int(n_sub_steps)
        if n != n_sub_steps or n < 1 or n % self._period:
            raise ValueError(
                f"a control step must be a whole multiple of the action loop's period "
                f"({self._period} physics steps), got n_sub_steps = {n_sub_steps!r}"
            )
        chain = ro.chains[self._vehicle]
        before = chain.latest_det
        ro.advance(n)
        self.detection, self.detection_is_outlier = None, False
        latest = chain.latest_det
        if latest is not None and latest is not before:
            det, accepted = latest
            self.detection = (det.u_px, det.v_px, det.size_px, 1.0 if accepted else 0.0)
            self.detection_is_outlier = det.is_outlier

    def time(self) -> float:
        """Simulation time [s]."""
        return float(self.sim.data.time)

    def timestep(self) -> float:
        """The physics step [s] (from the MJCF)."""
        return self.sim.dt

    def reset(self) -> None:
        """Drop the last episode's rollout (a rollout runs once; the task builds the next)."""
        self._rollout = None

    def after_reset(self) -> None:
        """Nothing: ``Rollout.start`` has reset the world."""


def _world_key(scenario) -> tuple:
    """What makes two scenarios' MuJoCo worlds the same."""
    s = scenario
    return (s.world.scene, s.rotors.model, s.vehicles.count, repr(s.traffic),
            s.world.scene_cars, s.world.building_colors, s.world.street)  # fmt: skip


def _generator(random) -> np.random.Generator:
    if isinstance(random, np.random.Generator):
        return random
    if random is None or (isinstance(random, (int, np.integer)) and not isinstance(random, bool)):
        return np.random.default_rng(random)
    raise ValueError(
        f"random must be None, an int seed or a numpy.random.Generator, got {random!r}"
    )


class StandoffTask(control.Task):
    """Standoff tracking as a dm_control task (module docstring).

    config: :class:`TaskConfig`; random: None, an int seed or a ``numpy.random.Generator``
    (the episode draws). After each step: ``terms`` (unweighted reward terms), ``info()``
    (truth and diagnostics); at the episode's end ``result`` (the rollout's
    :class:`~standoff_mj.sim.result.Result`: log, metrics, status) and ``end_reason``.
    """

    def __init__(self, config: TaskConfig | None = None, random=None) -> None:
        self.config = config if config is not None else TaskConfig()
        self.random = _generator(random)
        self._bounds: ActionBounds | None = None
        self.scenario = None
        self.result = None
        self.end_reason: str | None = None
        self._discount: float | None = None

    # ------------------------------------------------------------------ specs
    def _bounds_for(self, scenario, sim: Simulation) -> ActionBounds:
        c = self.config
        return action_bounds(c.action_mode, scenario, sim.rotor_thrust_max, c.velocity_limits,
                             c.velocity_feedforward)  # fmt: skip

    def bounds(self, physics: StandoffPhysics) -> ActionBounds:
        """The action bounds (from the first scenario of the distribution and its MJCF)."""
        if self._bounds is None:
            c = self.config
            first = c.episodes.resolved(c.episodes.scenarios[0], ())
            self._bounds = self._bounds_for(first, physics.use_world(first))
        return self._bounds

    def action_spec(self, physics: StandoffPhysics):
        """``BoundedArray((4,) or (7,), float64)`` in SI units (:mod:`standoff_mj.envs.actions`)."""
        from dm_env import specs

        b = self.bounds(physics)
        parts = [f"{n} [{u}]" for n, u in zip(b.names, b.units, strict=True)]
        name = f"{b.mode}: {', '.join(parts)}"
        return specs.BoundedArray((len(b.names),), np.float64, b.low, b.high, name=name)

    def observation_spec(self, physics: StandoffPhysics) -> dict:
        """The observation's specs (:func:`standoff_mj.envs.observations.dm_spec`)."""
        return dm_spec()

    # ------------------------------------------------------------------ episode
    def initialize_episode(self, physics: StandoffPhysics) -> None:
        """Draw the next episode's scenario and start its rollout."""
        self.begin_episode(physics, self.config.episodes.sample(self.random))

    def begin_episode(self, physics: StandoffPhysics, scenario) -> None:
        """Build and start the rollout of ``scenario`` (its blocks, ours but for the
        action's block), checking the control step against its loop rates."""
        c = self.config
        b = self.bounds(physics)
        sim = physics.use_world(scenario)
        k, n_vehicles = c.vehicle, scenario.vehicles.count
        if k >= n_vehicles:
            raise ValueError(
                f"TaskConfig.vehicle = {k} but scenario {scenario.name!r} has "
                f"vehicles.count = {n_vehicles} (vehicles 0 .. {n_vehicles - 1})"
            )
        nb = self._bounds_for(scenario, sim)
        if not (np.array_equal(nb.low, b.low) and np.array_equal(nb.high, b.high)):
            raise ValueError(
                f"scenario {scenario.name!r} gives other action bounds ({nb.low}..{nb.high}) "
                f"than the environment's spec ({b.low}..{b.high}): one environment needs one "
                "action box (same control.attitude limits in every episode)"
            )
        n = control_steps(c.control_dt, sim.dt)
        if round(scenario.duration / sim.dt) % n:
            raise ValueError(
                f"scenario {scenario.name!r}: duration {scenario.duration!r} s is not a whole "
                f"number of control steps of {c.control_dt!r} s"
            )
        vel_dt = 1.0 / scenario.control.velocity_hz
        guidance = ActionGuidance(vel_dt, scenario.uav.yaw)
        if c.action_mode == "velocity":
            ro = build_rollout(scenario, guidance={k: guidance}, sim=sim)
            period, loop = ro.periods["guidance"], "velocity loop (control.velocity_hz)"
            self._block = guidance
        else:
            own = fleet_simulations(n_vehicles, first=sim)[k]  # vehicle k's actuators
            ctrl = ActionRateController(Cascade.for_simulation(scenario.control, own))
            ro = build_rollout(scenario, guidance={k: guidance}, controller={k: ctrl}, sim=sim)
            period, loop = ro.periods["inner"], "rate loop (control.rate_hz)"
            self._block = ctrl
        if n % period:
            raise ValueError(
                f"control_dt = {c.control_dt!r} s must be a whole multiple of the {loop} "
                f"period {period * sim.dt:g} s"
            )
        self.scenario = scenario
        self.n_sub_steps = n
        self.control_dt = n * sim.dt
        self._hover_rotor = sim.mass * sim.gravity / 4.0
        self.result = None
        self.end_reason = None
        self._discount: float | None = None
        self._reward = 0.0
        self._t_held = 0.0  # last time the track was held (tracking, coasting, truth)
        physics.begin(ro, period, k)
        self._frame = ro.frame(k)
        self.terms = reward_terms(self._frame, scenario.guidance, self._hover_rotor)

    def before_step(self, action, physics: StandoffPhysics) -> None:
        """Check ``action`` against the spec (:class:`ActionError` naming the component)
        and hand it to the mode's block."""
        if physics.rollout is None or self._discount is not None:
            raise RuntimeError("the episode has ended: reset the environment first")
        a = check_action(action, self.bounds(physics))
        if self.config.action_mode == "velocity":
            ff = (a[4], a[5], a[6]) if len(a) == 7 else (0.0, 0.0, 0.0)
            self._block.set_action((a[0], a[1], a[2]), a[3], ff)
        else:
            self._block.set_action(a[0], (a[1], a[2], a[3]))

    def after_step(self, physics: StandoffPhysics) -> None:
        """Reward terms, episode end and, at the end, the rollout's result."""
        ro = physics.rollout
        f = self._frame = ro.frame(self.config.vehicle)
        self.terms = t = reward_terms(f, self.scenario.guidance, self._hover_rotor)
        status = TrackStatus(f.estimate.status)
        if status not in (TrackStatus.SEARCHING, TrackStatus.LOST):
            self._t_held = f.t
        lost_for = f.t - self._t_held
        crashed = ro.stopped is not None
        if crashed:
            self._discount, self.end_reason = 0.0, ro.stopped[1]
        elif lost_for > self.config.track_loss_limit_s:
            self._discount = 0.0
            self.end_reason = (
                f"track {status.value} for {lost_for:.2f} s > track_loss_limit_s = "
                f"{self.config.track_loss_limit_s:g} s at t = {f.t:.2f} s"
            )
        elif ro.steps >= ro.n_steps:
            self._discount, self.end_reason = 1.0, "time limit"
        self._reward = reward(t, self.config.reward, self.scenario.guidance.radius,
                              self.control_dt, crashed)  # fmt: skip
        if self._discount is not None:
            self.result = ro.finish()

    def get_observation(self, physics: StandoffPhysics) -> dict[str, np.ndarray]:
        """The observation dict (:mod:`standoff_mj.envs.observations`)."""
        return observation(self._frame, physics.detection)

    def get_reward(self, physics: StandoffPhysics) -> float:
        """The last control step's reward (:mod:`standoff_mj.envs.reward`)."""
        return self._reward

    def get_termination(self, physics: StandoffPhysics) -> float | None:
        """None while running; 0.0 terminated (crash, divergence, track loss); 1.0 the time
        limit (truncation)."""
        return self._discount

    @property
    def terminated(self) -> bool:
        """The episode ended by crash, divergence or track loss."""
        return self._discount == 0.0

    @property
    def truncated(self) -> bool:
        """The episode reached its time limit."""
        return self._discount == 1.0

    def info(self, physics: StandoffPhysics) -> dict:
        """Truth and diagnostics (never in the observation): time [s], true target state
        [m, m/s world ENU], signed standoff and height errors [m], the reward terms, the
        track status, whether the last detection was false; at the end, the run status,
        the reason and the rollout's metrics (``Metrics.to_dict()``)."""
        f = self._frame
        t = self.terms
        out = {
            "t": float(f.t),
            "target_truth_position_w": np.array(f.target.position_w, dtype=np.float64),
            "target_truth_velocity_w": np.array(f.target.velocity_w, dtype=np.float64),
            "standoff_error_m": t["standoff_error_m"],
            "height_error_m": t["height_error_m"],
            "effort": t["effort"],
            "track_lost": t["lost"],
            "track_status": TrackStatus(f.estimate.status).value,
            "detection_is_outlier": physics.detection_is_outlier,
            "scenario": self.scenario.name,
            "scenario_seed": self.scenario.seed,
            "vehicle": self.config.vehicle,
        }
        ro = physics.rollout
        if ro is not None and len(ro.chains) > 1:  # every vehicle's true position [m, ENU]
            out["fleet_position_w"] = np.array(
                [c.tick_state().position_w for c in ro.chains], dtype=np.float64
            )
        if self.result is not None:
            out["end_reason"] = self.end_reason
            out["status"] = self.result.status
            m = self.result.metrics
            out["metrics"] = m.to_dict() if m is not None else None
        return out
