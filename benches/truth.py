"""What the truth-against-`tnvs` benches share (`benches/photo_env.py`, `benches/env_align.py`,
`benches/elevation.py`, `benches/hidden_fill.py`): the truth's views traced and the photo and
its mask written, reading and writing OpenEXR, the tone map of `src/metrics.rs` (clamp to
[0, 1], sRGB), masked PSNR, and a mask dilation.
"""
import subprocess

import numpy as np
import OpenEXR
from PIL import Image


def trace_views(bin_dir, shape, env, angles, size, t, extra=()):
    """The truth at each of `angles` (0 among them), traced by `tnvs-synth render` with 16
    samples in every pixel at `size` ("WxH"), as {angle: (rgb, mask)}; the view at 0 is also
    written as the photo, `t/photo.exr`, and its mask, `t/mask.png`."""
    views = {}
    for a in angles:
        out = t / f"truth_{a}.exr"
        subprocess.run([bin_dir / "tnvs-synth", "render", "--shape", shape, "--env", env, "--angle", str(a), *extra, "--size", size, "--spp", "16", "--aa-everywhere", "-o", out], check=True, capture_output=True)
        views[a] = read(out)
    photo, mask = views[0]
    write_rgb(t / "photo.exr", photo)
    Image.fromarray((np.clip(mask, 0, 1) * 255 + 0.5).astype(np.uint8)).save(t / "mask.png")
    return views


def read(path):
    ch = OpenEXR.File(str(path)).channels()
    return ch["RGB"].pixels.astype(np.float64), (ch["mask.Y"].pixels.astype(np.float64) if "mask.Y" in ch else None)


def write_rgb(path, rgb):
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"RGB": rgb.astype(np.float32)}).write(str(path))


def tone(x):
    x = np.clip(np.nan_to_num(x, nan=0.0), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def psnr(a, b, w):
    se = ((tone(a) - tone(b)) ** 2).sum(-1) / 3
    return -10 * np.log10(max((se * w).sum() / max(w.sum(), 1e-9), 1e-12))


def dilate(m, r):
    out = m.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out = np.maximum(out, np.roll(np.roll(m, dy, 0), dx, 1))
    return out
