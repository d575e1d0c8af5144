"""One vehicle builder: a vehicle's chain from the scenario, its index and its own streams.

:func:`build_vehicle` builds vehicle ``i``'s :class:`~standoff_mj.sim.chain.VehicleChain`
(sensor, estimator, guidance, controller, wind observer; the navigator comes built) from
the blocks given for it and ours for the rest, the same way for every vehicle, 0 included:
its own guidance altitude (:func:`~standoff_mj.sim.placement.vehicle_guidance`), camera
pose errors through its navigator, loss handling around our blocks, the ``wrap``
decorators. :func:`standoff_mj.sim.build.build_rollout` calls it once per vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from standoff_mj.control.cascade import Cascade
from standoff_mj.estimation.ekf import TargetEKF
from standoff_mj.estimation.truth import TruthEstimator
from standoff_mj.estimation.wind import WindObserver, WindObserverParams
from standoff_mj.guidance.law import GuidanceLaw
from standoff_mj.sensing.build import build_sensor
from standoff_mj.sensing.camera import CameraIntrinsics, camera_pose
from standoff_mj.sensing.imu import Imu, sensor_slice
from standoff_mj.sim.chain import VehicleChain
from standoff_mj.sim.loss import wrap_loss_handling
from standoff_mj.sim.placement import vehicle_guidance
from standoff_mj.world.fleet import vehicle_prefix
from standoff_mj.world.physics import Simulation
from standoff_mj.world.scenes import scenario_look_alikes

__all__ = ["VehicleStreams", "build_vehicle", "target_ekf"]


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


@dataclass(frozen=True)
class VehicleStreams:
    """One vehicle's random streams: camera noise, navigator, camera pose, the wind
    observer's IMU (children of the seed, :func:`standoff_mj.sim.build.build_rollout`)."""

    camera: np.random.Generator
    nav: np.random.Generator
    pose: np.random.Generator
    wind_observer: np.random.Generator


def build_vehicle(s, sim: Simulation, i: int, truth, cue, streams: VehicleStreams, navigator,
                   mine: dict, wrap: dict) -> VehicleChain:  # fmt: skip
    """Vehicle ``i``'s chain: the blocks given for it (``mine``: kind -> block or None), ours
    for the rest (its own guidance altitude, camera pose errors through its navigator, loss
    handling around our blocks, a wind observer), on its own streams."""
    names = _rate_names(s, sensor=mine["sensor"], estimator=mine["estimator"],
                        controller=mine["controller"])  # fmt: skip
    ours = _ours(names, guidance=mine["guidance"], estimator=mine["estimator"])
    if "navigator" in wrap:
        navigator = wrap["navigator"](i, navigator, sim)
    pose = camera_pose(s.sensors, navigator, streams.pose)
    sensor, estimator, guidance, controller = _vehicle_blocks(
        s, sim, i, truth.target, cue, streams.camera, vehicle_guidance(s, i), **mine, pose=pose
    )
    if s.initiation.enabled or s.search.enabled:  # its own loss handling, around its blocks
        guidance, estimator, sensor = wrap_loss_handling(s, sim, guidance, estimator, sensor,
                                                         ours=ours)  # fmt: skip
    blocks = {"sensor": sensor, "estimator": estimator, "guidance": guidance,
              "controller": controller}  # fmt: skip
    for kind, fn in wrap.items():
        if kind in blocks:
            blocks[kind] = fn(i, blocks[kind], sim)
    sensor, estimator, guidance, controller = (blocks[k] for k in blocks)
    # A vehicle without a drag model has no drag feed-forward to correct (and no drag to
    # observe): no observer then, whatever wind_observer.source says.
    vc = sim.vehicle_constants()
    observe = s.wind_observer.source == "observer" and (
        vc.drag_coefficient > 0.0 or vc.rotor_drag > 0.0
    )
    if s.guidance.wind == "observer" and not observe:
        raise ValueError(
            'guidance.wind = "observer" needs the vehicle\'s wind observer: '
            'wind_observer.source = "observer" (got '
            f"{s.wind_observer.source!r}) on a vehicle with a drag model"
        )
    wo = _wind_observer(s, sim, navigator, streams.wind_observer, i) if observe else (None,) * 3
    if s.control.thrust_efficiency.enabled and wo[0] is None:
        raise ValueError(
            "control.thrust_efficiency.enabled needs the accelerometer of the wind observer: "
            f'wind_observer.source = "observer" (got {s.wind_observer.source!r}) on a '
            "vehicle with a drag model"
        )
    # The estimate's mean only where the wind term flies it (and the phase is taken on it).
    wind_mean = s.guidance.wind_time_constant if s.guidance.wind == "observer" else 0.0
    return VehicleChain(i, sim, truth, sensor=sensor, estimator=estimator, guidance=guidance,
                        controller=controller, navigator=navigator, names=names,
                        wind_observer=wo[0], specific_force=wo[1], rotor_drag=wo[2],
                        wind_mean_time_constant=wind_mean)  # fmt: skip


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
    """Vehicle ``i``'s wind observer (``wind_observer.source = "observer"``) at the
    velocity loop's rate, its accelerometer and its rotor-drag reader.

    Accelerometer: the navigator's bias-corrected specific force if it has one; else, with
    accelerometer errors (``sensors.profile = "realistic"``), an
    :class:`~standoff_mj.sensing.imu.Imu` of its own (noisy, biased, stream ``rng``) on the
    vehicle's ``imu`` site, sampled at that rate; else MuJoCo's ``imu_accel`` of the vehicle.
    Rotor drag: with a rotor-speed model, ``kd`` times the sum of the rotors' current speeds
    (:class:`_RotorDrag`); with the force-lag model ``None`` (no rotor speeds: the observer
    keeps the MJCF's drag constant, ``VehicleConstants.rotor_drag`` = 0)."""
    obs = WindObserver(WindObserverParams(s.wind_observer.time_constant, s.control.velocity_hz),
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
            f'wind_observer.source = "observer" needs an accelerometer: {e} '
            '(set wind_observer.source = "truth")'
        ) from None
    return obs, lambda: tuple(view.tolist()), rotor_drag


def target_ekf(s, sim: Simulation, cue) -> TargetEKF:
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
        # Every car but the target is a look-alike the camera may report; cars occlude too,
        # so a world with any gets rays (the default scene without traffic: none, as before).
        cars = scenario_look_alikes(s) or None
        blind = s.world.scene != "default" or cars is not None
        sensor = build_sensor(s.camera, sim, cam_rng, occlusion=blind, pose=pose,
                              look_alikes=cars)  # fmt: skip
    if estimator is None:
        if truth_fed:
            g_rate = getattr(guidance, "rate_hz", None)
            rate = g_rate if g_rate is not None else controller.velocity_rate_hz
            estimator = TruthEstimator(target, rate)
        else:
            estimator = target_ekf(s, sim, cue)
    return sensor, estimator, guidance, controller
