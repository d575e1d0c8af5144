"""Labelled frames for the learned car detector: the simulator labels its own pictures.

:func:`labelled_frames` builds random street scenes (``world.scene = "street"`` without its
shipped look-alikes, plus 4-14 cars of ``[[traffic]]`` parked on the roads, the field and
the side streets at random yaws, sizes and paints), renders them with the rendered camera's
own :class:`~standoff_mj.sensing.rendered.FrameRenderer` from random gimbal poses (30-800 m
from a car or a random point, 8-75 deg look-down) and labels every car from MuJoCo's
segmentation render: a car's box is the bounding box of its *visible* pixels (a car half
behind a building is labelled by the half that shows). Domain randomisation, of what the
colour detector relied on: every car's paint and glass per frame (the target's hue
included, and the target's car itself repainted), the buildings' palette per scene (with
the target's hue in ~30 % of them: the terracotta case), the image model's noise, blur,
gains and JPEG per frame (:class:`~standoff_mj.sensing.image_model.ImageModel`), the render
size (320x240 or 160x120) and multisampling per scene.

Everything is drawn from the one ``numpy.random.Generator`` given: the same seed gives the
same frames and labels. Returns frames as uint8 (H, W, 3) RGB and boxes as (k, 4) float32
``[u0, v0, u1, v1]`` [render px, u right, v down] with the car's index in the scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from standoff_mj.sensing.camera import rotation_pan_tilt

__all__ = ["FrameSet", "labelled_frames", "car_bodies", "random_cars"]

MIN_VISIBLE_PX = 10  # a car showing fewer pixels is not labelled (nor a detection's duty)
_SIZES = ((320, 240), (160, 120))


@dataclass(frozen=True)
class FrameSet:
    """Frames and their labels. images: (N, H, W, 3) uint8 per render size (a list of
    arrays, one per frame). boxes: per frame, (k, 4) float32 [u0, v0, u1, v1] in render pixels.
    target: per frame, the index into its boxes of the scenario's target car, or -1.
    ignore: per frame, (j, 4) float32 boxes of the cars showing 1 to ``MIN_VISIBLE_PX`` - 1
    pixels (too few to label; a detection there is neither a hit nor a false alarm)."""

    images: list
    boxes: list
    target: list
    ignore: list


def random_cars(rng: np.random.Generator, n: int) -> list:
    """``n`` parked :class:`~standoff_mj.world.traffic.CarSpec` s on the street's roads, its
    north road and the field, at random yaws, sizes and (placeholder) paints."""
    from standoff_mj.world.traffic import CarSpec

    cars = []
    for _ in range(n):
        where = rng.integers(4)
        if where == 0:  # the street, among the buildings
            x, y = rng.uniform(-50.0, 800.0), rng.uniform(-5.0, 5.0)
            yaw = rng.choice((0.0, math.pi)) + rng.normal(0.0, 0.1)
        elif where == 1:  # the north road
            x, y = rng.uniform(-100.0, 900.0), 120.0 + rng.uniform(-4.0, 4.0)
            yaw = rng.choice((0.0, math.pi)) + rng.normal(0.0, 0.1)
        else:  # the field on either side
            x, y = rng.uniform(-300.0, 1000.0), rng.choice((-1.0, 1.0)) * rng.uniform(30, 250)
            yaw = rng.uniform(-math.pi, math.pi)
        scale = rng.uniform(0.8, 1.35)
        size = (4.2 * scale, 1.8 * rng.uniform(0.9, 1.2), 1.45 * rng.uniform(0.85, 1.5))
        cars.append(CarSpec(motion="parked", position=(float(x), float(y), 0.0),
                            yaw=float(yaw), size=tuple(float(v) for v in size),
                            paint=(0.5, 0.5, 0.5), glass=(0.1, 0.1, 0.1)))  # fmt: skip
    return cars


def car_bodies(model) -> list[int]:
    """Body ids of the cars: the ``target`` and every ``traffic{i}`` / ``distractor{i}``."""
    ids = []
    for b in range(model.nbody):
        name = model.body(b).name
        if name == "target" or name.startswith(("traffic", "distractor")):
            ids.append(b)
    return ids


def _paint(rng: np.random.Generator, target_rgb) -> np.ndarray:
    """A car paint: the target's hue (25 %), a grey / white / black (35 %) or any hue."""
    k = rng.random()
    if k < 0.25:
        c = np.asarray(target_rgb) * rng.uniform(0.75, 1.15) + rng.normal(0.0, 0.04, 3)
    elif k < 0.6:
        c = np.full(3, rng.choice((rng.uniform(0.02, 0.15), rng.uniform(0.35, 0.65),
                                   rng.uniform(0.8, 0.97)))) + rng.normal(0.0, 0.02, 3)  # fmt: skip
    else:
        import colorsys

        c = np.array(colorsys.hsv_to_rgb(rng.random(), rng.uniform(0.3, 1.0),
                                         rng.uniform(0.3, 1.0)))  # fmt: skip
    return np.clip(c, 0.0, 1.0)


