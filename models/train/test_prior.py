"""Checks the balloon prior (`models/train/prior.py`, the Python mirror of `src/layers/prior.rs`)
and S1's prior variant (`nets.S1(prior=True)`).

Run from the repository root: `.venv-train/bin/python models/train/test_prior.py` (exits
non-zero on failure); pytest collects the same `test_*` functions.

- the distances and the disc's balloon pass the same checks as `prior.rs`'s own unit tests;
- `traced_n2` on a disc gives the sphere's refracted exit normal;
- `union_of_balls` on two overlapping discs gives the two spheres' front normals (1.1° mean
  away from the contour and the seam, where the balloon is 5.9° off);
- the prior is mirror-equivariant (the mirrored mask's prior is the mirrored prior, x negated),
  which the training sampler's left–right flips rely on;
- an untrained `S1(prior=True)` outputs the prior on the silhouette (its head starts at zero, so
  the correction is exactly 0 and the output is the prior renormalised, equal to 1e-6), in
  training and evaluation mode, and one optimiser step moves it;
- the old S1 (`models/checkpoints/s1.pt`) still loads, strictly, into `nets.S1()`.
"""

import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import data  # noqa: E402
import nets  # noqa: E402
import prior  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def disc(n=64, r=20.0):
    yy, xx = np.mgrid[0:n, 0:n]
    return (np.hypot(xx - 31.5, yy - 31.5) < r).astype(np.float32)


