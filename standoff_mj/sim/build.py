"""The composition root: :func:`build_rollout` wires a :class:`~standoff_mj.sim.rollout.Rollout`.

It builds every vehicle's chain from the scenario (sensor, navigator, camera pose, estimator,
guidance, controller, wind observer; its own random streams), unless you pass your own
blocks (one for vehicle 0, or ``{vehicle index: block}``; contracts in
:mod:`standoff_mj.interfaces`), then the fleet-level blocks (fusion, phase coordination) and
the world blocks (a varying wind; each vehicle's rotor-speed model). :func:`run` runs a
scenario with the model it names.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

import numpy as np

from standoff_mj.estimation.fusion import CentralFusion, CIFusion
from standoff_mj.estimation.initiation import GatedInitiation
from standoff_mj.estimation.nav import navigator_from_scenario
from standoff_mj.estimation.truth import TruthEstimator
from standoff_mj.faults.inject import fault_wraps
from standoff_mj.guidance.coordination import PhaseCoordinator
from standoff_mj.interfaces import (
    Coordinator,
    Estimator,
    FlightController,
    Fusion,
    Guidance,
    Navigator,
    Observer,
    Sensor,
    SpeedCommanded,
    TargetMotion,
    WorldBlock,
)
from standoff_mj.sensing.magnetometer import Magnetometer
from standoff_mj.sim.chain import VehicleChain
from standoff_mj.sim.kinematic_run import run_kinematic
from standoff_mj.sim.loss import search_on_shared
from standoff_mj.sim.result import Result
from standoff_mj.sim.rollout import Rollout, TargetTruth
from standoff_mj.sim.vehicle import VehicleStreams, build_vehicle, target_ekf
from standoff_mj.world.air import FleetAir
from standoff_mj.world.fleet import fleet_simulations, vehicle_names
from standoff_mj.world.physics import Simulation
from standoff_mj.world.rotors import RotorSpeedModel
from standoff_mj.world.scenes import scenario_look_alikes, scenario_world
from standoff_mj.world.wind import WindField

__all__ = ["build_rollout", "run"]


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
    wrap: Mapping[str, Callable[[int, object, Simulation], object]] | None = None,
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

    ``wrap`` (``{kind: fn}``, kinds "sensor", "estimator", "guidance", "controller",
    "navigator"): each
    vehicle's block of that kind, ours or given (after loss handling), is replaced by
    ``fn(vehicle index, block, vehicle's Simulation)``: a decorator around every vehicle's
    chain, e.g. the offboard endpoint's arming switch (:mod:`standoff_mj.links.offboard`);
    kind "world" gets and returns the list of the vehicle's own world blocks (its rotor
    model), one for one (a wrapper in place of a block: every vehicle's columns stack);
    ``wrap["scene"](-1, world blocks, sim)`` the list of the whole world's (a gust);
    ``wrap["coordinator"](-1, coordinator, sim)`` the fleet's coordinator; ``wrap["fleet"](-1,
    rollout, sim)`` is called on the built rollout (its return value unused).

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
    wrap = dict(wrap or {})
    for k in wrap:
        if k not in (*args, *_FLEET_WRAPS):
            raise ValueError(f"wrap: unknown block kind {k!r} (one of {', '.join(args)}, "
                             f"{', '.join(_FLEET_WRAPS)})")  # fmt: skip
    kinds = tuple(given)
    guidance, estimator, controller, sensor = (given[k].get(0) for k in kinds)
    if sim is None:
        # The scene, its shipped look-alikes and the scenario's [[traffic]], moved together.
        sim = Simulation(scenario_world(s), movers=scenario_look_alikes(s))
    else:
        _check_world(s, sim)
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
    (fault_rng,) = rng.spawn(1)  # [[faults]]' own draws (gnss_degraded), after every other
    if s.faults:
        esc = s.rotors.thrust_map == "esc"
        wrap = _compose(
            fault_wraps(s.faults, fault_rng, n, s.failsafe, esc, s.coop.comm_rate_hz), wrap
        )
    # Each vehicle's own streams: camera, navigator, camera pose, wind observer's IMU.
    streams = [VehicleStreams(cam_rng, nav_rng, pose_rng, wind_obs_rng)] + [
        VehicleStreams(extra[i], nav_rngs[i - 1][0], nav_rngs[i - 1][1], obs_rngs[i - 1])
        for i in range(1, n)
    ]
    navs = _per_vehicle("navigator", navigator, n)
    for i in range(n):
        if i not in navs and s.navigation.source == "estimate":
            navs[i] = navigator_from_scenario(s, sims[i], streams[i].nav)
    # The magnetometers that see the motor current (issue #25), before any wrapper: a
    # power train's currents are theirs once the rotor models exist (below).
    mags = {
        i: nv.mag
        for i, nv in navs.items()
        if isinstance(getattr(nv, "mag", None), Magnetometer)
        and getattr(nv.mag.spec, "interference_t_per_a", 0.0)
    }
    if target is None:
        target = s.target.build(target_rng, s.duration)
    cue = _cue(s, target, cue_rng)
    truth = TargetTruth(target)
    if n == 1 and (fusion is not None or coordinator is not None):
        raise ValueError("fusion= and coordinator= are a fleet's blocks: vehicles.count = 1")
    chains = [
        build_vehicle(
            s,
            sims[i],
            i,
            truth,
            cue,
            streams[i],
            navs.get(i),
            {k: given[k].get(i) for k in kinds},
            wrap,
        )  # fmt: skip
        for i in range(n)
    ]
    fusion = _fusion(s, chains, cue, extra[0] if n > 1 else None) if fusion is None else fusion
    if fusion is not None and s.search.enabled:
        # A vehicle flies the fused estimate, so it searches when that one is lost.
        for ch in chains:
            search_on_shared(ch.guidance, fusion)
    if fusion is not None and s.initiation.enabled:
        # A vehicle's new track must agree with the fleet's while the fleet has one.
        for ch in chains:
            if isinstance(ch.estimator, GatedInitiation):
                ch.estimator.fleet = fusion
    if coordinator is None and n > 1:
        for ch in chains:
            if not isinstance(ch.guidance, SpeedCommanded):
                raise ValueError(
                    f"{type(ch.guidance).__name__} has no 'speed' attribute: a fleet's phase "
                    "coordinator sets each vehicle's speed through it"
                )
        g0, c = s.guidance, s.coop
        coordinator = PhaseCoordinator(g0.speed, c.gain, c.speed_band, c.spacing, g0.direction)
    vehicle_world: list[list[WorldBlock]] = []
    air = None  # a fleet's per-vehicle air, after every block that writes the wind
    if world is None:
        world = []
        wind = s.wind
        if wind.varies:
            sims = [ch.sim for ch in chains]
            air = FleetAir(sims, wind.update_hz) if n > 1 else None
            world.append(WindField(wind, sim, s.duration, wind_rng, sims, air))
        if sim.rotors is not None:
            # Each vehicle's rotors, at its own controller's inner rate.
            r = s.rotors
            vehicle_world = [
                [
                    RotorSpeedModel(
                        ch.sim,
                        ch.controller.inner_rate_hz,
                        r.tau_up,
                        r.tau_down,
                        r.thrust_map,
                        r.battery_soc,
                        r.thrust_model_factor,
                        None if air is None else air.wind_w[i],
                    )
                ]  # fmt: skip
                for i, ch in enumerate(chains)
            ]
    for i, mag in mags.items():
        rm = vehicle_world[i][0] if i < len(vehicle_world) else None
        if isinstance(rm, RotorSpeedModel) and rm.power is not None:
            mag.current_source = lambda rm=rm: rm.motor_current
    if "world" in wrap and vehicle_world:  # each vehicle's own world blocks, kind for kind
        sizes = [len(b) for b in vehicle_world]
        pairs = enumerate(zip(vehicle_world, chains, strict=True))
        vehicle_world = [list(wrap["world"](i, list(b), ch.sim)) for i, (b, ch) in pairs]
        if [len(b) for b in vehicle_world] != sizes:
            raise ValueError("wrap['world'] must keep each vehicle's world blocks, one for one")
    if "scene" in wrap:  # the whole world's blocks (after the wind field)
        world = list(wrap["scene"](-1, list(world), sim))
    if air is not None:
        world = [*world, air]
    if "coordinator" in wrap and coordinator is not None:
        coordinator = wrap["coordinator"](-1, coordinator, sim)
    ro = Rollout(s, sim, target=target, truth=truth, chains=chains, cue=cue,
                 observers=observers, fusion=fusion, coordinator=coordinator, world=world,
                 vehicle_world=vehicle_world)  # fmt: skip
    if "fleet" in wrap:  # the built fleet (its fusion's links)
        wrap["fleet"](-1, ro, sim)
    return ro


# wrap kinds beyond the chain's blocks: a vehicle's navigator and world blocks, the whole
# world's blocks, the fleet's coordinator, the built fleet.
_FLEET_WRAPS = ("navigator", "world", "scene", "coordinator", "fleet")


def _check_world(s, sim: Simulation) -> None:
    """``ValueError`` if a given ``sim`` lacks what the scenario flies: its rotor model
    (``rotors.model``) or its vehicles (``vehicles.count``); a run would otherwise fly
    another vehicle than the scenario's, silently."""
    speed = sim.rotors is not None
    if speed != (s.rotors.model == "speed"):
        raise ValueError(
            f"sim= has the {'speed' if speed else 'force_lag'} rotor model but the scenario "
            f"flies rotors.model = {s.rotors.model!r}: build the Simulation from "
            "world.scenes.scenario_world(scenario) (or pass no sim)"
        )
    n = s.vehicles.count
    try:
        sim.model.body(vehicle_names(n - 1).body)
    except KeyError:
        raise ValueError(
            f"sim= holds fewer vehicles than vehicles.count = {n}: build the Simulation from "
            "world.scenes.scenario_world(scenario) (or pass no sim)"
        ) from None


