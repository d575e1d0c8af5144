"""The sensor a scenario asks for (``camera.detector``), on the world it flies in."""

from __future__ import annotations

import warnings

import numpy as np

from standoff_mj.sensing.camera import Camera, CameraIntrinsics, CameraParams

__all__ = ["build_sensor"]


def build_sensor(
    params: CameraParams,
    sim,
    rng: np.random.Generator,
    occlusion: bool,
    pose=None,
    look_alikes=None,
) -> Camera:
    """The gimbal camera of ``sim``'s vehicle (any vehicle of a fleet world): the model
    detector (``"model"``; with ``occlusion``, blinded by mj_ray through the scene) or the
    rendered one (``"rendered"``, which sees occluders in the picture). Raises
    RenderBackendError (its message says why and how to fix it) if the rendered detector
    cannot get a GL context.

    pose: the camera's pose errors (:func:`standoff_mj.sensing.camera.camera_pose`; None:
    exact). look_alikes: ``{mocap body name: motion}`` of the scene's look-alike cars (the
    rendered detector sees them in the picture; the model detector, given them, reports the
    visible car nearest the image centre, as the rendered one does). None: not modelled."""
    mount = tuple(float(v) for v in sim.model.cam_pos[sim.camera_id])
    intrinsics = CameraIntrinsics.from_model(sim.model)
    if params.detector == "rendered":
        from standoff_mj.sensing.rendered import RenderedCamera

        return RenderedCamera(
            intrinsics, params, mount, sim.target_radius, rng, sim.model, sim.data, pose=pose,
            camera=sim.model.camera(sim.camera_id).name,
        )  # fmt: skip
    if params.image.enabled or params.image.offsamples:
        # The model detector projects the truth: there is no frame for the image model.
        warnings.warn(
            "camera.image: the image model degrades rendered frames only; with "
            "camera.detector = 'model' it does nothing (its noise is camera.pixel_noise_px, "
            "size_noise_px)",
            UserWarning,
            stacklevel=2,
        )
    # The rays leave from this vehicle's camera: its own body is no obstacle (the others are).
    own = sim.vehicle_body
    los = None
    if occlusion:
        from standoff_mj.sensing.occlusion import LineOfSight

        los = LineOfSight(sim.model, sim.data, vehicle_body=own)
    cars = []
    if look_alikes:
        from standoff_mj.sensing.occlusion import LineOfSight

        dz = sim.target_center_offset[2]
        for name, motion in look_alikes.items():

            def centre(t, motion=motion):
                p = motion.state(t).position_w
                return (p[0], p[1], p[2] + dz)

            los_car = LineOfSight(sim.model, sim.data, vehicle_body=own, target_body=name)
            cars.append((centre, los_car))
    return Camera(
        intrinsics,
        params,
        mount,
        sim.target_radius,
        rng,
        line_of_sight=los,
        pose=pose,
        look_alikes=cars,
    )
