"""Train the learned car detector from the simulator's own labelled frames (torch, CPU).

``standoff-mj train-detector [--scenes 200] [--frames 40] [--steps 8000] [--batch 48]
[--seed 0] [--out models/detector/cars.onnx]`` renders ``scenes x frames`` labelled frames
(:func:`standoff_mj.sensing.car_frames.labelled_frames`, seed ``--seed``), trains the
heat-map net of :func:`build_net` on random 112 x 112 crops of them (a frame under 240 rows
enlarged first, as the finder enlarges it) and writes the ONNX file that
:class:`standoff_mj.sensing.learned.LearnedDetector` runs with onnxruntime. Needs the
``train`` extra (``pip install -e .[train]``: torch, onnx); inference does not.

The net is a CenterNet-class heat-map detector sized for this CPU (~95 M multiply-adds on a
320 x 240 frame): a stride-8 encoder (3x3 convolutions, batch norm, ReLU; two dilated
layers widen the receptive field to a near car's ~100 px) and one stride-4 decoder level
with a skip. Its five output channels at stride 4: the car-centre heat-map (logit), the
centre's sub-cell offset (2, in cells) and log width / height (2, in cells). Loss: the
focal loss of CenterNet (Zhou et al. 2019, alpha 2, beta 4) on Gaussian centre targets
(sigma a sixth of the box, >= 0.8 cell) plus L1 on offset and log size at each centre.
Deterministic for a seed on one thread count (torch's CPU kernels; the frames bit for bit).
"""

from __future__ import annotations

import math
import time

import numpy as np

from standoff_mj.sensing.learned import STRIDE, enlarge

__all__ = ["STRIDE", "CROP", "build_net", "targets", "train", "export_onnx"]

CROP = 112  # training crop side [px] (a multiple of 8; fits a 160 x 120 frame)


