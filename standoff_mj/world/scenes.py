"""The worlds a scenario can fly in (``world.scene``) and what moves in them besides the target.

``default``: ``models/scene.xml`` (ground, sky, the target car; the presets' world).
``street``: ``models/street.xml`` (the default scene plus a street lined with buildings, an
asphalt road, a carport and three look-alike cars, ``models/street_scenery.xml``; see its
header). Each scene exists for both vehicle models (``rotors.model``: :func:`world_path`),
and :func:`load_world` builds any of them with N vehicles. The look-alikes
are mocap bodies moved on their own profiles (:data:`DISTRACTORS`) by
:class:`standoff_mj.world.physics.Simulation` together with the target; they have no
contacts, so the flight physics is the same in every scene.

A scenario's ``[[traffic]]`` (:mod:`standoff_mj.world.traffic`) adds cars of its own to any
scene, and ``world.scene_cars = false`` drops the scene's shipped ones:
:func:`load_world` builds them into the model (``traffic=``, ``scene_cars=``) and
:func:`look_alikes` gives every car's motion, what the physics moves and scoring reads
(:func:`scenario_world`, :func:`scenario_look_alikes` for a scenario). With neither, the
world is the shipped file compiled as it was.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from standoff_mj.world.target import ConstantVelocity, Stationary

__all__ = [
    "models_dir",
    "SCENES",
    "DISTRACTORS",
    "scene_path",
    "load_scene",
    "distractors",
    "world_path",
    "vehicle_file",
    "load_world",
    "look_alikes",
    "scenario_world",
    "scenario_look_alikes",
    "OCCLUDER_TOP_M",
    "building_footprints",
    "paint_buildings",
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


def models_dir() -> Path:
    """Folder holding ``scene.xml`` and ``quadrotor.xml``.

    ``$STANDOFF_MJ_MODELS`` (a folder with your own ``scene.xml``) overrides. Otherwise
    the copy inside an installed package (``standoff_mj/models``, put there by the wheel
    from the repository's top-level ``models/``), else the checkout's ``models/``.
    """
    env = os.environ.get("STANDOFF_MJ_MODELS")
    if env:
        return Path(env)
    pkg = Path(__file__).resolve().parent.parent
    for folder in (pkg / "models", pkg.parent / "models"):
        if (folder / "scene.xml").is_file():
            return folder
    return pkg / "models"


def scene_path(name: str):
    """The MJCF file of scene ``name`` (ValueError naming the allowed ones)."""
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
    scene_path(scene)
    vehicle_file(rotor_model)
    return models_dir() / WORLDS[(scene, rotor_model)]


def vehicle_file(rotor_model: str = "force_lag"):
    """The MJCF file of one vehicle of ``rotor_model`` (what a fleet attaches per vehicle)."""
    if rotor_model not in VEHICLES:
        raise ValueError(f"rotors.model: must be one of {', '.join(VEHICLES)}, got {rotor_model!r}")
    return models_dir() / VEHICLES[rotor_model]


def load_world(
    scene: str = "default",
    rotor_model: str = "force_lag",
    n: int = 1,
    traffic=(),
    scene_cars: bool = True,
    building_colors=(),
    street=None,
):
    """The compiled MjModel of ``scene`` with ``n`` vehicles of ``rotor_model``: the world
    file itself for one vehicle, else :func:`standoff_mj.world.fleet.compose_fleet`.

    traffic: :class:`~standoff_mj.world.traffic.CarSpec` s added as mocap bodies
    ``traffic{i}`` (:func:`standoff_mj.world.traffic.add_cars`); scene_cars: False deletes
    the scene's own look-alikes (:data:`DISTRACTORS`); building_colors: RGB in [0, 1] given
    to the scene's buildings in turn (:func:`paint_buildings`); street: a
    :class:`~standoff_mj.world.street_layout.StreetLayout` whose seed is >= 0 replaces the street's
    buildings by drawn ones (:func:`standoff_mj.world.street_layout.build_street`; painted after).
    With none of them the model is compiled from the file as before (``mujoco.MjSpec`` is
    used only to change it)."""
    import mujoco

    from standoff_mj.world.fleet import compose_fleet, fleet_mjcf
    from standoff_mj.world.street_layout import build_street
    from standoff_mj.world.traffic import add_cars

    traffic = tuple(traffic)
    drawn = street is not None and street.active
    if not traffic and scene_cars and not building_colors and not drawn:
        return compose_fleet(n, scene=scene, rotor_model=rotor_model)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"vehicles.count must be an integer >= 1, got {n!r}")
    if n == 1:
        spec = mujoco.MjSpec.from_file(str(world_path(scene, rotor_model)))
    else:
        root = fleet_mjcf(n, scene, rotor_model)
        spec = mujoco.MjSpec.from_string(root.to_xml_string(), assets=root.get_assets())
    if not scene_cars:
        for name in DISTRACTORS[scene]:
            spec.delete(spec.body(name))
    if drawn:
        build_street(spec, street)
    if building_colors:
        paint_buildings(spec, building_colors)
    if traffic:
        # The target's geoms as compiled (orientations resolved) are what each car copies.
        add_cars(spec, spec.copy().compile(), traffic)
    try:
        return spec.compile()
    except ValueError as exc:  # MuJoCo's compile errors arrive as ValueError
        raise ValueError(f"world {scene!r} with traffic failed to compile: {exc}") from exc


# A world-body box whose top is above a car's roof hides a car behind it (a building, the
# carport): what the street's scoring and its paint call a building.
OCCLUDER_TOP_M = 3.0


def building_footprints(model) -> np.ndarray:
    """(K, 4) footprints [m, world ENU] of the world's buildings: x_min, x_max, y_min, y_max
    of every box geom on the world body whose top is above ``OCCLUDER_TOP_M`` (axis-aligned:
    the scenes' buildings are; a rotated box gets its unrotated half sizes)."""
    import mujoco

    rows = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0 or model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
            continue
        (x, y, z), (hx, hy, hz) = model.geom_pos[g], model.geom_size[g]
        if z + hz > OCCLUDER_TOP_M:
            rows.append((x - hx, x + hx, y - hy, y + hy))
    return np.array(rows, dtype=float).reshape(-1, 4)


def paint_buildings(spec, colors) -> int:
    """Give the buildings of ``spec`` (a ``mujoco.MjSpec``; the world-body boxes whose top is
    above a car's, :data:`OCCLUDER_TOP_M`) the RGB ``colors``
    [0-1] in turn, in the file's order, each through a material of its own
    (``building_paint{k}``, no texture); returns how many were painted."""
    colors = [tuple(float(v) for v in c) for c in colors]
    mats = []
    for k, c in enumerate(colors):
        mat = spec.add_material()
        mat.name = f"building_paint{k}"
        mat.rgba = [*c, 1.0]
        mats.append(mat.name)
    n = 0
    import mujoco

    for g in spec.worldbody.geoms:
        if g.type == mujoco.mjtGeom.mjGEOM_BOX and g.pos[2] + g.size[2] > OCCLUDER_TOP_M:
            g.material = mats[n % len(mats)]
            n += 1
    return n


def look_alikes(scene: str = "default", traffic=(), scene_cars: bool = True) -> dict:
    """``{body name: motion}`` of every car but the target in the world :func:`load_world`
    builds with these arguments: the scene's own (unless ``scene_cars`` is False), then
    ``traffic{i}`` for each entry of ``traffic``. Their motions' ``state(t).position_w`` is
    the body origin [m, world ENU]."""
    from standoff_mj.world.traffic import car_name

    out = distractors(scene) if scene_cars else {}
    for i, car in enumerate(traffic):
        out[car_name(i)] = car.build()
    return out


def scenario_world(s):
    """:func:`load_world` for a scenario ``s`` (its ``world`` with ``world.street``,
    ``rotors.model``, ``vehicles.count``, ``traffic``)."""
    w = s.world
    return load_world(w.scene, s.rotors.model, s.vehicles.count, s.traffic, w.scene_cars,
                      w.building_colors, w.street)  # fmt: skip


def scenario_look_alikes(s) -> dict:
    """:func:`look_alikes` of a scenario ``s``: every car its world holds besides the target
    (what the physics moves, the model detector sees and scoring counts as a look-alike)."""
    return look_alikes(s.world.scene, s.traffic, s.world.scene_cars)
