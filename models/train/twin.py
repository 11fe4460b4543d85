"""PyTorch twin of the Rust rendering layer (`src/render/reference.rs`, docs/design.md "Optics").

The rendering layer written for training: normal maps (camera space, batch-first
`[B, 3, H, W]`) + camera rays + one level of an equirectangular environment map → linear RGB
with the exposure applied and the `M_err` (total internal reflection) mask, differentiable with
respect to the normals (and the environment texels). It mirrors `src/render/reference.rs` and
the lane kernel `src/render/lanes.rs` that rendered the golden frames: the same formulas, the
same float32 operations in the same order, the same robustness rules (zero/NaN/Inf normals →
background, coverage clamped with NaN → 0, wrong-side normals flipped, TIR shaded as `Drop` or
`ReflectInside`), and the same environment mapping (`src/envmap/mod.rs`: u = atan2(x, −z)/2π,
v = acos(y)/π, yaw = shift of u by ψ/360, bilinear with horizontal wrap and vertical clamp, 2×2
box mip levels). It follows Rust's `MathMode::Exact` path, the golden set's mode. `sqrt`,
`atan2` and `acos` are evaluated in float64 and rounded to float32: the correctly rounded
values, which Rust's `sqrtf` gives exactly and glibc's `atan2f`/`acosf` to within an ulp
(torch 2.5's float32 CPU kernels are 1 ulp off on 0.6 % (sqrt), 2 % (atan2) and 9 % (acos) of
random inputs). Measured against the golden frames: with glibc's `atan2f`/`acosf` substituted,
and u, v divided by 2π and π as the kernel did when the goldens were blessed (it now multiplies
by 1/2π and 1/π, as this twin does), every pixel is bit-identical; as written the twin is within
1e-5. `models/train/test_twin.py` checks it against every case of `tests/golden/cases.json`.

Gradients: wherever Rust's formulas have a derivative singularity a training batch can reach
(√ of cos²θt at the critical angle, acos at the poles, atan2 on the vertical axis, renormalising
a zero or NaN normal), the *value* is computed exactly as Rust does and the *gradient* is taken
through a guarded copy (zero where the derivative is infinite or undefined), so a backward pass
never produces NaN or Inf. The bilinear lookup is differentiable through its blend weights
(`fx`, `fy`): piecewise linear in (u, v), like the sampled function itself.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence, Union

import numpy as np
import torch

__all__ = [
    "DEFAULT_IOR",
    "DEFAULT_FOV_DEG",
    "MIN_MIP_WIDTH",
    "Shaded",
    "env_pyramid",
    "level_for_footprint",
    "pixel_footprint_rad",
    "camera_rays",
    "orbit_to_world",
    "env_lookup",
    "shade",
]

F32 = np.float32
# Constants as Rust evaluates them in f32 (`std::f32::consts`, folded in f32).
DEFAULT_IOR = float(F32(1.4723))  # src/render/mod.rs DEFAULT_IOR
DEFAULT_FOV_DEG = float(F32(63.4149))  # src/camera.rs DEFAULT_FOV_DEG
ORBIT_RADIUS = 3.0
MIN_MIP_WIDTH = 8  # src/envmap/mod.rs: coarsest level kept
_PI32 = F32(math.pi)
_TAU32 = F32(2.0 * math.pi)
_FRAC_1_PI32 = F32(1.0 / math.pi)
_HALF_FRAC_1_PI32 = float(F32(0.5) * _FRAC_1_PI32)  # `0.5 * FRAC_1_PI` in f32
_RADS_PER_DEG32 = F32(_PI32 / F32(180.0))  # f32::to_radians multiplies by PI/180 in f32
_F32_MAX = float(np.finfo(np.float32).max)
# Below this, |n|² counts as a zero normal (src/render/mod.rs robustness rules).
_MIN_LEN2 = 1e-12
# √k keeps its exact value everywhere but carries a gradient only for k above this:
# d√k/dk = 1/(2√k) is infinite at the critical angle and at grazing incidence.
_SQRT_GRAD_EPS = 1e-12
# atan2(x, −z) carries a gradient only off the vertical axis (x² + z² above this).
_ATAN2_GRAD_EPS = 1e-20

Scalar = Union[float, torch.Tensor]


class Shaded(NamedTuple):
    """What [`shade`] returns with `return_m_err=True`: `rgb` [B, 3, H, W] linear radiance with
    the exposure applied, and `m_err` [B, 1, H, W] bool, true on object pixels (coverage > 0)
    with total internal reflection at either interface — Rust's `Frame::err`."""

    rgb: torch.Tensor
    m_err: torch.Tensor


