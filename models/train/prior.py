"""The balloon prior from the mask alone (issue 14 item 2), in Python for training and evaluation.

`balloon` mirrors `src/layers/prior.rs` (`distance_to_outside` and `balloon`) on a crop mask:
the silhouette (coverage ≥ 0.5) inflated into a height field whose normals are exact at the
occluding contour and smooth inside. `prior_n1n2` turns its two layers into the paper's
(and the dataset's) N1/N2 convention, which is what S1 predicts and what `nets.S1(prior=True)`
takes as input channels.
"""

import numpy as np
import torch
from scipy import ndimage

# The dataset's N2 (DESIGN §2) is the *inward* normal where the refracted ray leaves the object;
# the balloon's back layer carries the *outward* normal there (layers convention), so the prior
# for N2 is the back normal negated. Measured, not assumed: `evaluate.py --prior-only` gives
# the error of both signs (models/README.md, "Issue 14").
N2_SIGN = -1.0


def distance_to_outside(inside: np.ndarray) -> np.ndarray:
    """[H, W] bool → [H, W] float64: each pixel's exact Euclidean distance (pixels) to the nearest
    pixel with `inside` false, pixels beyond the image counting as outside (`prior.rs`'s
    `distance_to_outside`, there by Felzenszwalb–Huttenlocher, here by scipy's exact EDT)."""
    h, w = inside.shape
    padded = np.zeros((h + 2, w + 2), dtype=bool)
    padded[1:-1, 1:-1] = inside
    return ndimage.distance_transform_edt(padded)[1:-1, 1:-1]


def _height(mask: np.ndarray):
    """The balloon's height field of `mask` and its central differences (0 beyond the image):
    (inside, D, h, hx, hy), as `balloon`'s docstring defines them; shared by `balloon` and
    `traced_n2`."""
    inside = np.asarray(mask) >= 0.5
    d = distance_to_outside(inside)
    dmax = max(float(d.max()), 1.0)
    e = np.maximum(d - 0.5, 0.0)
    h = np.where(d > 0.0, np.sqrt(np.maximum(e * (2.0 * dmax - e), 0.0)), 0.0)
    hp = np.pad(h, 1)
    return inside, dmax, h, (hp[1:-1, 2:] - hp[1:-1, :-2]) / 2.0, (hp[2:, 1:-1] - hp[:-2, 1:-1]) / 2.0


def balloon(mask: np.ndarray) -> np.ndarray:
    """The balloon prior of a coverage mask [H, W] (image rows top to bottom): [6, H, W] float32,
    the front layer's outward normal then the back layer's outward normal, unit, camera space
    (x right, y up, z towards the camera); zero off the silhouette.

    Mirrors `src/layers/prior.rs` exactly: inside = mask ≥ 0.5; d = each inside pixel's exact
    Euclidean distance (pixels) to the nearest outside pixel, the image padded by one pixel of
    outside all round (so the crop's border is a boundary); D = max(max d, 1); height
    h = √(e (2D − e)) with e = max(d − 0.5, 0) where d > 0, else 0; hx, hy the central
    differences of h (0 beyond the image), image y down; front (−hx, hy, 1) and back
    (−hx, hy, −1), normalised, on inside pixels only. (Rust computes in f32; this in f64, so
    the two agree to f32 rounding.)"""
    inside, _, _, hx, hy = _height(mask)
    ones = np.ones_like(hx)
    front = np.stack([-hx, hy, ones])
    back = np.stack([-hx, hy, -ones])
    front /= np.linalg.norm(front, axis=0, keepdims=True)
    back /= np.linalg.norm(back, axis=0, keepdims=True)
    out = np.concatenate([front, back]) * inside[None]
    return out.astype(np.float32)


