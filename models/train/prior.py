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
    inside = np.asarray(mask) >= 0.5
    d = distance_to_outside(inside)
    dmax = max(float(d.max()), 1.0)
    e = np.maximum(d - 0.5, 0.0)
    height = np.where(d > 0.0, np.sqrt(np.maximum(e * (2.0 * dmax - e), 0.0)), 0.0)
    hp = np.pad(height, 1)
    hx = (hp[1:-1, 2:] - hp[1:-1, :-2]) / 2.0
    hy = (hp[2:, 1:-1] - hp[:-2, 1:-1]) / 2.0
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
