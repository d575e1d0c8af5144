"""Issue #26: what the camera image model does to the colour detector on street views.

Run: ``MUJOCO_GL=egl PYTHONPATH=. python -m benchmarks.image_model [--views 120] [--seed 0]``
(about 15 s for 120 views on one core here). Each view: the target at a random point of
the street (x in [0, 800] m, on its lane), the camera at 200 m horizontal range and 100 m
up (the ``occluded-street`` standoff) at a random azimuth, the gimbal aimed at the target;
rendered at 320x240, degraded by each row's ``[camera.image]`` settings, searched with
:meth:`BlobDetector.detect_all`. A blob is on a car if its bounding box holds a pixel of a
car geom (the target's or a look-alike's) in MuJoCo's segmentation, else off-car. Prints a
Markdown table (docs/vision.md holds one run): off-car blobs, frames with any, frames where
the target's blob is found (a blob box over a target pixel) and where the blob the rendered
camera reports (the one nearest the image centre, the aim point; here the truth, so this
is the best case) is the target's, of the frames where the target is visible at all
(>= 20 target pixels in the segmentation); and of the frames where it is hidden, those
where a blob is reported all the same (a false detection handed to the filter).
"""

from __future__ import annotations

import argparse
import math

import mujoco
import numpy as np

from standoff_mj.sensing.camera import CameraIntrinsics, rotation_pan_tilt
from standoff_mj.sensing.detector import BlobDetector, BlobParams, CarModel
from standoff_mj.sensing.image_model import ImageModel, ImageModelParams
from standoff_mj.sensing.rendered import FrameRenderer
from standoff_mj.world.physics import Simulation
from standoff_mj.world.scenes import distractors, load_scene

W, H = 320, 240
# A slew of the gimbal at 0.2 rad/s about the camera's y axis (yaw), for the motion rows:
# with 10 ms exposure and f = 290 px, a 0.58 px streak.
OMEGA_C = (0.0, 0.2, 0.0)
ROWS = [
    ("noise-free (the default)", ImageModelParams(), (0.0, 0.0, 0.0)),
    ("read noise 6 DN", ImageModelParams(read_noise_dn=6.0), (0.0, 0.0, 0.0)),
    ("read 6 DN + defocus 0.7 px", ImageModelParams(read_noise_dn=6.0, defocus_sigma_px=0.7),
     (0.0, 0.0, 0.0)),
    ("read 6 DN + shot 0.25 DN + defocus 0.7 px + motion 10 ms",
     ImageModelParams(read_noise_dn=6.0, shot_var_per_dn=0.25, defocus_sigma_px=0.7,
                      exposure_s=0.01), OMEGA_C),
    ("read 2 DN + shot 0.25 DN + defocus 0.7 px", ImageModelParams(
        read_noise_dn=2.0, shot_var_per_dn=0.25, defocus_sigma_px=0.7), (0.0, 0.0, 0.0)),
    ("gains: exposure 0.1, white balance 0.05", ImageModelParams(
        exposure_std=0.1, white_balance_std=0.05), (0.0, 0.0, 0.0)),
    ("JPEG quality 75", ImageModelParams(jpeg_quality=75), (0.0, 0.0, 0.0)),
    ("read 6 DN + defocus 0.7 px + JPEG 75", ImageModelParams(
        read_noise_dn=6.0, defocus_sigma_px=0.7, jpeg_quality=75), (0.0, 0.0, 0.0)),
]  # fmt: skip


def views(n: int, seed: int):
    """``n`` (target position [m], camera position [m]) pairs."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x, az = rng.uniform(0.0, 800.0), rng.uniform(0.0, 2.0 * math.pi)
        yield (x, 3.0, 0.0), (x + 200.0 * math.cos(az), 3.0 + 200.0 * math.sin(az), 100.0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--views", type=int, default=120)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    sim = Simulation(load_scene("street"), movers=distractors("street"))
    m = sim.model
    frames = FrameRenderer(m, sim.data, W, H)
    f_px = CameraIntrinsics(W, H, CameraIntrinsics.from_model(m).fovy_rad).f_px
    det = BlobDetector(BlobParams(), CarModel.from_model(m))
    car_bodies = {m.body(n).id for n in ("target", *distractors("street"))}
    is_car = np.isin(m.geom_bodyid, list(car_bodies))
    is_target = m.geom_bodyid == m.body("target").id
    models = [(label, ImageModel(p, f_px, np.random.default_rng(a.seed + 1)), w)
              for label, p, w in ROWS]  # fmt: skip
    # off-car blobs, frames with any, target found, target reported
    stats = {label: [0, 0, 0, 0, 0] for label, _, _ in ROWS}  # + reported while hidden
    visible = 0
    for target, cam in views(a.views, a.seed):
        sim.reset(cam)
        sim.set_target(target, 0.0)
        mujoco.mj_forward(m, sim.data)
        c = (target[0], target[1], 0.75)
        d = np.subtract(c, cam)
        R = rotation_pan_tilt(math.atan2(d[1], d[0]), math.atan2(d[2], math.hypot(d[0], d[1])))
        tilt = math.atan2(d[2], math.hypot(d[0], d[1]))
        img = frames.render(cam, R).copy()
        seg = frames.segmentation(cam, R)
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        car = np.where(geom >= 0, is_car[np.maximum(geom, 0)], False)
        tgt = np.where(geom >= 0, is_target[np.maximum(geom, 0)], False)
        seen = int(tgt.sum()) >= 20
        visible += seen
        for label, model, w in models:
            out = img if not model.params.enabled else model.apply(img, 0.0, w)
            off = found = 0
            blobs = det.detect_all(out, tilt)
            near = min(
                blobs,
                default=None,
                key=lambda b: (b.box_u_px - 0.5 * W) ** 2 + (b.box_v_px - 0.5 * H) ** 2,
            )
            for b in blobs:
                u0 = max(int(b.box_u_px - 0.5 * b.width_px), 0)
                v0 = max(int(b.box_v_px - 0.5 * b.height_px), 0)
                box = (slice(v0, v0 + int(b.height_px)), slice(u0, u0 + int(b.width_px)))
                off += not car[box].any()
                found += bool(tgt[box].any())
                if b is near:
                    reported = bool(tgt[box].any())
            s = stats[label]
            s[0] += off
            s[1] += off > 0
            s[2] += seen and found > 0
            s[3] += seen and near is not None and reported
            s[4] += not seen and near is not None
    frames.close()
    print(f"{a.views} street views (seed {a.seed}), 320x240; target visible in {visible}\n")
    hid = a.views - visible
    print("| image model | off-car blobs | frames with any | target found | target reported "
          "| a blob reported, target hidden |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for label, _, _ in ROWS:
        off, nf, found, rep, false = stats[label]
        print(f"| {label} | {off} | {nf}/{a.views} | {found}/{visible} | {rep}/{visible} "
              f"| {false}/{hid} |")  # fmt: skip


if __name__ == "__main__":
    main()