def test_distances_are_euclidean():
    w, h = 9, 7
    p = np.arange(w * h)
    inside = ((p % w >= 1) & (p % w <= 7) & (p // w >= 1) & (p // w <= 5)).reshape(h, w)
    d = prior.distance_to_outside(inside)
    assert d[3, 4] == 3.0, "the centre of a 7×5 block is 3 from its edge"
    assert d[1, 1] == 1.0
    assert d[0, 0] == 0.0
    # The image's border is a boundary: a full image's corner pixel is 1 from outside.
    assert prior.distance_to_outside(np.ones((5, 5), bool))[0, 0] == 1.0


def test_a_discs_balloon_tilts_to_its_contour():
    b = prior.balloon(disc())
    centre = b[0:3, 32, 32]
    assert centre[2] > 0.99, centre
    rim = b[0:3, 32, 51]
    assert rim[0] > 0.6 and rim[2] < 0.8, f"near the right contour the normal points right: {rim}"
    # Image y down, camera y up: near the top contour the front normal points up.
    top = b[0:3, 13, 32]
    assert top[1] > 0.6, top
    # Back layer: the front mirrored in depth (outward, away from the camera).
    assert np.allclose(b[3:5], b[0:2]) and np.allclose(b[5], -b[2])
    n = np.linalg.norm(b[0:3], axis=0)
    m = disc() >= 0.5
    assert np.allclose(n[m], 1.0, atol=1e-6) and np.all(b[:, ~m] == 0)


def test_n2_is_the_inward_back_normal():
    b, n = prior.balloon(disc()), prior.prior_n1n2(disc())
    assert prior.N2_SIGN == -1.0
    assert np.array_equal(n[0:3], b[0:3]) and np.array_equal(n[3:6], -b[3:6])
    assert n[5, 32, 32] > 0.99, "inward at the back: towards the camera"


def test_traced_n2_of_a_discs_balloon_is_the_spheres():
    """The balloon of a disc is (nearly) a sphere: the traced N2 is the sphere's refracted exit
    normal within a few degrees inside 0.9 of the radius; the straight back normal is not."""
    n, r, ior = 128, 50.0, 1.4723
    yy, xx = np.mgrid[0:n, 0:n]
    x, y = xx - 63.5, yy - 63.5
    m = (np.hypot(x, y) < r).astype(np.float32)
    z = np.sqrt(np.maximum(r * r - x * x - y * y, 0.0))
    n1 = np.stack([x, y, z]) / r  # image coordinates (y down)
    eta, ci = 1.0 / ior, n1[2]
    t = np.array([0.0, 0.0, -eta])[:, None, None] + (eta * ci - np.sqrt(1 - eta * eta * (1 - ci * ci))) * n1
    p = np.stack([x, y, z])
    q = p - 2 * (p * t).sum(0) / (t * t).sum(0) * t
    true = np.stack([-q[0], q[1], -q[2]]) / r  # inward, camera space (y up)
    sel = np.hypot(x, y) < 0.9 * r
    err = lambda a: np.degrees(np.arccos(np.clip((a * true).sum(0), -1, 1)))[sel].mean()  # noqa: E731
    assert err(prior.traced_n2(m, ior)) < 3.0
    assert err(prior.prior_n1n2(m)[3:6]) > 20.0


def test_union_of_balls_fits_two_spheres():
    """Two overlapping discs of radii 22 and 12: the union of balls' front normals are the two
    spheres' (the nearer surface where they overlap, both centred in one plane) to a few
    degrees away from the contour and the seam, where the balloon, which inflates the small
    lobe with the large one's radius, is far off."""
    n, centres = 96, [(40.0, 48.0, 22.0), (70.0, 48.0, 12.0)]
    yy, xx = np.mgrid[0:n, 0:n] + 0.5
    height = np.full((n, n), -np.inf)
    normal = np.zeros((3, n, n))
    for cx, cy, r in centres:
        z = np.sqrt(np.maximum(r * r - (xx - cx) ** 2 - (yy - cy) ** 2, 0.0))
        inside = (xx - cx) ** 2 + (yy - cy) ** 2 < r * r
        nearer = inside & (z > height)
        height = np.where(nearer, z, height)
        for k, v in enumerate([(xx - cx) / r, -(yy - cy) / r, z / r]):
            normal[k] = np.where(nearer, v, normal[k])
    mask = np.isfinite(height).astype(np.float32)
    d = prior.distance_to_outside(mask >= 0.5)
    seam = np.abs(np.hypot(xx - 40.0, yy - 48.0) - 22.0) < 4.0
    core = (d > 4.0) & ~seam
    err = lambda f: np.degrees(np.arccos(np.clip((f * normal).sum(0), -1.0, 1.0)))[core]
    uob, bal = err(prior.union_of_balls(mask)), err(prior.balloon(mask)[0:3])
    assert uob.mean() < 2.0 and uob.max() < 10.0, (uob.mean(), uob.max())
    assert bal.mean() > 3.0 * uob.mean(), (bal.mean(), uob.mean())


def test_mirror_equivariant():
    rng = np.random.default_rng(3)
    m = (rng.random((128, 128)) < 0.5).astype(np.float32)
    m[30:100, 20:90] = 1.0
    a = torch.from_numpy(prior.prior_n1n2(np.ascontiguousarray(m[:, ::-1])))
    b = data.mirror_normals(torch.from_numpy(prior.prior_n1n2(m)))
    assert torch.allclose(a, b, atol=1e-6)


def test_untrained_prior_s1_outputs_the_prior():
    torch.manual_seed(0)
    net = nets.S1(texture=False, prior=True)
    assert net.encoder.levels[0][0][0].in_channels == 3 + 1 + 6
    m = torch.from_numpy(disc(128, 50.0))[None, None]
    p = prior.prior_batch(m)
    img = torch.rand(1, 3, 128, 128)
    on = (m >= 0.5).expand(1, 6, 128, 128)
    for mode in (net.train, net.eval):
        mode()
        # The correction is exactly zero; the output is the prior renormalised (f32 rounding).
        seen = []
        h = net.decoder.head.register_forward_hook(lambda mod, i, o: seen.append(o))
        out = net(img, m, p)
        h.remove()
        assert torch.count_nonzero(seen[0]) == 0
        assert torch.allclose(out[on], p[on], rtol=0, atol=1e-6), float((out - p)[on].abs().max())
    net.train()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    loss = ((net(img, m, p) - torch.roll(p, 3, dims=-1)) ** 2).mean()
    loss.backward()
    opt.step()
    assert not torch.equal(net(img, m, p)[on], p[on]), "one step moves the output off the prior"


def test_old_s1_checkpoint_loads():
    path = os.path.join(REPO, "models", "checkpoints", "s1.pt")
    net = nets.S1()
    net.load_state_dict({k.removeprefix("s1."): v for k, v in nets.load_state(path).items()}, strict=True)


def frustum(w=96, h=72):
    """`prior.rs`'s `an_upright_frustum_is_read_as_one`: a vertical frustum (R(y) = 0.4 − 0.2 y,
    |y| ≤ ½) about the orbit's axis seen by the source camera, its coverage from 8×8 samples a
    pixel; returns (mask, rays, the front surface's true normal per pixel or NaN, its hit y)."""
    import twin  # noqa: PLC0415

    def hits(d):  # d [..., 3] unit camera-space rays from the eye at (0, 0, 3) world
        o = np.array([0.0, 0.0, 3.0])
        t = np.full(d.shape[:-1], np.nan)
        inside = np.zeros(d.shape[:-1], dtype=bool)
        for tt in np.arange(2.0, 4.0, 1e-3):
            p = o + tt * d
            now = (np.abs(p[..., 1]) <= 0.5) & (np.hypot(p[..., 0], p[..., 2]) <= 0.4 - 0.2 * p[..., 1])
            t[now & ~inside & np.isnan(t)] = tt
            inside |= now
        return o + t[..., None] * d

    sub = twin.camera_rays(w, h, scale=1.0 / 8.0, out_width=8 * w, out_height=8 * h).numpy().astype(np.float64)
    q = hits(sub)
    mask = (~np.isnan(q[..., 0])).reshape(h, 8, w, 8).mean(axis=(1, 3))
    rays = twin.camera_rays(w, h).numpy()
    qc = hits(rays.astype(np.float64))
    rho = np.hypot(qc[..., 0], qc[..., 2])
    truth = np.stack([qc[..., 0] / rho, np.full(rho.shape, 0.2), qc[..., 2] / rho], axis=-1)
    truth /= np.linalg.norm(truth, axis=-1, keepdims=True)
    return mask, rays, truth, qc[..., 1]


def test_an_upright_frustum_is_read_as_one():
    mask, rays, truth, y = frustum()
    r = prior.revolution(mask, rays)
    full = mask >= 1.0
    inner = full & np.roll(full, 1, 0) & np.roll(full, -1, 0) & np.roll(full, 1, 1) & np.roll(full, -1, 1) & (np.abs(y) <= 0.3)
    err = np.degrees(np.arccos(np.clip((np.moveaxis(r[0:3], 0, -1) * truth).sum(-1), -1, 1)))[inner]
    assert inner.sum() > 250, inner.sum()
    assert err.max() < 2.0, err.max()
    assert ((np.abs(r[0:3]).sum(0) > 0) == (mask >= 0.5)).all(), "normals on the silhouette only"
    assert (r[2][inner] > 0).all() and (r[5][inner] < 0).all(), "front faces the camera, back away"
    n = prior.revolution_n1n2(mask, rays)
    assert np.array_equal(n[3:6], -r[3:6])


def test_revolution_is_mirror_equivariant():
    mask, rays, _, _ = frustum()
    mask = mask.copy()
    mask[40:44, 50:60] = 1.0  # an asymmetric bump: the equivariance must not rest on symmetry
    r = prior.revolution(mask, rays)
    mr = rays[:, ::-1].copy()
    mr[..., 0] *= -1
    f = prior.revolution(mask[:, ::-1], mr)[:, :, ::-1].copy()
    f[0] *= -1
    f[3] *= -1
    assert np.abs(f - r).max() < 1e-4, np.abs(f - r).max()


if __name__ == "__main__":
    failed = 0
    for name, fn in sorted(globals().items()):
        if name.startswith("test_") and callable(fn):
            try:
                fn()
                print(f"ok   {name}")
            except Exception as e:  # noqa: BLE001
                failed += 1
                print(f"FAIL {name}: {e!r}")
    sys.exit(1 if failed else 0)
