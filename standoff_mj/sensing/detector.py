"""Find the target in an RGB frame: colour threshold, connected components, shape filters.

The image-processing half of the rendered camera (:mod:`standoff_mj.sensing.rendered`); it
knows the target's colours and box shapes (read from the MJCF), nothing of its position.

1. Colour (HSV, numpy): a pixel is "paint" if its hue is within ``hue_tol_deg`` of the
   paint's, saturation >= ``min_saturation`` and value >= ``min_value`` (the car's faces
   are lit differently, the hue stays); it is "glass" if it is within ``glass_tol`` (RGB
   distance, [0, 1] units) of the window colour. The car's silhouette is paint + glass.
2. Connected components (``scipy.ndimage.label``, 8-connected) of that mask after a 1-px
   closing (the tyres split the paint).
3. Shape filters: a component needs >= ``min_area_px`` paint pixels (a dark window alone is
   not a car) and a box aspect (long / short side) <= ``max_aspect``.
4. ``detect_all`` returns every remaining component (the candidates, for data association
   downstream); ``detect`` the one nearest the expected pixel (where the gimbal is aimed:
   the estimate), the others counted (``n_candidates``).

The box (u, v, size) of the :class:`standoff_mj.signals.Detection` contract comes from the
component's bounding box and the car's box model: the corners of its boxes (body and
cabin), turned by a yaw psi and seen from the camera's elevation e along the line of sight
(orthographic: the car spans < 2 % of the range at 150 m), give an image extent (W, V)(psi)
per metre and the offset of the box centre from the ``target_center`` site. A search over
psi in 1-deg steps fits the scale k = f / depth [px/m] to the measured (W, V) by least
squares; size = k 2 r_b (the bounding-sphere diameter the model detector reports) and the
centre = box centre minus k times the fitted offset (averaged over the four yaws with the
same extents, which a silhouette cannot tell apart).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from standoff_mj.validate import positive

__all__ = ["BlobParams", "Blob", "BlobDetector", "CarModel", "rgb_to_hsv", "nearest_blob"]

_EIGHT = np.ones((3, 3), bool)
_PSI = np.radians(np.arange(0.0, 360.0, 1.0))


@dataclass(frozen=True, slots=True)
class BlobParams:
    """Colour and shape thresholds of :class:`BlobDetector`.

    hue_tol_deg: accepted hue distance from the paint's [deg] > 0. min_saturation,
    min_value: paint HSV thresholds in [0, 1]. glass_tol: RGB distance to the window colour
    [0-1 units] > 0. min_area_px: paint pixels a blob needs [px] >= 1. max_aspect: largest
    long/short side ratio of a blob's box [-] >= 1 (a car is ~1:1 to ~4:1 at any view; a
    strip of roadside paint is longer).
    """

    hue_tol_deg: float = 12.0
    min_saturation: float = 0.55
    min_value: float = 0.25
    glass_tol: float = 0.12
    min_area_px: int = 2
    max_aspect: float = 6.0

    def __post_init__(self) -> None:
        own = "BlobParams"
        positive(own, "hue_tol_deg", self.hue_tol_deg)
        for name in ("min_saturation", "min_value"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0):
                raise ValueError(f"{own}.{name} must be in [0, 1], got {v!r}")
        positive(own, "glass_tol", self.glass_tol)
        positive(own, "min_area_px", self.min_area_px)
        if not self.max_aspect >= 1.0:
            raise ValueError(f"{own}.max_aspect must be >= 1, got {self.max_aspect!r}")


@dataclass(frozen=True, slots=True)
class Blob:
    """One detected blob, in the rendered image's pixels.

    u_px, v_px: the ``target_center`` site's estimated image [px] (u right, v down,
    continuous: pixel column i covers [i, i+1)). size_px: bounding-sphere diameter [px].
    width_px, height_px: the blob's bounding box [px]. area_px: its paint pixels.
    yaw_deg: fitted yaw of the car relative to the line of sight [deg]. n_candidates: blobs
    that passed the filters in this frame (1 = no look-alike in view). box_u_px, box_v_px:
    the bounding box's centre [px] (the nearest-to-the-aim choice of ``detect`` uses it).
    """

    u_px: float
    v_px: float
    size_px: float
    width_px: float
    height_px: float
    area_px: int
    yaw_deg: float
    n_candidates: int
    box_u_px: float = math.nan
    box_v_px: float = math.nan


@dataclass(frozen=True, slots=True)
class CarModel:
    """What the detector knows of the target, from the MJCF.

    corners_m: (N, 3) box corners relative to the ``target_center`` site, target frame
    (x forward, z up) [m]. paint_rgb, glass_rgb: material colours [0, 1].
    radius_m: bounding-sphere radius [m] (the reported size's).
    """

    corners_m: np.ndarray
    paint_rgb: tuple[float, float, float]
    glass_rgb: tuple[float, float, float]
    radius_m: float

    @classmethod
    def from_model(
        cls, model, paint_geom: str = "target_body", glass_geom: str = "target_cabin",
        site: str = "target_center",
    ) -> CarModel:  # fmt: skip
        """The car's body and cabin boxes and their materials' colours."""
        sid = model.site(site).id
        centre = model.site_pos[sid]
        corners = []
        rgb = []
        signs = np.array([(a, b, c) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
        for name in (paint_geom, glass_geom):
            g = model.geom(name).id
            if model.geom_quat[g][0] != 1.0:
                raise ValueError(f"CarModel: geom {name!r} must be axis-aligned in its body")
            corners.append(model.geom_pos[g] - centre + signs * model.geom_size[g])
            mat = model.geom_matid[g]
            c = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
            rgb.append(tuple(float(x) for x in c[:3]))
        return cls(np.concatenate(corners), rgb[0], rgb[1], float(model.site_size[sid, 0]))


def nearest_blob(blobs: list[Blob], expected_uv: tuple[float, float]) -> Blob | None:
    """The blob whose bounding-box centre is nearest ``expected_uv`` [px], or None."""
    if not blobs:
        return None
    eu, ev = expected_uv
    return min(blobs, key=lambda b: (b.box_u_px - eu) ** 2 + (b.box_v_px - ev) ** 2)


def rgb_to_hsv(img: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hue [deg, 0-360), saturation [0, 1], value [0, 1] of an (H, W, 3) RGB image in [0, 1]."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    mx = img.max(axis=-1)
    c = mx - img.min(axis=-1)
    safe = np.where(c > 0.0, c, 1.0)
    h = np.where(
        mx == r,
        ((g - b) / safe) % 6.0,
        np.where(mx == g, (b - r) / safe + 2.0, (r - g) / safe + 4.0),
    )
    h = np.where(c > 0.0, h * 60.0, 0.0)
    s = np.where(mx > 0.0, c / np.where(mx > 0.0, mx, 1.0), 0.0)
    return h, s, mx


class BlobDetector:
    """The target finder: ``detect(img, expected_uv, tilt_rad)`` -> :class:`Blob` | None."""

    def __init__(self, params: BlobParams, car: CarModel) -> None:
        self.params = params
        self.car = car
        h, _, _ = rgb_to_hsv(np.asarray(car.paint_rgb, float))
        self._hue = float(h)
        self._glass_u8 = np.round(np.asarray(car.glass_rgb) * 255.0).astype(np.int16)
        self._glass_d2 = int((params.glass_tol * 255.0) ** 2)
        lo, hi = self._hue - params.hue_tol_deg, self._hue + params.hue_tol_deg
        # The integer path holds for a band within [0, 60) deg; otherwise float HSV.
        self._fast = (
            (lo, hi, params.min_saturation * 100.0, params.min_value * 255.0)
            if 0.0 <= lo and hi < 60.0
            else None
        )
        self._tilt = math.nan

    def masks(self, img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(paint, silhouette) (H, W) bool masks of an (H, W, 3) uint8 RGB frame."""
        p = self.params
        if self._fast is not None:
            paint = self._paint_fast(img)
        else:
            rgb = img.astype(np.float32) * np.float32(1.0 / 255.0)
            h, s, v = rgb_to_hsv(rgb)
            dh = np.abs((h - self._hue + 180.0) % 360.0 - 180.0)
            paint = (dh <= p.hue_tol_deg) & (s >= p.min_saturation) & (v >= p.min_value)
        # int32: a channel difference reaches 255 and its square 65025, past int16's 32767
        # (in int16, white and sunlit roofs wrapped to small distances and read as glass).
        d = img.astype(np.int32) - self._glass_u8
        d *= d
        glass = d.sum(axis=-1) <= self._glass_d2
        return paint, paint | glass

    def _paint_fast(self, img: np.ndarray) -> np.ndarray:
        # The HSV test in integers for a hue band inside the red-max, blue-min sector
        # [0, 60) deg (an orange paint): hue = 60 (g - b) / (r - b), s = (r - b) / r, v = r.
        lo, hi, smin, vmin = self._fast
        r = img[..., 0].astype(np.int16)
        g = img[..., 1].astype(np.int16)
        b = img[..., 2].astype(np.int16)
        c = r - b
        gb = (g - b) * 60
        return (
            (r >= g) & (g >= b) & (r >= vmin) & (c * 100 >= smin * r)
            & (gb >= lo * c) & (gb <= hi * c)
        )  # fmt: skip

    def _extents(self, tilt_rad: float) -> None:
        # Image extents and site offset per yaw, per metre, orthographic at elevation e.
        if tilt_rad == self._tilt:
            return
        e = abs(tilt_rad)
        se, ce = math.sin(e), math.cos(e)
        c = self.car.corners_m
        cp, sp = np.cos(_PSI)[:, None], np.sin(_PSI)[:, None]
        x = cp * c[:, 0] - sp * c[:, 1]  # along the line of sight (away)
        y = sp * c[:, 0] + cp * c[:, 1]  # to the left
        right = -y
        up = c[:, 2] * ce + x * se
        self._w = right.max(1) - right.min(1)
        self._v = up.max(1) - up.min(1)
        self._off_r = 0.5 * (right.max(1) + right.min(1))
        self._off_u = 0.5 * (up.max(1) + up.min(1))
        self._tilt = tilt_rad

    def detect(
        self, img: np.ndarray, expected_uv: tuple[float, float], tilt_rad: float
    ) -> Blob | None:
        """The car nearest ``expected_uv`` [px] in ``img`` (H, W, 3 uint8), or None.

        tilt_rad: the camera's elevation (negative: looking down) [rad], for the box model.
        Nearest by the bounding-box centre; the others are counted in ``n_candidates``.
        """
        return nearest_blob(self.detect_all(img, tilt_rad), expected_uv)

    def detect_all(self, img: np.ndarray, tilt_rad: float) -> list[Blob]:
        """Every car-like blob in ``img`` (H, W, 3 uint8), in label order (top to bottom).

        tilt_rad: the camera's elevation (negative: looking down) [rad], for the box model.
        Each blob's ``n_candidates`` is the number returned.
        """
        p = self.params
        paint, sil = self.masks(img)
        if not paint.any():
            return []
        rows = np.flatnonzero(sil.any(axis=1))
        cols = np.flatnonzero(sil.any(axis=0))
        # Work on the window around the silhouette pixels (a few per cent of the frame),
        # with a margin for the closing.
        y0, x0 = max(int(rows[0]) - 3, 0), max(int(cols[0]) - 3, 0)
        win = (slice(y0, int(rows[-1]) + 4), slice(x0, int(cols[-1]) + 4))
        paint, sil = paint[win], sil[win]
        closed = ndimage.binary_closing(sil, structure=_EIGHT) | sil
        labels, n = ndimage.label(closed, structure=_EIGHT)
        slices = ndimage.find_objects(labels)
        areas = ndimage.sum_labels(paint, labels, np.arange(1, n + 1))
        boxes = []
        for i, sl in enumerate(slices):
            if sl is None or areas[i] < p.min_area_px:
                continue
            ys, xs = sl
            w = float(xs.stop - xs.start)
            hgt = float(ys.stop - ys.start)
            if max(w, hgt) > p.max_aspect * min(w, hgt):
                continue
            cu, cv = 0.5 * (xs.start + xs.stop) + x0, 0.5 * (ys.start + ys.stop) + y0
            boxes.append((cu, cv, w, hgt, int(areas[i])))
        return self.fit_boxes(boxes, tilt_rad)

    def fit_boxes(self, boxes, tilt_rad: float) -> list[Blob]:
        """The box model fitted to each bounding box ``(centre u, centre v, width, height
        [px], area [px])`` at the camera's elevation ``tilt_rad`` [rad]: the site centre,
        bounding size and yaw of each (module docstring); ``n_candidates`` = their count.
        Any finder's boxes (the learned one's too) become the same measurement so."""
        if not boxes:
            return []
        self._extents(tilt_rad)
        return [self._fit(b, len(boxes)) for b in boxes]

    def _fit(self, box, count: int) -> Blob:
        """The box model fitted to one component's bounding box (module docstring)."""
        cu, cv, w, hgt, area = box
        a, b = self._w, self._v
        # Least-squares scale per yaw, then the yaw with the smallest relative residual.
        k = (w * a + hgt * b) / (a * a + b * b)
        res = (k * a / w - 1.0) ** 2 + (k * b / hgt - 1.0) ** 2
        j = int(np.argmin(res))
        kj = float(k[j])
        # psi, -psi, 180 -+ psi give (nearly) the same extents: only the cabin's offset along
        # the car tells them apart, and a box cannot see which way it faces. Average their
        # offsets: the error is then half the cabin's asymmetry, not all of it.
        mates = np.array([j, -j, 180 - j, 180 + j]) % 360
        u = cu - kj * float(self._off_r[mates].mean())
        v = cv + kj * float(self._off_u[mates].mean())  # image v grows downward
        size = kj * 2.0 * self.car.radius_m
        return Blob(u, v, size, w, hgt, area, math.degrees(_PSI[j]), count, cu, cv)
