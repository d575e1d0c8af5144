"""The worlds a scenario can fly in (``world.scene``) and what moves in them besides the target.

``default``: ``models/scene.xml`` (ground, sky, the target car; the presets' world).
``street``: ``models/street.xml`` (the default scene plus a street lined with buildings, an
asphalt road, a carport and three look-alike cars, ``models/street_scenery.xml``; see its
header). Each scene exists for both vehicle models (``rotors.model``: :func:`world_path`),
and :func:`load_world` builds any of them with N vehicles. The look-alikes
are mocap bodies moved on their own profiles (:data:`DISTRACTORS`) by
:class:`standoff_mj.world.physics.Simulation` together with the target; they have no
contacts, so the flight physics is the same in every scene.
"""

from __future__ import annotations

from standoff_mj.world.target import ConstantVelocity, Stationary

__all__ = [
    "SCENES",
    "DISTRACTORS",
    "scene_path",
    "load_scene",
    "distractors",
    "world_path",
    "vehicle_file",
    "load_world",
]

SCENES = {"default": "scene.xml", "street": "street.xml"}
# (scene, rotor model) -> the world file: the scene's scenery over that vehicle's scene.
WORLDS = {
    ("default", "force_lag"): "scene.xml",
    ("default", "speed"): "scene_rotors.xml",
    ("street", "force_lag"): "street.xml",
    ("street", "speed"): "street_rotors.xml",
}
VEHICLES = {"force_lag": "quadrotor.xml", "speed": "quadrotor_rotors.xml"}

# Body name -> its motion (world ENU, m, m/s), per scene.
DISTRACTORS = {
    "default": {},
    "street": {
        "distractor0": ConstantVelocity((900.0, -3.0, 0.0), (-8.0, 0.0, 0.0)),
        "distractor1": Stationary((360.0, 40.0, 0.0), 1.5707963267948966),
        "distractor2": ConstantVelocity((0.0, 120.0, 0.0), (6.0, 0.0, 0.0)),
    },
}


def scene_path(name: str):
    """The MJCF file of scene ``name`` (ValueError naming the allowed ones)."""
    from standoff_mj.world.physics import models_dir

    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r} (scenes: {', '.join(SCENES)})")
    return models_dir() / SCENES[name]


def load_scene(name: str):
    """The compiled MjModel of scene ``name`` with the default vehicle (:func:`load_world`)."""
    return load_world(name)


def distractors(name: str) -> dict:
    """``{body name: motion}`` of the look-alikes of scene ``name``."""
    scene_path(name)
    return dict(DISTRACTORS[name])


def world_path(scene: str = "default", rotor_model: str = "force_lag"):
    """The MJCF file of scene ``scene`` flown by the vehicle of ``rotor_model``
    (``force_lag`` or ``speed``; ValueError naming the allowed values otherwise)."""
    from standoff_mj.world.physics import models_dir

    scene_path(scene)
    vehicle_file(rotor_model)
    return models_dir() / WORLDS[(scene, rotor_model)]


def vehicle_file(rotor_model: str = "force_lag"):
    """The MJCF file of one vehicle of ``rotor_model`` (what a fleet attaches per vehicle)."""
    from standoff_mj.world.physics import models_dir

    if rotor_model not in VEHICLES:
        raise ValueError(f"rotors.model: must be one of {', '.join(VEHICLES)}, got {rotor_model!r}")
    return models_dir() / VEHICLES[rotor_model]


def load_world(scene: str = "default", rotor_model: str = "force_lag", n: int = 1):
    """The compiled MjModel of ``scene`` with ``n`` vehicles of ``rotor_model``: the world
    file itself for one vehicle, else :func:`standoff_mj.world.fleet.compose_fleet`."""
    from standoff_mj.world.fleet import compose_fleet

    return compose_fleet(n, scene=scene, rotor_model=rotor_model)
