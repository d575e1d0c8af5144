"""The learned car finder: a heat-map net, run with onnxruntime on the CPU.

:class:`LearnedDetector` has :class:`~standoff_mj.sensing.detector.BlobDetector`'s interface
(``detect_all(img, tilt_rad) -> list[Blob]``, ``detect``), so the rendered camera takes
either (``camera.finder``). It finds *cars*, of any paint, as a class: it was trained on the
simulator's own labelled frames (:mod:`standoff_mj.sensing.train_detector`, the command in
docs/vision.md, "The learned detector"), never on the target's colours, and it reads no
colour from the MJCF. The net's stride-4 maps give each car's centre (heat-map peak over
``threshold``, a 3 x 3 local maximum, with its sub-cell offset) and its box size; the box
is then fitted to the car's box model exactly as a colour blob's
(:meth:`BlobDetector._fit`: site centre, bounding size, yaw), so the EKF's measurement is
the same quantity whichever finder made it.

Cost: one onnxruntime call on one thread per frame (BENCHMARKS.md). The frame is padded at
its right and bottom edges to a multiple of 8 px (the net's stride) by repeating the edge.
A whole frame under ``upscale_below_px`` rows is first enlarged by an integer factor (pixel
repetition) to at least that height, in training as in flight (:func:`enlarge`): the
stride-4 net needs a car of a few pixels, and a 160 x 120 frame's car is half a 320 x 240
one's. The shipped net finds a lone car on open ground from 100 m up out to ~800 m at 320 x
240 (heat 0.57) and ~700 m at 160 x 120 enlarged (0.67; 0.52 at 800 m), at 320 x 240's
cost.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from standoff_mj.sensing.detector import Blob, BlobDetector, BlobParams, CarModel, nearest_blob

__all__ = ["LearnedDetector", "default_weights", "decode", "box_iou", "enlarge", "STRIDE"]

STRIDE = 4  # the net's output grid [px per cell]
UPSCALE_BELOW_PX = 240  # a frame of fewer rows is searched enlarged (module docstring)


def enlarge(img: np.ndarray, below_px: int = UPSCALE_BELOW_PX) -> tuple[np.ndarray, int]:
    """``(frame, k)``: ``img`` (H, W, 3) enlarged by the integer k (pixel repetition) to at
    least ``below_px`` rows when it has fewer, else itself with k = 1. Pixel i of the frame
    covers [k i, k i + k) of the enlarged one, so coordinates scale by k exactly."""
    h = img.shape[0]
    if not 0 < h < below_px:
        return img, 1
    k = -(-below_px // h)
    return np.repeat(np.repeat(img, k, axis=0), k, axis=1), k


def default_weights() -> Path:
    """The shipped weights: ``models/detector/cars.onnx``."""
    from standoff_mj.world.scenes import models_dir

    return models_dir() / "detector" / "cars.onnx"


def box_iou(a, b) -> float:
    """Intersection over union of two ``[u0, v0, u1, v1]`` boxes [px] (0 if disjoint)."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    if w <= 0 or h <= 0:
        return 0.0
    inter = w * h
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


def decode(maps: np.ndarray, threshold: float) -> list[tuple[float, float, float, float, float]]:
    """Boxes (centre u, v, width, height [px], score) of the net's (5, gh, gw) maps: every
    cell whose heat is >= ``threshold`` in [0, 1] and the largest of its 3 x 3 neighbours,
    highest score first, less each box whose centre lies inside a higher-scoring one's (a
    near car spans many cells and may peak twice; two cars' centres are never inside one
    another's boxes but where one hides most of the other)."""
    from scipy import ndimage

    logit = maps[0]
    # threshold on the logit: sigmoid is monotonic.
    lt = math.log(threshold / (1.0 - threshold))
    peak = (logit >= lt) & (logit == ndimage.maximum_filter(logit, size=3, mode="nearest"))
    iv, iu = np.nonzero(peak)
    out = []
    for y, x in zip(iv.tolist(), iu.tolist(), strict=True):
        cu = (x + float(maps[1, y, x])) * STRIDE
        cv = (y + float(maps[2, y, x])) * STRIDE
        w = math.exp(float(maps[3, y, x])) * STRIDE
        h = math.exp(float(maps[4, y, x])) * STRIDE
        out.append((cu, cv, w, h, 1.0 / (1.0 + math.exp(-float(logit[y, x])))))
    out.sort(key=lambda b: -b[4])
    kept: list[tuple[float, float, float, float, float]] = []
    for b in out:
        if not any(abs(b[0] - k[0]) <= 0.5 * k[2] and abs(b[1] - k[1]) <= 0.5 * k[3]
                   for k in kept):  # fmt: skip
            kept.append(b)
    return kept


