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

# The dataset's N2 (docs/design.md "Normals") is the *inward* normal where the refracted ray leaves the object;
# the balloon's back layer carries the *outward* normal there (layers convention), so the prior
# for N2 is the back normal negated. Measured, not assumed: `evaluate.py --prior-only` gives
# the error of both signs (docs/experiments/2026-12-layered-s1.md, "The prior").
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
    return (inside, dmax, h, *_gradient(h))


def _gradient(h: np.ndarray):
    """Central differences (hx, hy) of a height field, 0 beyond the image, image y down."""
    hp = np.pad(h, 1)
    return (hp[1:-1, 2:] - hp[1:-1, :-2]) / 2.0, (hp[2:, 1:-1] - hp[:-2, 1:-1]) / 2.0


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


def union_of_balls(mask: np.ndarray, chunk: int = 256) -> np.ndarray:
    """The front normal of the union of the silhouette's maximal balls: [3, H, W] float32, unit,
    camera space as `balloon`'s, zero off the silhouette. Height h(p) = max over inside pixels
    c of √(max(e(c)² − |p − c|², 0)), e = max(d − 0.5, 0) the balloon's distance to outside;
    a ball lying inside a neighbour's (e(n) ≥ e(c) + |n − c|) is dropped first, which changes
    nothing and leaves about the medial axis. Where the balloon inflates every part of the
    silhouette with its one largest distance, this gives each lobe its own sphere: exact for a
    union of spheres whose centres lie in one plane facing the camera (`test_prior.py`). A
    measurement, not a network input (`experiments/compare_priors.py`)."""
    inside = np.asarray(mask) >= 0.5
    e = np.maximum(distance_to_outside(inside) - 0.5, 0.0)
    h_, w_ = e.shape
    keep = inside.copy()
    ep = np.pad(e, 1)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx or dy:
                keep &= ~(ep[1 + dy:1 + dy + h_, 1 + dx:1 + dx + w_] >= e + np.hypot(dx, dy) - 1e-9)
    cy, cx = np.nonzero(keep)
    r2 = e[cy, cx] ** 2
    yy, xx = np.mgrid[0:h_, 0:w_]
    h = np.zeros((h_, w_))
    for s in range(0, len(cy), chunk):
        d2 = (yy[..., None] - cy[s:s + chunk]) ** 2 + (xx[..., None] - cx[s:s + chunk]) ** 2
        h = np.maximum(h, np.sqrt(np.maximum(r2[s:s + chunk] - d2, 0.0)).max(axis=-1))
    hx, hy = _gradient(np.where(inside, h, 0.0))
    front = np.stack([-hx, hy, np.ones_like(hx)])
    front /= np.linalg.norm(front, axis=0, keepdims=True)
    return (front * inside[None]).astype(np.float32)


