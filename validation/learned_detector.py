"""Precision and recall of the learned car detector on held-out rendered frames (issue #26).

``python validation/learned_detector.py [--scenes 25] [--frames 40] [--seed 1]
[--weights models/detector/cars.onnx] [--iou 0.5]`` renders ``scenes x frames`` labelled
frames with a seed the training never used (training: seed 0; so other scenes, cars,
paints, palettes and image models), runs :class:`standoff_mj.sensing.learned.LearnedDetector`
on each and matches its boxes to the labelled cars greedily by IoU (highest score first,
IoU >= ``--iou``); a box on a car of under 10 visible pixels (unlabelled) counts neither
way. Prints precision, recall and F1 overall and per labelled box size, the
target car's recall, the box centre and size errors of the matches, and the per-frame
time. On the defaults and the shipped weights, exits 1 if precision or recall falls more than
3 binomial standard errors below the recorded figures (0.947, 0.904); 2 on a bad argument.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from standoff_mj.sensing.car_frames import labelled_frames
from standoff_mj.sensing.detector import CarModel
from standoff_mj.sensing.learned import LearnedDetector, box_iou

BINS = ((0, 8), (8, 16), (16, 32), (32, 1e9))  # the labelled box's larger side [px]
PRECISION, RECALL = 0.947, 0.904  # recorded for the shipped weights on the defaults


def evaluate(frames, det: LearnedDetector, thr_iou: float) -> dict:
    """Counts and errors of ``det`` on a FrameSet (module docstring)."""
    tp = fp = ignored = 0
    n_bin = np.zeros(len(BINS), int)
    hit_bin = np.zeros(len(BINS), int)
    tgt_n = tgt_hit = 0
    du, ds = [], []
    wall = 0.0
    for img, boxes, tgt, ign in zip(frames.images, frames.boxes, frames.target, frames.ignore,
                                    strict=True):  # fmt: skip
        w0 = time.perf_counter()
        blobs = det.detect_all(img, -0.5)
        wall += time.perf_counter() - w0
        pred = [
            (b.box_u_px - b.width_px / 2, b.box_v_px - b.height_px / 2,
             b.box_u_px + b.width_px / 2, b.box_v_px + b.height_px / 2)
            for b in blobs
        ]  # fmt: skip
        used = set()
        matched = {}
        for j, p in enumerate(pred):  # highest score first
            best, bi = thr_iou, -1
            for i, g in enumerate(boxes):
                if i in used:
                    continue
                o = box_iou(p, g)
                if o >= best:
                    best, bi = o, i
            if bi < 0:
                cu, cv = 0.5 * (p[0] + p[2]), 0.5 * (p[1] + p[3])
                if any(g[0] - 2 <= cu <= g[2] + 2 and g[1] - 2 <= cv <= g[3] + 2 for g in ign):
                    ignored += 1  # a car of a few pixels: unlabelled, not a false alarm
                else:
                    fp += 1
            else:
                tp += 1
                used.add(bi)
                matched[bi] = j
        for i, g in enumerate(boxes):
            side = max(g[2] - g[0], g[3] - g[1])
            k = next(k for k, (lo, hi) in enumerate(BINS) if lo <= side < hi)
            n_bin[k] += 1
            if i in matched:
                hit_bin[k] += 1
                p = pred[matched[i]]
                du.append(0.5 * (p[0] + p[2] - g[0] - g[2]))
                du.append(0.5 * (p[1] + p[3] - g[1] - g[3]))
                ds.append(max(p[2] - p[0], p[3] - p[1]) - side)
        if tgt >= 0:
            tgt_n += 1
            tgt_hit += tgt in matched
    n = int(n_bin.sum())
    prec = tp / max(tp + fp, 1)
    rec = tp / max(n, 1)
    return {
        "frames": len(frames.images), "cars": n, "tp": tp, "fp": fp,
        "on_unlabelled_specks": ignored, "precision": prec,
        "recall": rec, "f1": 2 * prec * rec / max(prec + rec, 1e-12),
        "recall_by_side": {f"{lo}-{hi if hi < 1e9 else 'inf'} px": (int(h), int(c))
                           for (lo, hi), h, c in zip(BINS, hit_bin, n_bin, strict=True)},
        "target_recall": tgt_hit / max(tgt_n, 1), "target_frames": tgt_n,
        "centre_err_rms_px": float(np.sqrt(np.mean(np.square(du)))) if du else float("nan"),
        "side_err_mean_std_px": (float(np.mean(ds)), float(np.std(ds))) if ds else None,
        "ms_per_frame": 1e3 * wall / max(len(frames.images), 1),
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=25)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--weights", default=None)
    ap.add_argument("--iou", type=float, default=0.5)
    ap.add_argument(
        "--threshold", type=float, default=0.5, help="heat-map score (the camera's default)"
    )
    a = ap.parse_args(argv)
    if a.scenes < 1 or a.frames < 1 or not 0.0 < a.iou < 1.0:
        ap.error(f"--scenes, --frames >= 1 and --iou in (0, 1), got {a.scenes}, {a.frames}, "
                 f"{a.iou}")  # fmt: skip
    if a.seed == 0:
        ap.error("--seed 0 is the training set's: held-out frames need another seed")
    from standoff_mj.world.scenes import load_world

    car = CarModel.from_model(load_world("default"))
    det = LearnedDetector(car, a.weights, threshold=a.threshold)
    frames = labelled_frames(np.random.default_rng(a.seed), a.scenes, a.frames)
    r = evaluate(frames, det, a.iou)
    for k, v in r.items():
        print(f"{k}: {v}")
    if a.weights or (a.seed, a.scenes, a.frames, a.iou, a.threshold) != (1, 25, 40, 0.5, 0.5):
        return 0  # no recorded figures to hold another set-up to
    # The shipped weights' recorded figures (models/detector/README.md) less 3 binomial
    # standard errors at this sample's size: below that, the weights or the frames changed.
    fails = []
    for name, rec, n in (
        ("precision", PRECISION, r["tp"] + r["fp"]),
        ("recall", RECALL, r["cars"]),
    ):
        floor = rec - 3.0 * math.sqrt(rec * (1.0 - rec) / max(n, 1))
        if r[name] < floor:
            fails.append(f"{name} {r[name]:.3f} < {floor:.3f}")
    print("FAIL: " + "; ".join(fails) if fails else "PASS: the recorded figures hold")
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