def _palette(rng: np.random.Generator, target_rgb) -> list:
    """1-4 building colours; the target's hue among them in ~30 % of the scenes."""
    cols = []
    for _ in range(int(rng.integers(1, 5))):
        base = np.array([rng.uniform(0.35, 0.85)] * 3) * np.array(
            [rng.uniform(0.85, 1.15), rng.uniform(0.85, 1.1), rng.uniform(0.8, 1.05)]
        )
        cols.append(tuple(float(v) for v in np.clip(base, 0.0, 1.0)))
    if rng.random() < 0.3:
        c = np.asarray(target_rgb) * rng.uniform(0.6, 1.0) + rng.normal(0.0, 0.05, 3)
        cols[int(rng.integers(len(cols)))] = tuple(float(v) for v in np.clip(c, 0.0, 1.0))
    return cols


def _image_params(rng: np.random.Generator):
    from standoff_mj.sensing.image_model import ImageModelParams

    if rng.random() < 0.35:
        return None
    return ImageModelParams(
        read_noise_dn=float(rng.uniform(0.0, 8.0)),
        shot_var_per_dn=float(rng.choice((0.0, rng.uniform(0.05, 0.4)))),
        defocus_sigma_px=float(rng.choice((0.0, rng.uniform(0.3, 1.2)))),
        exposure_std=float(rng.uniform(0.0, 0.15)),
        white_balance_std=float(rng.uniform(0.0, 0.05)),
        exposure_s=float(rng.choice((0.0, rng.uniform(0.002, 0.012)))),
        jpeg_quality=int(rng.choice((0, 0, 0, int(rng.integers(40, 90))))),
    )