def build_net():
    """The :class:`HeatmapNet` module (torch imported here)."""
    import torch
    from torch import nn

    def block(cin, cout, stride=1, dil=1):
        return nn.Sequential(
            nn.Conv2d(cin, cout, 3, stride, padding=dil, dilation=dil, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )

    class HeatmapNet(nn.Module):
        """uint8-scaled RGB (N, 3, H, W) in [0, 1] -> (N, 5, H/4, W/4) (module docstring)."""

        def __init__(self) -> None:
            super().__init__()
            self.s2 = block(3, 12, 2)
            self.s4 = nn.Sequential(block(12, 20, 2), block(20, 20))
            self.s8 = nn.Sequential(block(20, 32, 2), block(32, 32, dil=2), block(32, 32, dil=4))
            self.fuse = nn.Sequential(nn.Conv2d(52, 24, 1, bias=False), nn.BatchNorm2d(24),
                                      nn.ReLU(inplace=True), block(24, 24))  # fmt: skip
            self.head = nn.Conv2d(24, 5, 1)
            with torch.no_grad():  # start at a prior of 1 % car per cell
                self.head.bias.zero_()
                self.head.bias[0] = -4.6

        def forward(self, x):
            a = self.s4(self.s2(x))
            b = self.s8(a)
            up = nn.functional.interpolate(b, size=a.shape[-2:], mode="nearest")
            return self.head(self.fuse(torch.cat([a, up], 1)))

    return HeatmapNet()


def targets(boxes: np.ndarray, h: int, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Training targets of one crop (h x w px) with ``boxes`` (k, 4) [u0, v0, u1, v1] px:
    heat (H/4, W/4) float32 in [0, 1], regression (4, H/4, W/4) float32 (offset u, v [cell],
    log w, log h [cell]) and its mask (H/4, W/4) bool (the centre cells)."""
    gh, gw = h // STRIDE, w // STRIDE
    heat = np.zeros((gh, gw), np.float32)
    reg = np.zeros((4, gh, gw), np.float32)
    mask = np.zeros((gh, gw), bool)
    yy, xx = np.mgrid[0:gh, 0:gw]
    for u0, v0, u1, v1 in boxes:
        cu, cv = 0.5 * (u0 + u1) / STRIDE, 0.5 * (v0 + v1) / STRIDE
        bw, bh = max(u1 - u0, 1.0) / STRIDE, max(v1 - v0, 1.0) / STRIDE
        iu, iv = int(cu), int(cv)
        if not (0 <= iu < gw and 0 <= iv < gh):
            continue
        sig = max(math.sqrt(bw * bh) / 6.0, 0.8)
        g = np.exp(-((xx - (iu + 0.5)) ** 2 + (yy - (iv + 0.5)) ** 2) / (2 * sig * sig))
        np.maximum(heat, g.astype(np.float32), out=heat)
        heat[iv, iu] = 1.0
        reg[:, iv, iu] = (cu - iu, cv - iv, math.log(bw), math.log(bh))
        mask[iv, iu] = True
    return heat, reg, mask


def _crop(rng, img, boxes):
    """A random CROP x CROP crop (on a car in 70 % of the crops that can have one) and its
    boxes (centre inside, clipped to the crop). A small frame is first enlarged as the
    finder enlarges it (:func:`standoff_mj.sensing.learned.enlarge`)."""
    img, k = enlarge(img)
    if k > 1:
        boxes = np.asarray(boxes, np.float32) * k
    h, w = img.shape[:2]
    if len(boxes) and rng.random() < 0.7:
        u0, v0, u1, v1 = boxes[int(rng.integers(len(boxes)))]
        cu, cv = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
        x0 = int(np.clip(cu - rng.uniform(8, CROP - 8), 0, w - CROP))
        y0 = int(np.clip(cv - rng.uniform(8, CROP - 8), 0, h - CROP))
    else:
        x0, y0 = int(rng.integers(0, w - CROP + 1)), int(rng.integers(0, h - CROP + 1))
    out = []
    for u0, v0, u1, v1 in boxes:
        cu, cv = 0.5 * (u0 + u1) - x0, 0.5 * (v0 + v1) - y0
        if 0 <= cu < CROP and 0 <= cv < CROP:
            out.append((max(u0 - x0, 0), max(v0 - y0, 0), min(u1 - x0, CROP), min(v1 - y0, CROP)))
    c = img[y0 : y0 + CROP, x0 : x0 + CROP]
    if rng.random() < 0.5:  # a mirrored street is a street
        c = c[:, ::-1]
        out = [(CROP - b[2], b[1], CROP - b[0], b[3]) for b in out]
    return np.ascontiguousarray(c), np.asarray(out, np.float32).reshape(-1, 4)


def _loss(torch, out, heat, reg, mask):
    p = torch.sigmoid(out[:, 0]).clamp(1e-4, 1 - 1e-4)
    pos = heat.eq(1.0).float()
    neg = (1.0 - pos) * (1.0 - heat) ** 4
    focal = -(pos * (1 - p) ** 2 * torch.log(p) + neg * p**2 * torch.log(1 - p)).sum()
    n = pos.sum().clamp(min=1.0)
    m = mask.unsqueeze(1).float()
    l1 = (torch.abs(out[:, 1:] - reg) * m).sum() / n
    return focal / n + l1, focal / n, l1


def train(frames, steps: int, seed: int, batch: int = 32, lr: float = 2e-3, log=print):
    """The trained net (eval mode) from a :class:`~standoff_mj.sensing.car_frames.FrameSet`:
    Adam at ``lr`` with a cosine decay over ``steps`` batches of ``batch`` crops."""
    import torch

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = build_net()
    opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=1e-5)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps,
                                                pct_start=max(0.05, 3.0 / steps))  # fmt: skip
    n = len(frames.images)
    t0 = time.perf_counter()
    net.train()
    for step in range(steps):
        xs, hs, rs, ms = [], [], [], []
        for k in rng.integers(0, n, batch):
            c, b = _crop(rng, frames.images[k], frames.boxes[k])
            h, r, m = targets(b, CROP, CROP)
            xs.append(c)
            hs.append(h)
            rs.append(r)
            ms.append(m)
        x = torch.from_numpy(np.stack(xs)).permute(0, 3, 1, 2).float() / 255.0
        out = net(x)
        loss, fl, l1 = _loss(torch, out, *(torch.from_numpy(np.stack(a)) for a in (hs, rs, ms)))
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 100 == 0 or step == steps - 1:
            log(f"step {step:5d}/{steps}: loss {loss.item():.3f} (focal {fl.item():.3f}, "
                f"L1 {l1.item():.3f}), {time.perf_counter() - t0:.0f} s")  # fmt: skip
    net.eval()
    return net


def export_onnx(net, path) -> None:
    """Write ``net`` as ONNX (input ``image``: (1, 3, H, W) float32 in [0, 1], any H, W that
    are multiples of 8; output ``maps``: (1, 5, H/4, W/4))."""
    import warnings

    import torch

    x = torch.zeros(1, 3, 240, 320)
    with warnings.catch_warnings():  # the TorchScript exporter's notice of its successor
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            net, (x,), str(path), input_names=["image"], output_names=["maps"],
            dynamic_axes={"image": {2: "h", 3: "w"}, "maps": {2: "gh", 3: "gw"}},
            opset_version=17, dynamo=False,
        )  # fmt: skip
