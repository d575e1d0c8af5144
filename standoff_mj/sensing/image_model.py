"""What a real camera does to the rendered frame before the detector sees it (issue #26).

MuJoCo renders a perfect pinhole image: no noise, no blur, no aliasing filter, a fixed
exposure. :class:`ImageModel` degrades that frame, in this order (the physical order; gains
and blur are linear, so only noise after them matters):

1. **Exposure and white balance**: per-channel gains ``exp(e + w_c)``, e (common, 1-sigma
   ``exposure_std``) and w_c (per channel, ``white_balance_std``) first-order Gauss-Markov
   processes with correlation time ``gain_tau_s`` (0: drawn afresh every frame), started
   from their stationary distribution.
2. **Blur**: one point-spread function per frame, a Gaussian of 1-sigma
   ``defocus_sigma_px`` (defocus) convolved with a line (motion blur over the exposure
   ``exposure_s``). The line is the image-plane motion of the image centre under the
   camera's angular rate omega_c (camera frame, x right, y up, looking along -z): a world
   point at the centre moves by (du, dv) = f T (omega_y, omega_x) [px] over T (u right,
   v down). The rate is the gimbal's (the change of the camera's rotation since the last
   frame) plus ``body_rate_leak`` times the vehicle's body rate (what the stabiliser does
   not cancel). Roll about the optical axis (a blur growing off the centre) and the
   translation blur (v T f / depth: 0.2 px at 10 m/s, 10 ms, 150 m) are not modelled.
3. **Sensor noise** in DN of the 8-bit frame: Gaussian with variance
   ``read_noise_dn^2 + shot_var_per_dn * S`` at signal S [DN] (shot noise is Poisson in
   electrons, variance S / g in DN for a conversion gain g [e-/DN]; Gaussian above ~10
   electrons), then rounded and clipped to [0, 255].
4. **JPEG** (``jpeg_quality`` 1-95, Pillow, a dependency of matplotlib): encoded and
   decoded, the codec's blocks and chroma subsampling as a compressed video link has them.

Anti-aliasing (``offsamples``) is MuJoCo's own multisampling of the offscreen buffer
(``model.vis.quality.offsamples``, read when the GL context is made), set on the rendered
camera's private model copy by :class:`standoff_mj.sensing.rendered.FrameRenderer`.

Every component is off by default; with all off, :attr:`ImageModel.enabled` is False and the
rendered camera neither builds one nor spawns its random stream (runs are bit-identical to
those before the model existed). Random draws per frame are fixed by the parameters (4
normals for the gains if either std > 0, one per pixel and channel for the noise), so a
seed gives the same images.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field

import numpy as np

from standoff_mj.frames import Mat3, Vec3
from standoff_mj.params import key
from standoff_mj.validate import non_negative

__all__ = [
    "ImageModelParams",
    "ImageModel",
    "gaussian_psf",
    "line_psf",
    "camera_rate_c",
    "motion_px",
]


@dataclass(frozen=True, slots=True)
class ImageModelParams:
    """``[camera.image]``: the rendered frame's degradations (module docstring); all off.

    read_noise_dn: read-noise 1-sigma [DN] >= 0. shot_var_per_dn: shot-noise variance per
    DN of signal [DN] >= 0 (1 / the conversion gain in e-/DN). defocus_sigma_px: Gaussian
    PSF 1-sigma [render px] >= 0. exposure_s: exposure time for the motion blur [s] >= 0,
    below the camera period. body_rate_leak: fraction of the body's angular rate reaching
    the camera through the gimbal [-] in [0, 1]. offsamples: MuJoCo multisampling samples
    per pixel, an integer in [0, 16] (0: none). exposure_std, white_balance_std: 1-sigma of
    the common and per-channel log gains [-] >= 0. gain_tau_s: their correlation time [s]
    >= 0 (0: independent frames). jpeg_quality: JPEG quality 1-95, 0 = no JPEG.
    """

    read_noise_dn: float = field(default=0.0, metadata=key("DN", "read-noise 1-sigma (0: none)"))
    shot_var_per_dn: float = field(
        default=0.0,
        metadata=key("DN", "shot-noise variance per DN of signal, 1/(e-/DN) (0: none)"),
    )
    defocus_sigma_px: float = field(
        default=0.0, metadata=key("px", "defocus: Gaussian PSF 1-sigma, render pixels (0: none)")
    )
    exposure_s: float = field(
        default=0.0, metadata=key("s", "exposure time of the motion blur (0: none)")
    )
    body_rate_leak: float = field(
        default=0.0,
        metadata=key("-", "fraction of the body angular rate the gimbal passes to the camera"),
    )
    offsamples: int = field(
        default=0, metadata=key("-", "MuJoCo multisampling (anti-aliasing) samples (0: none)")
    )
    exposure_std: float = field(
        default=0.0, metadata=key("-", "1-sigma of the log exposure gain, all channels (0: none)")
    )
    white_balance_std: float = field(
        default=0.0, metadata=key("-", "1-sigma of the log gain of each channel (0: none)")
    )
    gain_tau_s: float = field(
        default=0.0, metadata=key("s", "correlation time of the gains (0: new every frame)")
    )
    jpeg_quality: int = field(default=0, metadata=key("-", "JPEG quality 1-95 (0: no JPEG)"))

    def __post_init__(self) -> None:
        own = "ImageModelParams"
        for name in ("read_noise_dn", "shot_var_per_dn", "defocus_sigma_px", "exposure_s",
                     "exposure_std", "white_balance_std", "gain_tau_s"):  # fmt: skip
            non_negative(own, name, getattr(self, name))
        leak = self.body_rate_leak
        if isinstance(leak, bool) or not isinstance(leak, (int, float)) or not 0 <= leak <= 1:
            raise ValueError(f"{own}.body_rate_leak must be in [0, 1], got {leak!r}")
        for name, lo, hi in (("offsamples", 0, 16), ("jpeg_quality", 0, 95)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ValueError(f"{own}.{name} must be an integer in [{lo}, {hi}], got {v!r}")
        # Beyond ~8 sigma the kernel (8 sigma + 1 px wide) costs more than the frame is worth.
        if self.defocus_sigma_px > 8.0:
            raise ValueError(
                f"{own}.defocus_sigma_px must be <= 8 px, got {self.defocus_sigma_px!r}"
            )

    @property
    def enabled(self) -> bool:
        """True if any per-frame processing is on (multisampling is the renderer's)."""
        return (
            self.read_noise_dn > 0 or self.shot_var_per_dn > 0 or self.defocus_sigma_px > 0
            or self.exposure_s > 0 or self.exposure_std > 0 or self.white_balance_std > 0
            or self.jpeg_quality > 0
        )  # fmt: skip


def _gauss_1d(sigma_px: float) -> np.ndarray:
    if sigma_px <= 0.0:
        return np.ones(1)
    r = math.ceil(4.0 * sigma_px)
    g = np.exp(-0.5 * (np.arange(-r, r + 1, dtype=float) / sigma_px) ** 2)
    return g / g.sum()


def gaussian_psf(sigma_px: float) -> np.ndarray:
    """Sampled Gaussian PSF of 1-sigma ``sigma_px`` [px], (2r+1, 2r+1), r = ceil(4 sigma),
    summing to 1; ``[[1.0]]`` for sigma 0."""
    g = _gauss_1d(sigma_px)
    return np.outer(g, g)


def _convolve_full(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Full 2-D convolution of two small kernels (scipy.signal's import costs ~0.3 s)."""
    out = np.zeros((a.shape[0] + b.shape[0] - 1, a.shape[1] + b.shape[1] - 1))
    for (i, j), w in np.ndenumerate(b):
        if w:
            out[i : i + a.shape[0], j : j + a.shape[1]] += w * a
    return out


def line_psf(du_px: float, dv_px: float) -> np.ndarray:
    """Motion-blur PSF of a uniform sweep over the segment (-du/2, -dv/2)..(du/2, dv/2) [px]
    (u right = columns, v down = rows), odd-sized, centred, summing to 1.

    The segment is sampled every 1/8 px and each sample split bilinearly over its four
    pixels: the kernel's variance along the segment is L^2/12 (the uniform sweep) + 1/6 px^2
    (the bilinear split's triangle); ``[[1.0]]`` for a zero motion.
    """
    length = math.hypot(du_px, dv_px)
    if length == 0.0:
        return np.ones((1, 1))
    r = math.ceil(0.5 * max(abs(du_px), abs(dv_px))) + 1
    n = max(int(math.ceil(8.0 * length)), 2)
    s = (np.arange(n) + 0.5) / n - 0.5  # uniform over the exposure
    x, y = r + s * du_px, r + s * dv_px
    k = np.zeros((2 * r + 1, 2 * r + 1))
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    for dy, dx, w in ((0, 0, (1 - fx) * (1 - fy)), (0, 1, fx * (1 - fy)),
                      (1, 0, (1 - fx) * fy), (1, 1, fx * fy)):  # fmt: skip
        np.add.at(k, (y0 + dy, x0 + dx), w)
    return k / k.sum()


def camera_rate_c(R_prev_wc: Mat3, R_wc: Mat3, dt_s: float) -> Vec3:
    """Mean angular rate of a camera between two rotations (row-major 9-tuples, columns the
    camera axes in world) ``dt_s`` [s] apart, in the camera frame [rad/s] (x right, y up)."""
    a = np.asarray(R_prev_wc, float).reshape(3, 3)
    b = np.asarray(R_wc, float).reshape(3, 3)
    rel = a.T @ b  # the new camera axes in the old camera frame
    c = max(-1.0, min(1.0, 0.5 * (np.trace(rel) - 1.0)))
    ang = math.acos(c)
    w = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
    scale = 0.5 if ang < 1e-8 else ang / (2.0 * math.sin(ang))
    w = w * (scale / dt_s)
    return (float(w[0]), float(w[1]), float(w[2]))


def motion_px(omega_c: Vec3, exposure_s: float, f_px: float) -> tuple[float, float]:
    """Image-plane motion (du, dv) [px] of the image centre over ``exposure_s`` [s] under the
    camera rate ``omega_c`` [rad/s, camera frame], focal length ``f_px`` [px]: a positive
    yaw (omega_y) sweeps the scene right, a positive pitch (omega_x) down."""
    return (f_px * exposure_s * omega_c[1], f_px * exposure_s * omega_c[0])


class ImageModel:
    """The per-frame degradation of :class:`ImageModelParams` (module docstring).

    params: the keys. f_px: the render's focal length [px] (the motion blur's scale).
    rng: this model's own Generator (the rendered camera spawns it only when enabled).
    """

    def __init__(self, params: ImageModelParams, f_px: float, rng: np.random.Generator) -> None:
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"ImageModel.rng must be a numpy.random.Generator, got {rng!r}")
        self.params = params
        self.f_px = float(f_px)
        self._rng = rng
        self._defocus_1d = _gauss_1d(params.defocus_sigma_px)
        self._log_gain: np.ndarray | None = None  # (common, r, g, b) of the last frame
        self._t_last: float | None = None
        self.last_gain = (1.0, 1.0, 1.0)
        self.last_motion_px = (0.0, 0.0)

    def reset(self) -> None:
        """Forget the gain process's state (the random stream continues)."""
        self._log_gain = None
        self._t_last = None

    def gains(self, t: float) -> np.ndarray:
        """Per-channel gains (3,) [-] of the frame at ``t`` [s] (draws 4 normals if on)."""
        p = self.params
        if p.exposure_std <= 0.0 and p.white_balance_std <= 0.0:
            return np.ones(3)
        z = self._rng.standard_normal(4)
        sd = np.array([p.exposure_std, p.white_balance_std, p.white_balance_std,
                       p.white_balance_std])  # fmt: skip
        if self._log_gain is None or p.gain_tau_s <= 0.0 or self._t_last is None:
            x = sd * z  # stationary start / independent frames
        else:
            a = math.exp(-max(t - self._t_last, 0.0) / p.gain_tau_s)
            x = a * self._log_gain + math.sqrt(1.0 - a * a) * sd * z
        self._log_gain, self._t_last = x, t
        return np.exp(x[0] + x[1:])

    def psf(self, omega_c: Vec3) -> np.ndarray:
        """The PSF :meth:`apply` uses under ``omega_c`` [rad/s]: defocus convolved with the
        motion line (the tests' and the docs' view; apply runs the two as separate passes)."""
        du, dv = motion_px(omega_c, self.params.exposure_s, self.f_px)
        return _convolve_full(np.outer(self._defocus_1d, self._defocus_1d), line_psf(du, dv))

    def apply(self, img: np.ndarray, t: float, omega_c: Vec3 = (0.0, 0.0, 0.0)) -> np.ndarray:
        """The degraded (H, W, 3) uint8 frame of the rendered ``img`` (H, W, 3 uint8) at
        ``t`` [s] with the camera rate ``omega_c`` [rad/s, camera frame]; a new array."""
        from scipy import ndimage  # here: camera.py imports this module on every run

        p = self.params
        x = img.astype(np.float32)
        g = self.gains(t)
        self.last_gain = (float(g[0]), float(g[1]), float(g[2]))
        if p.exposure_std > 0.0 or p.white_balance_std > 0.0:
            x *= g.astype(np.float32)
        # Edge pixels repeat ("nearest"): the scene goes on past the frame, a zero border
        # would darken it.
        g1 = self._defocus_1d
        if g1.size > 1:  # separable: two 1-D passes
            g1 = g1.astype(np.float32)
            x = ndimage.correlate1d(x, g1, axis=0, mode="nearest")
            x = ndimage.correlate1d(x, g1, axis=1, mode="nearest")
        du, dv = motion_px(omega_c, p.exposure_s, self.f_px)
        self.last_motion_px = (du, dv)
        line = line_psf(du, dv)
        if line.size > 1:
            x = ndimage.convolve(x, line[:, :, None].astype(np.float32), mode="nearest")
        if p.read_noise_dn > 0.0 or p.shot_var_per_dn > 0.0:
            var = np.maximum(x, 0.0) * np.float32(p.shot_var_per_dn)
            var += np.float32(p.read_noise_dn**2)
            x += np.sqrt(var) * self._rng.standard_normal(x.shape, dtype=np.float32)
        out = np.clip(np.rint(x), 0.0, 255.0).astype(np.uint8)
        if p.jpeg_quality > 0:
            out = _jpeg(out, p.jpeg_quality)
        return out


def _jpeg(img: np.ndarray, quality: int) -> np.ndarray:
    from PIL import Image  # matplotlib's dependency: always installed with it

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="JPEG", quality=quality)
    buf.seek(0)
    return np.asarray(Image.open(buf).convert("RGB"))