def labelled_frames(
    rng: np.random.Generator, scenes: int, frames_per_scene: int, progress=None
) -> FrameSet:
    """``scenes`` random scenes of ``frames_per_scene`` labelled frames each (module
    docstring). progress: called with (scene index, scenes) after each scene, or None."""
    import mujoco

    from standoff_mj.sensing.detector import CarModel
    from standoff_mj.sensing.image_model import ImageModel
    from standoff_mj.sensing.rendered import FrameRenderer
    from standoff_mj.world.scenes import load_world

    # The target's paint from the MJCF, at its file's decimals (MuJoCo holds float32).
    base = tuple(round(c, 6) for c in CarModel.from_model(load_world("default")).paint_rgb)
    images, boxes, targets, ignores = [], [], [], []
    for s in range(scenes):
        cars = random_cars(rng, int(rng.integers(4, 15)))
        model = load_world("street", traffic=cars, scene_cars=False,
                           building_colors=_palette(rng, base))  # fmt: skip
        data = mujoco.MjData(model)
        w, h = _SIZES[0] if rng.random() < 0.75 else _SIZES[1]
        fr = FrameRenderer(model, data, w, h, offsamples=int(rng.choice((0, 0, 4))))
        m = fr.model
        bodies = car_bodies(m)
        target_b = m.body("target").id
        # Each car's paint and glass materials (the tyres keep theirs).
        mats = []
        for b in bodies:
            paint, glass = set(), set()
            for g in np.flatnonzero((m.geom_bodyid == b) & (m.geom_matid >= 0)):
                j = int(m.geom_matid[g])
                name = m.material(j).name
                if "glass" in name:
                    glass.add(j)
                elif "tyre" not in name:
                    paint.add(j)
            mats.append((sorted(paint), sorted(glass)))
        geom_body = np.asarray(m.geom_bodyid)
        mid = int(m.body_mocapid[target_b])
        f_px = 0.5 * h / math.tan(math.radians(float(m.cam_fovy[fr.cam_id])) / 2)
        spec = _image_params(rng)
        im = ImageModel(spec, f_px, rng.spawn(1)[0]) if spec is not None else None
        others = [c.position for c in cars]
        for _ in range(frames_per_scene):
            # The target somewhere a car could be, then a pose looking at a car or anywhere.
            tx, ty = random_cars(rng, 1)[0].position[:2]
            yaw = rng.uniform(-math.pi, math.pi)
            data.mocap_pos[mid] = (tx, ty, 0.0)
            data.mocap_quat[mid] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            for pm, gm in mats:
                c = _paint(rng, base)
                for j in pm:
                    m.mat_rgba[j, :3] = c
                g = rng.uniform(0.05, 0.3) * np.array([1.0, rng.uniform(0.9, 1.3), 1.4])
                for j in gm:
                    m.mat_rgba[j, :3] = np.clip(g, 0.0, 1.0)
            pts = [(tx, ty)] * 3 + [p[:2] for p in others]
            lx, ly = pts[int(rng.integers(len(pts)))] if rng.random() < 0.85 else (
                rng.uniform(-200.0, 900.0), rng.uniform(-150.0, 200.0))  # fmt: skip
            rng_m = math.exp(rng.uniform(math.log(30.0), math.log(800.0)))
            elev = math.radians(rng.uniform(8.0, 75.0))
            az = rng.uniform(-math.pi, math.pi)
            cam = np.array([lx + rng_m * math.cos(elev) * math.cos(az),
                            ly + rng_m * math.cos(elev) * math.sin(az),
                            0.75 + rng_m * math.sin(elev)])  # fmt: skip
            # Look at the point, then off it by ~1/4 of the (12 deg) field of view.
            pan = math.atan2(ly - cam[1], lx - cam[0]) + rng.normal(0.0, 0.04)
            tilt = -elev + rng.normal(0.0, 0.03)
            R = rotation_pan_tilt(pan, tilt)
            img = fr.render(cam, R).copy()
            seg = fr.segmentation(cam, R)
            if im is not None:
                im.reset()
                img = im.apply(img, 0.0, (rng.normal(0, 0.3), rng.normal(0, 0.3), 0.0))
            ids, kinds = seg[..., 0], seg[..., 1]
            geom = np.where(kinds == int(mujoco.mjtObj.mjOBJ_GEOM), ids, -1)
            body = np.where(geom >= 0, geom_body[np.maximum(geom, 0)], -1)
            bx, ig, tgt = [], [], -1
            for b in bodies:
                vs, us = np.nonzero(body == b)
                if us.size < MIN_VISIBLE_PX:
                    if us.size:
                        ig.append((us.min(), vs.min(), us.max() + 1.0, vs.max() + 1.0))
                    continue
                if b == target_b:
                    tgt = len(bx)
                bx.append((us.min(), vs.min(), us.max() + 1.0, vs.max() + 1.0))
            images.append(img)
            boxes.append(np.asarray(bx, np.float32).reshape(-1, 4))
            targets.append(tgt)
            ignores.append(np.asarray(ig, np.float32).reshape(-1, 4))
        fr.close()
        if progress is not None:
            progress(s, scenes)
    return FrameSet(images, boxes, targets, ignores)