def _compose(inner: dict, outer: dict) -> dict:
    """Two ``wrap`` mappings as one: ``inner``'s wrapper first, ``outer``'s around it."""
    out = dict(inner)
    for k, fn in outer.items():
        if k in out:
            first = out[k]
            out[k] = lambda i, b, sim, f=first, g=fn: g(i, f(i, b, sim), sim)
        else:
            out[k] = fn
    return out


def _fusion(s, chains: list[VehicleChain], cue, rng: np.random.Generator | None):
    """Our fusion of ``coop.fusion`` (None: none, or one vehicle). Any estimator's estimates
    fuse (CI), any camera's detections (central); a truth-fed run has neither (refused by
    the scenario check)."""
    c = s.coop
    truth_fed = isinstance(chains[0].estimator, TruthEstimator)
    if len(chains) == 1 or c.fusion == "none" or truth_fed:
        return None
    if c.fusion == "central":
        central = target_ekf(s, chains[0].sim, cue)
        if s.initiation.enabled:  # the central tracker confirms tracks as each vehicle's
            central = GatedInitiation(central, s.initiation)
        return CentralFusion(central, c.latency_s, c.loss_probability, rng)
    srcs = [ch.estimator.estimate for ch in chains]
    return CIFusion(srcs, s.guidance.dimension, s.ekf.accel_intensity, c.latency_s,
                    c.loss_probability, rng)  # fmt: skip


def run(scenario, progress: Callable[[float], None] | None = None) -> Result:
    """Run a scenario with the model it names (``6dof`` or ``kinematic``); the Result's wall
    time is the whole run's (building the model and its kernels included)."""
    t0 = time.perf_counter()
    if scenario.model == "kinematic":
        res = run_kinematic(scenario)
    else:
        res = build_rollout(scenario).run(progress)
    return replace(res, wall_time=time.perf_counter() - t0)