# ---------------------------------------------------------------- environment map


def env_pyramid(tex: torch.Tensor) -> list[torch.Tensor]:
    """Mip levels of an environment map exactly as `EnvMap::build` makes them.

    `tex`: [H, W, 3] (or a batch [B, H, W, 3] of same-sized maps) float32, already sanitised
    (Rust's level 0). Each next level halves both sides (rounding up) with a 2×2 box filter
    whose odd last column/row repeats the edge texel, accumulated as Rust does
    (`0.25·a + 0.25·b + 0.25·c + 0.25·d`, left to right); levels are made while the last one is
    wider than 8 texels. Differentiable with respect to `tex`.
    """
    levels = [tex]
    while levels[-1].shape[-2] > MIN_MIP_WIDTH:
        levels.append(_downsample(levels[-1]))
    return levels


def _downsample(t: torch.Tensor) -> torch.Tensor:
    h, w = t.shape[-3], t.shape[-2]
    nh, nw = max((h + 1) // 2, 1), max((w + 1) // 2, 1)
    dev = t.device
    ya = torch.arange(nh, device=dev) * 2
    yb = torch.clamp(ya + 1, max=h - 1)
    xa = torch.arange(nw, device=dev) * 2
    xb = torch.clamp(xa + 1, max=w - 1)

    def tap(ys, xs):
        return t.index_select(-3, ys).index_select(-2, xs)

    # Same order of accumulation as Rust: (xa,ya), (xb,ya), (xa,yb), (xb,yb), from 0.
    acc = 0.25 * tap(ya, xa)
    acc = acc + 0.25 * tap(ya, xb)
    acc = acc + 0.25 * tap(yb, xa)
    acc = acc + 0.25 * tap(yb, xb)
    return acc


def _level_widths(levels_or_width) -> list[int]:
    if isinstance(levels_or_width, (int, np.integer)):
        widths = [int(levels_or_width)]
        while widths[-1] > MIN_MIP_WIDTH:
            widths.append(max((widths[-1] + 1) // 2, 1))
        return widths
    return [int(l.shape[-2]) for l in levels_or_width]


def level_for_footprint(levels_or_width: Union[int, Sequence[torch.Tensor]], footprint_rad: float) -> int:
    """`EnvMap::level_for_footprint`: the coarsest level whose texel angle `2π / width` (in
    f32) is at most `footprint_rad`; 0 when even level 0's texels are larger.

    `levels_or_width`: the list [`env_pyramid`] returns, or level 0's width (the levels are then
    the widths Rust would build)."""
    fp = F32(float(footprint_rad))
    best = 0
    for i, w in enumerate(_level_widths(levels_or_width)):
        if F32(_TAU32 / F32(w)) <= fp:
            best = i
    return best


def _lookup(tex: torch.Tensor, x: torch.Tensor, y: torch.Tensor, z: torch.Tensor, yaw_u: Scalar) -> torch.Tensor:
    """Bilinear radiance from world directions (components `x, y, z`, shape [B, ...] or
    [...]) in `tex` ([Ht, Wt, 3] shared, or [B, Ht, Wt, 3] one per sample); returns
    [..., 3]. `dir_uv` + `EnvLevel::taps` + `EnvLevel::gather` of `src/render/lanes.rs`."""
    # (u, v), as lanes.rs `dir_uv::<false>`.
    length = _sqrt(x * x + y * y + z * z)
    length = torch.where(length > 1e-30, length, torch.full_like(length, 1e-30))
    yn = y / length
    yn = torch.where(yn > -1.0, yn, torch.full_like(yn, -1.0))
    yn = torch.where(yn < 1.0, yn, torch.full_like(yn, 1.0))
    u = _atan2(x, -z) * _HALF_FRAC_1_PI32
    u = torch.where(u < 0.0, u + 1.0, u)
    u = u + yaw_u
    v = _acos(yn) * float(_FRAC_1_PI32)

    # Taps, as `EnvLevel::taps`.
    ht, wt = tex.shape[-3], tex.shape[-2]
    u = torch.where(u.abs() < 1e6, u, torch.zeros_like(u))  # NaN fails the comparison too
    u = u - torch.floor(u)
    v = torch.where(v > 0.0, v, torch.zeros_like(v))
    v = torch.where(v < 1.0, v, torch.ones_like(v))
    px = u * float(wt) - 0.5
    py = v * float(ht) - 0.5
    xf, yf = torch.floor(px), torch.floor(py)
    fx, fy = px - xf, py - yf  # the only path gradients take through the lookup
    xi, yi = xf.detach().to(torch.int64), yf.detach().to(torch.int64)
    x0 = torch.where(xi < 0, xi + wt, xi)
    x0 = torch.where(x0 >= wt, x0 - wt, x0)
    x1 = torch.where(x0 + 1 >= wt, torch.zeros_like(x0), x0 + 1)
    y0 = torch.clamp(yi, min=0)
    y1 = torch.where(yi + 1 < ht, yi + 1, torch.full_like(yi, ht - 1))
    r0, r1 = y0 * wt, y1 * wt

    # Gather, as `EnvLevel::gather`: same blend order.
    if tex.dim() == 3:
        flat = tex.reshape(ht * wt, 3)

        def texel(idx):
            return flat[idx]
    else:
        b = tex.shape[0]
        flat = tex.reshape(b, ht * wt, 3)
        bidx = torch.arange(b, device=tex.device).view((b,) + (1,) * (x0.dim() - 1))

        def texel(idx):
            return flat[bidx, idx]

    a, bb = texel(r0 + x0), texel(r0 + x1)
    c, d = texel(r1 + x0), texel(r1 + x1)
    fx, fy = fx.unsqueeze(-1), fy.unsqueeze(-1)
    top = a + (bb - a) * fx
    bot = c + (d - c) * fx
    return top + (bot - top) * fy


def _yaw_u(yaw_deg: Scalar, batch_dims: int, device) -> Scalar:
    """`EnvMap::with_yaw`: ψ/360 in f32, `rem_euclid(1)`; a tensor [B] is shaped to broadcast
    over `batch_dims` trailing dimensions."""
    if isinstance(yaw_deg, torch.Tensor):
        q = yaw_deg.detach().to(device=device, dtype=torch.float32) / 360.0
        r = torch.fmod(q, 1.0)
        r = torch.where(r < 0.0, r + 1.0, r)
        return r.reshape((-1,) + (1,) * batch_dims)
    q = F32(float(yaw_deg)) / F32(360.0)
    r = np.fmod(q, F32(1.0))
    return float(r + F32(1.0) if r < 0 else r)


def env_lookup(level_tex: torch.Tensor, dirs_world: torch.Tensor, yaw_deg: Scalar = 0.0) -> torch.Tensor:
    """`EnvMap::lookup`: radiance [..., 3] arriving from world directions `dirs_world` [..., 3]
    (need not be unit length) in the level `level_tex` ([Ht, Wt, 3], or [B, Ht, Wt, 3] with
    `dirs_world` [B, ..., 3]), the map rotated by `yaw_deg` about +Y (a float, or a tensor [B]
    of per-sample yaws). Differentiable in the directions and the texels."""
    yaw_u = _yaw_u(yaw_deg, dirs_world.dim() - 2, dirs_world.device)
    return _lookup(level_tex, dirs_world[..., 0], dirs_world[..., 1], dirs_world[..., 2], yaw_u)


# ---------------------------------------------------------------- camera


def pixel_footprint_rad(width: int, fov_deg: float = DEFAULT_FOV_DEG, scale: float = 1.0) -> float:
    """`Camera::pixel_footprint_rad` (× the window's `scale`, as the dataset picks its level)."""
    return float(F32(F32(F32(2.0) * _tan_half(fov_deg)) / F32(int(width))) * F32(float(scale)))


def _tan_half(fov_deg: float) -> np.float32:
    half = F32(F32(float(fov_deg)) * _RADS_PER_DEG32) * F32(0.5)
    return F32(math.tan(float(half)))


def camera_rays(
    width: int,
    height: int,
    fov_deg: float = DEFAULT_FOV_DEG,
    x0: float = 0.0,
    y0: float = 0.0,
    scale: float = 1.0,
    out_width: int | None = None,
    out_height: int | None = None,
    device=None,
) -> torch.Tensor:
    """Unit camera-space directions [out_height, out_width, 3] through frame positions
    (x0 + (i+0.5)·scale, y0 + (j+0.5)·scale) of a `width`×`height` frame with horizontal field
    of view `fov_deg` — `Camera::ray_cam` for the whole frame (the defaults), `Window::ray`'s
    camera-space part (`Camera::ray_cam_at`) for a dataset crop. `out_width`/`out_height` are
    the window's size in window pixels (default: the frame's). Computed in f32 like Rust."""
    ow = int(width if out_width is None else out_width)
    oh = int(height if out_height is None else out_height)
    t = _tan_half(fov_deg)
    wf, hf = F32(int(width)), F32(int(height))
    fx = F32(float(x0)) + (np.arange(ow, dtype=F32) + F32(0.5)) * F32(float(scale))
    fy = F32(float(y0)) + (np.arange(oh, dtype=F32) + F32(0.5)) * F32(float(scale))
    a = (F32(2.0) * fx / wf - F32(1.0)) * t
    b = -(F32(2.0) * fy / hf - F32(1.0)) * t * hf / wf
    a, b = np.meshgrid(a, b)  # [oh, ow]
    # glam `normalize`: v · (1 / √(x² + y² + z²)), z = −1.
    inv = F32(1.0) / np.sqrt(a * a + b * b + F32(1.0))
    d = np.stack([a * inv, b * inv, -inv], axis=-1).astype(F32)
    return torch.from_numpy(d).to(device)


def orbit_to_world(theta_deg: float, device=None) -> torch.Tensor:
    """Camera-to-world rotation [3, 3] of `Camera::orbit(theta_deg)` (columns: the camera's
    x, y, z axes in world space; eye 3·(sin θ, 0, cos θ), looking at the origin, up +Y)."""

    def normalize(v):
        return v * (F32(1.0) / np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))

    def cross(p, q):
        return np.array(
            [p[1] * q[2] - q[1] * p[2], p[2] * q[0] - q[2] * p[0], p[0] * q[1] - q[0] * p[1]], dtype=F32
        )

    t = F32(F32(float(theta_deg)) * _RADS_PER_DEG32)
    eye = F32(ORBIT_RADIUS) * np.array([math.sin(float(t)), 0.0, math.cos(float(t))], dtype=F32)
    z = normalize(eye)
    x = normalize(cross(np.array([0.0, 1.0, 0.0], dtype=F32), z))
    y = cross(z, x)
    return torch.from_numpy(np.stack([x, y, z], axis=1).astype(F32)).to(device)


# ---------------------------------------------------------------- guarded math


def _sqrt(x: torch.Tensor) -> torch.Tensor:
    """IEEE √ in f32 (Rust's `sqrtf`). torch's own f32 CPU kernel is not correctly rounded
    (1 ulp off on ~0.5 % of inputs in the AVX-512 build); through f64 it is, since an f64
    square root rounded to f32 is the correctly rounded f32 one."""
    return torch.sqrt(x.double()).to(x.dtype)


def _sqrt0(k: torch.Tensor) -> torch.Tensor:
    """√max(k, 0) exactly; gradient only where k > eps (infinite at 0)."""
    pos = k > _SQRT_GRAD_EPS
    s = _sqrt(torch.where(pos, k, torch.ones_like(k)))
    return torch.where(pos, s, _sqrt(torch.clamp(k.detach(), min=0.0)))


def _acos(x: torch.Tensor) -> torch.Tensor:
    """acos of x ∈ [−1, 1] in f64 rounded to f32 (libm `acosf`); gradient off the poles
    |x| = 1, where it is infinite (inside, |x| ≤ 1 − 2⁻²⁴ bounds it by ~3000)."""
    inner = x.abs() < 1.0
    xs = torch.where(inner, x, torch.zeros_like(x))
    exact = torch.acos(x.detach().double()).to(x.dtype)
    # `g − g` is exactly 0 and carries the guarded gradient; the value is the f64 one.
    g = torch.acos(xs)
    return torch.where(inner, exact + (g - g.detach()), exact)


def _atan2(y: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """atan2(y, x) in f64 rounded to f32 (libm `atan2f`, signed zeros included); gradient off
    the origin, where it is undefined."""
    off = (x * x + y * y) > _ATAN2_GRAD_EPS
    ys = torch.where(off, y, torch.zeros_like(y))
    xs = torch.where(off, x, torch.ones_like(x))
    exact = torch.atan2(y.detach().double(), x.detach().double()).to(y.dtype)
    g = torch.atan2(ys, xs)
    return torch.where(off, exact + (g - g.detach()), exact)


# ---------------------------------------------------------------- shading


def _fresnel(ci: torch.Tensor, ct: torch.Tensor, eta: Scalar) -> torch.Tensor:
    """`optics::fresnel_from_cosines`: exact unpolarised reflectance, the grazing limit −1 for
    each ratio whose denominator is 0, capped at 1."""
    ds = eta * ci + ct
    dp = ci + eta * ct
    ds_ok, dp_ok = ds > 0.0, dp > 0.0
    rs = (eta * ci - ct) / torch.where(ds_ok, ds, torch.ones_like(ds))
    rp = (ci - eta * ct) / torch.where(dp_ok, dp, torch.ones_like(dp))
    rs = torch.where(ds_ok, rs, torch.full_like(rs, -1.0))
    rp = torch.where(dp_ok, rp, torch.full_like(rp, -1.0))
    f = 0.5 * (rs * rs + rp * rp)
    return torch.where(f < 1.0, f, torch.ones_like(f))


def _per_sample(v: Scalar, device) -> torch.Tensor:
    """A per-frame parameter as an f32 tensor: 0-dim for a float, [B, 1, 1] for a tensor [B].
    A tensor, not a Python float, so that derived constants (1/ior, η², 1 − η²) are rounded to
    f32 at each step as Rust rounds them."""
    t = torch.as_tensor(v, dtype=torch.float32, device=device)
    return t.reshape(-1, 1, 1) if t.dim() > 0 else t


def _to_world(m: torch.Tensor, x, y, z):
    """`Mat3 * Vec3` in glam's order: x_axis·x + y_axis·y + z_axis·z, componentwise.
    `m` is [3, 3] or [B, 1, 1, 3, 3] (broadcast over the pixels)."""
    return tuple(m[..., r, 0] * x + m[..., r, 1] * y + m[..., r, 2] * z for r in range(3))


def shade(
    n1: torch.Tensor,
    n2: torch.Tensor,
    mask: torch.Tensor,
    dirs_cam: torch.Tensor,
    to_world: torch.Tensor,
    level_tex: torch.Tensor,
    yaw_deg: Scalar = 0.0,
    ior: Scalar = DEFAULT_IOR,
    exposure: Scalar = 1.0,
    tir: str = "reflect-inside",
    return_m_err: bool = False,
) -> Union[torch.Tensor, Shaded]:
    """The rendering layer, `reference::shade_pixel` for a batch of frames.

    - `n1`, `n2`: [B, 3, H, W] camera-space normals (`tN1`, `tN2`; need not be unit length;
      zero/NaN/Inf ones make the pixel background); `mask`: [B, 1, H, W] coverage.
    - `dirs_cam`: [H, W, 3] or [B, H, W, 3] unit camera-space rays ([`camera_rays`]).
    - `to_world`: [3, 3] or [B, 3, 3] camera-to-world ([`orbit_to_world`]).
    - `level_tex`: the environment level to read, [Ht, Wt, 3] shared or [B, Ht, Wt, 3] one per
      sample; `yaw_deg`, `ior`, `exposure`: floats or tensors [B].
    - `tir`: "reflect-inside" (Rust's default) or "drop" (the paper's choice);
      `reflect_inside`/`ReflectInside`/`Drop` spellings are accepted too.

    Returns `rgb` [B, 3, H, W] = exposure · (m·I0 + (1 − m)·E(d)) with
    `I0 = F1·E(r) + (1 − F1)(1 − F2)·E(t2)`, finite and ≥ 0; with `return_m_err`, [`Shaded`]
    `(rgb, m_err)`, `m_err` [B, 1, H, W] bool.
    """
    mode = tir.replace("_", "-").lower()
    if mode in ("reflect-inside", "reflectinside"):
        reflect_inside = True
    elif mode == "drop":
        reflect_inside = False
    else:
        raise ValueError(f"tir: expected 'reflect-inside' or 'drop', got {tir!r}")
    if n1.dim() != 4 or n1.shape[1] != 3 or n2.shape != n1.shape:
        raise ValueError(f"n1, n2: expected [B, 3, H, W] each, got {tuple(n1.shape)} and {tuple(n2.shape)}")
    bsz, _, h, w = n1.shape
    if mask.shape != (bsz, 1, h, w):
        raise ValueError(f"mask: expected {(bsz, 1, h, w)}, got {tuple(mask.shape)}")
    if dirs_cam.shape[-3:-1] != (h, w):
        raise ValueError(
            f"dirs_cam: {tuple(dirs_cam.shape)} does not match {h}×{w} normal maps "
            "(for a crop, pass camera_rays(..., out_width=crop, out_height=crop))"
        )
    dev = n1.device

    ior_ = _per_sample(ior, dev)
    eta = 1.0 / ior_  # first interface, as Rust's `1.0 / prm.ior` in f32
    exposure_ = _per_sample(exposure, dev)
    yaw_u = _yaw_u(yaw_deg, 2, dev)

    # Camera rays, broadcast to [B or 1, H, W] per component.
    d = dirs_cam if dirs_cam.dim() == 4 else dirs_cam.unsqueeze(0)
    d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
    m = to_world if to_world.dim() == 2 else to_world.reshape(-1, 1, 1, 3, 3)

    # Coverage in [0, 1], NaN → 0 (compare-and-select, as the kernel).
    cov = mask[:, 0]
    cov = torch.where(cov > 0.0, cov, torch.zeros_like(cov))
    cov = torch.where(cov < 1.0, cov, torch.ones_like(cov))

    # Validity on the raw normals (no gradient needed: it is a mask); invalid pixels get the
    # placeholder normal +Z *before* any arithmetic, so no NaN reaches a backward pass.
    (ax, ay, az), (bx, by, bz) = n1.unbind(1), n2.unbind(1)
    with torch.no_grad():
        l1 = ax * ax + ay * ay + az * az
        l2 = bx * bx + by * by + bz * bz
        ok = (l1 > _MIN_LEN2) & (l1 <= _F32_MAX) & (l2 > _MIN_LEN2) & (l2 <= _F32_MAX)
    cov = torch.where(ok, cov, torch.zeros_like(cov))
    zero, one = torch.zeros_like(ax), torch.ones_like(ax)
    ax, ay, az = torch.where(ok, ax, zero), torch.where(ok, ay, zero), torch.where(ok, az, one)
    bx, by, bz = torch.where(ok, bx, zero), torch.where(ok, by, zero), torch.where(ok, bz, one)
    i1 = 1.0 / _sqrt(ax * ax + ay * ay + az * az)
    i2 = 1.0 / _sqrt(bx * bx + by * by + bz * bz)
    ax, ay, az = ax * i1, ay * i1, az * i1
    bx, by, bz = bx * i2, by * i2, bz * i2

    # First interface: N1 faces the camera; η = 1/ior.
    c1 = -(d0 * ax + d1 * ay + d2 * az)
    s1 = torch.where(c1 < 0.0, -one, one)
    ax, ay, az = ax * s1, ay * s1, az * s1
    c1 = c1 * s1
    tc1 = 2.0 * c1
    r0, r1, r2 = d0 + tc1 * ax, d1 + tc1 * ay, d2 + tc1 * az
    e2 = eta * eta
    k1 = (1.0 - e2) + e2 * (c1 * c1)  # optics::cos2_transmitted
    tir1 = k1 < 0.0
    ct1 = _sqrt0(k1)
    g1 = eta * c1 - ct1
    t0, t1, t2 = eta * d0 + g1 * ax, eta * d1 + g1 * ay, eta * d2 + g1 * az
    f1 = torch.where(tir1, one, _fresnel(c1, ct1, eta))
    wr = f1

    # Second interface: N2 faces against the ray inside; η = ior.
    c2 = -(t0 * bx + t1 * by + t2 * bz)
    s2 = torch.where(c2 < 0.0, -one, one)
    bx, by, bz = bx * s2, by * s2, bz * s2
    c2 = c2 * s2
    i2sq = ior_ * ior_
    k2 = (1.0 - i2sq) + i2sq * (c2 * c2)
    tir2 = k2 < 0.0
    ct2 = _sqrt0(k2)
    g2 = ior_ * c2 - ct2
    f2 = torch.where(tir2, one, _fresnel(c2, ct2, ior_))
    if reflect_inside:
        # Follow the internally reflected ray out as if it left there, F2 = 0.
        tc2 = 2.0 * c2
        ex = torch.where(tir2, t0 + tc2 * bx, ior_ * t0 + g2 * bx)
        ey = torch.where(tir2, t1 + tc2 * by, ior_ * t1 + g2 * by)
        ez = torch.where(tir2, t2 + tc2 * bz, ior_ * t2 + g2 * bz)
        f2 = torch.where(tir2, zero, f2)
    else:
        ex, ey, ez = ior_ * t0 + g2 * bx, ior_ * t1 + g2 * by, ior_ * t2 + g2 * bz
    wt = (1.0 - wr) * (1.0 - f2)
    m_err = (cov > 0.0) & (tir1 | tir2)

    # Environment lookups: reflection, exit ray, background (the camera ray itself).
    sr = _lookup(level_tex, *_to_world(m, r0, r1, r2), yaw_u)
    st = _lookup(level_tex, *_to_world(m, ex, ey, ez), yaw_u)
    sb = _lookup(level_tex, *_to_world(m, d0, d1, d2), yaw_u)

    # Blend as the kernel: terms of weight 0 are not added; m·I0 + (1 − m)·E(d).
    wr_, wt_, c_ = wr.unsqueeze(-1), wt.unsqueeze(-1), cov.unsqueeze(-1)
    px = torch.where(wr_ > 0.0, wr_ * sr, torch.zeros_like(sr))
    px = torch.where(wt_ > 0.0, px + wt_ * st, px)
    px = px * c_
    px = torch.where(c_ < 1.0, px + (1.0 - c_) * sb, px)
    out = px * (exposure_.unsqueeze(-1) if exposure_.dim() > 0 else exposure_)
    # Finite output: NaN → 0, +Inf → f32::MAX, negatives → 0 (fastmath::clamp_nan_low).
    out = torch.clamp(torch.nan_to_num(out, nan=0.0, posinf=_F32_MAX, neginf=0.0), min=0.0)
    rgb = out.permute(0, 3, 1, 2)
    return Shaded(rgb, m_err.unsqueeze(1)) if return_m_err else rgb