def prior_n1n2(mask: np.ndarray, n2_sign: float = N2_SIGN) -> np.ndarray:
    """[H, W] coverage → [6, H, W] float32: the balloon's N1 (front normal, towards the camera)
    and N2 (`n2_sign` × the back layer's outward normal; −1 gives the inward normal of the
    dataset's convention, docs/design.md "Normals"), zero off the silhouette. The back normal is taken where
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


# The source camera's distance to the orbit's vertical axis (src/camera.rs ORBIT_RADIUS): the
# pivot of a photo's orbit is 3 units along the ray through the object's centre (scene.rs).
AXIS_DISTANCE = 3.0
# Rows either side over which `revolution` fits the profile's slope.
SLOPE_ROWS = 3


def revolution(mask: np.ndarray, rays: np.ndarray, axis_distance: float = AXIS_DISTANCE) -> np.ndarray:
    """The surface-of-revolution prior of a coverage mask [H, W] seen along camera-space unit
    pixel-centre `rays` [H, W, 3] (x right, y up, z towards the camera; the camera level, so
    the world's vertical is camera y): [6, H, W] float32, the front layer's outward normal then
    the back layer's, unit, zero off the silhouette.

    Each row is read as a horizontal cross-section of a solid of revolution about a vertical
    axis: the row's outer edges (sub-pixel: the outermost pixels with coverage ≥ ½, reached
    into by as much as they are uncovered, and the runs of partly covered pixels beyond them by
    their coverage) are the two tangents from the eye to a circle; their bisector points at the
    axis, which is taken `axis_distance` away horizontally (the orbit's pivot), so the circle's
    radius is R = axis_distance · sin(half the angle between them). Each covered pixel's ray
    meets that circle at the front and the back (a ray that passes outside it, as a row with an
    asymmetric span gives, touches it at its nearest point); the normal there is the circle's
    outward radius tilted by the profile's slope dR/dy, fitted by least squares over the
    covered rows within SLOPE_ROWS (the surface ρ = R(y) has gradient (∂ρ/∂x, −R′, ∂ρ/∂z)).
    Upright glassware and tori seen from the side are exactly this, but where a horizontal
    face (a rim, a foot) shows; what is not (the random unions) gets a prior as wrong as its
    silhouette is asymmetric, which the network learns to weigh. Mirror-equivariant exactly
    (each edge reads its own side only). `src/layers/prior.rs::revolution` is the same in f32."""
    inside = np.asarray(mask) >= 0.5
    rays = np.asarray(rays, dtype=np.float64)
    h, w = inside.shape
    out = np.zeros((6, h, w), dtype=np.float64)
    rows = np.nonzero(inside.any(axis=1))[0]
    if len(rows) == 0:
        return out.astype(np.float32)
    az = np.arctan2(rays[..., 0], -rays[..., 2])  # horizontal azimuth of each ray [H, W]
    cover = np.clip(np.asarray(mask, dtype=np.float64), 0.0, 1.0)[rows]
    ins = inside[rows]
    first = ins.argmax(axis=1)
    last = w - 1 - ins[:, ::-1].argmax(axis=1)
    # Sub-pixel edges from the coverage (pixel i spans [i, i + 1)): the outermost pixels with
    # coverage ≥ ½ and the run of partly covered pixels just beyond each, whose coverage is
    # how far the edge reaches into them. Mirror-exact: each edge reads its own side only.
    def run_beyond(c, start):  # c [R, W] partial coverage, start [R]: summed run left of start
        idx = np.arange(w)[None, :]
        before = idx < start[:, None]
        gap = before & (c <= 0.0)
        # The last uncovered pixel before start bounds the run.
        stop = np.where(gap.any(axis=1), np.where(gap, idx, -1).max(axis=1), -1)
        return (c * (before & (idx > stop[:, None]))).sum(axis=1)
    part = np.where(ins, 0.0, cover)
    x_lo = first + (1.0 - cover[np.arange(len(rows)), first]) - run_beyond(part, first)
    x_hi = last + cover[np.arange(len(rows)), last] + run_beyond(part[:, ::-1], w - 1 - last)
    # The azimuth at a continuous position, linear between pixel centres (i + 0.5) and
    # extrapolated beyond the outermost ones.
    a_row = az[rows]
    slope_az = (a_row[:, -1] - a_row[:, 0]) / max(w - 1, 1)
    def az_at(x):
        f = np.clip(x - 0.5, 0.0, w - 1.0)
        i0 = np.minimum(np.floor(f).astype(int), max(w - 2, 0))
        i1 = np.minimum(i0 + 1, w - 1)
        t = f - i0
        v = a_row[np.arange(len(rows)), i0] * (1 - t) + a_row[np.arange(len(rows)), i1] * t
        return v + (x - 0.5 - f) * slope_az
    lo, hi = az_at(x_lo), az_at(x_hi)
    centre = 0.5 * (lo + hi)
    radius = axis_distance * np.sin(0.5 * (hi - lo))
    # Each row's height where its plane passes the axis: a camera row's rays share their rise
    # per unit of depth, b = y / −z, so the one at the axis's azimuth c rises D·b·cos c there.
    d = rays[rows, 0]
    height = axis_distance * d[:, 1] / np.maximum(-d[:, 2], 1e-9) * np.cos(centre)
    # dR/dy: the least-squares slope of R over the covered rows within SLOPE_ROWS (the
    # silhouette's steps of a pixel are noise at one row's distance).
    slope = np.zeros(len(rows))
    for n, j in enumerate(rows):
        near = (rows >= j - SLOPE_ROWS) & (rows <= j + SLOPE_ROWS)
        y, r = height[near], radius[near]
        var = ((y - y.mean()) ** 2).sum()
        if var > 0:
            slope[n] = ((y - y.mean()) * (r - r.mean())).sum() / var
    # In the horizontal plane, the eye at 0 and the axis D away along azimuth c, a ray of
    # azimuth φ passes the axis at D·|sin δ| (δ = φ − c), D·cos δ along it; it meets the
    # circle ρ = R at D·cos δ ∓ √(R² − D² sin² δ) (at its closest approach where it misses).
    delta = a_row - centre[:, None]
    miss = axis_distance * np.sin(delta)
    half = np.sqrt(np.maximum(radius[:, None] ** 2 - miss**2, 0.0))
    along = axis_distance * np.cos(delta)
    ax, az_axis = axis_distance * np.sin(centre)[:, None], -axis_distance * np.cos(centre)[:, None]
    for k, u in ((0, along - half), (3, along + half)):
        nx, nz = u * np.sin(a_row) - ax, -u * np.cos(a_row) - az_axis
        norm = np.maximum(np.hypot(nx, nz), 1e-12)
        n = np.stack([nx / norm, np.broadcast_to(-slope[:, None], nx.shape), nz / norm])
        n /= np.linalg.norm(n, axis=0, keepdims=True)
        out[k:k + 3, rows] = n * ins[None]
    return out.astype(np.float32)


def revolution_n1n2(mask: np.ndarray, rays: np.ndarray, n2_sign: float = N2_SIGN) -> np.ndarray:
    """[6, H, W]: `revolution`'s front normal (N1) and `n2_sign` × its back normal (N2, the
    balloon's convention in `prior_n1n2`)."""
    b = revolution(mask, rays)
    b[3:6] *= n2_sign
    return b