class LearnedDetector:
    """The car finder of the module docstring.

    car: the target's box model (its shape only: the size and centre fit). weights: an ONNX
    file of :func:`standoff_mj.sensing.train_detector.export_onnx` (None: the shipped one).
    threshold: heat-map score a detection needs, in (0, 1). min_side_px: a box's smaller
    side must be >= this [px] (a speck below a pixel is noise to the tracker). upscale_below_px:
    frames of fewer rows than this, and more than 64 (not a window), are enlarged (module
    docstring); 0: never.
    """

    def __init__(
        self, car: CarModel, weights: str | Path | None = None, threshold: float = 0.5,
        min_side_px: float = 1.0, upscale_below_px: int = UPSCALE_BELOW_PX,
    ) -> None:  # fmt: skip
        try:
            import onnxruntime as ort
        except ImportError as exc:  # a clear word, not a traceback
            raise RuntimeError(
                "camera.finder = 'learned' needs onnxruntime (pip install onnxruntime, or "
                "the project's 'learned' extra)"
            ) from exc
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"LearnedDetector.threshold must be in (0, 1), got {threshold!r}")
        path = Path(weights) if weights else default_weights()
        if not path.is_file():
            raise ValueError(f"camera.finder_weights: no such file {str(path)!r}")
        so = ort.SessionOptions()
        so.intra_op_num_threads = 1  # the sweep's workers each have a core
        so.inter_op_num_threads = 1
        so.log_severity_level = 3
        self._sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        self.weights = path
        self.threshold = float(threshold)
        self.min_side_px = float(min_side_px)
        self.upscale_below_px = int(upscale_below_px)
        self.car = car
        # The box model's fit, the colour finder's own (its colour tests are never run).
        self._fit = BlobDetector(BlobParams(), car)
        self.last_maps: np.ndarray | None = None

    def maps(self, img: np.ndarray) -> np.ndarray:
        """The net's (5, ceil(H/8)*2, ceil(W/8)*2) maps of an (H, W, 3) uint8 RGB frame."""
        h, w = img.shape[:2]
        ph, pw = -h % 8, -w % 8
        if ph or pw:
            img = np.pad(img, ((0, ph), (0, pw), (0, 0)), mode="edge")
        x = np.ascontiguousarray(img.transpose(2, 0, 1)[None], dtype=np.float32)
        x *= np.float32(1.0 / 255.0)
        return self._sess.run(None, {"image": x})[0][0]

    def detect_all(self, img: np.ndarray, tilt_rad: float) -> list[Blob]:
        """Every car in ``img`` (H, W, 3 uint8), highest score first, each fitted to the box
        model at the camera's elevation ``tilt_rad`` [rad]; ``n_candidates`` = the count."""
        h, w = img.shape[:2]
        k = 1
        if h > 64:  # a window (64 px or less) is searched as it is
            img, k = enlarge(img, self.upscale_below_px)
        m = self.last_maps = self.maps(img)
        boxes = []
        for cu, cv, bw, bh, _score in decode(m, self.threshold):
            cu, cv, bw, bh = cu / k, cv / k, bw / k, bh / k
            if cu >= w or cv >= h or min(bw, bh) < self.min_side_px:
                continue  # in the padding, or a speck
            boxes.append((cu, cv, bw, bh, max(int(round(bw * bh)), 1)))
        return self._fit.fit_boxes(boxes, tilt_rad)

    def detect(
        self, img: np.ndarray, expected_uv: tuple[float, float], tilt_rad: float
    ) -> Blob | None:
        """The car nearest ``expected_uv`` [px] (by its box centre), or None."""
        return nearest_blob(self.detect_all(img, tilt_rad), expected_uv)