def prior_n1n2(mask: np.ndarray, n2_sign: float = N2_SIGN) -> np.ndarray:
    """[H, W] coverage → [6, H, W] float32: the balloon's N1 (front normal, towards the camera)
    and N2 (`n2_sign` × the back layer's outward normal; −1 gives the inward normal of the
    dataset's convention, DESIGN §2), zero off the silhouette. The back normal is taken where
    the *straight* ray leaves the balloon, not the refracted one (no tracing)."""
    b = balloon(mask)
    b[3:6] *= n2_sign
    return b


def prior_batch(mask: torch.Tensor, n2_sign: float = N2_SIGN) -> torch.Tensor:
    """[B, 1, H, W] coverage → [B, 6, H, W] prior N1/N2 (`prior_n1n2` per sample)."""
    m = mask.detach().cpu().numpy()
    return torch.from_numpy(np.stack([prior_n1n2(m[k, 0], n2_sign) for k in range(m.shape[0])])).to(mask.device)


def _bilinear(a: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """a [H, W] at (x, y) (column, row; pixel centres at integers), 0 beyond the image."""
    h, w = a.shape
    p = np.pad(a, 1)
    x, y = np.clip(x + 1.0, 0.0, w + 0.999), np.clip(y + 1.0, 0.0, h + 0.999)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, w + 1), np.minimum(y0 + 1, h + 1)
    fx, fy = x - x0, y - y0
    return (p[y0, x0] * (1 - fx) + p[y0, x1] * fx) * (1 - fy) + (p[y1, x0] * (1 - fx) + p[y1, x1] * fx) * fy


def traced_n2(mask: np.ndarray, ior: float = 1.4723, step: float = 0.25) -> np.ndarray:
    """An N2 of the balloon by the paper's definition (an evaluation baseline, not an input
    channel, and not in `prior.rs`): each pixel's ray (orthographic, as `evaluate.py`'s
    ellipsoid prior) refracts at the balloon's front surface z = h, travels inside until it
    meets the back surface z = −h (marched in `step`-pixel steps, then bisected), and N2 is the
    inward normal there, camera space. [3, H, W] float32, zero off the silhouette."""
    inside, dmax, hgt, gx, gy = _height(mask)
    ys, xs = np.nonzero(inside)
    # Image coordinates: x right, y down, z towards the camera; the ray is (0, 0, −1).
    n1 = np.stack([-gx[ys, xs], -gy[ys, xs], np.ones(len(xs))])
    n1 /= np.linalg.norm(n1, axis=0, keepdims=True)
    eta = 1.0 / ior
    cosi = n1[2]
    t = np.array([0.0, 0.0, -eta])[:, None] + (eta * cosi - np.sqrt(1.0 - eta * eta * (1.0 - cosi * cosi))) * n1
    p0 = np.stack([xs.astype(float), ys.astype(float), hgt[ys, xs]])

    def below(s):  # inside the back surface's far side: z ≤ −h(x, y)
        p = p0 + s * t
        return p[2] <= -_bilinear(hgt, p[0], p[1])

    lo = np.zeros(len(xs))
    hi = np.full(len(xs), np.nan)
    for k in range(1, int(np.ceil(8.0 * dmax / step)) + 2):
        s = np.full(len(xs), k * step)
        hit = np.isnan(hi) & below(s)
        hi[hit] = s[hit]
        lo[np.isnan(hi)] = k * step
        if not np.isnan(hi).any():
            break
    hi = np.where(np.isnan(hi), lo, hi)
    lo = np.maximum(hi - step, 0.0)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        b = below(mid)
        hi, lo = np.where(b, mid, hi), np.where(b, lo, mid)
    p = p0 + hi * t
    ex, ey = _bilinear(gx, p[0], p[1]), _bilinear(gy, p[0], p[1])
    n2 = np.stack([ex, -ey, np.ones(len(xs))])  # inward (hx, −hy, 1), camera space (y up)
    n2 /= np.linalg.norm(n2, axis=0, keepdims=True)
    out = np.zeros((3,) + inside.shape, dtype=np.float32)
    out[:, ys, xs] = n2
    return out
