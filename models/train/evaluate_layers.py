"""Evaluates an S1 that predicts the layers (`layers.S1Layers`, `train.py --stage s1l`) on the
test split (unseen shapes, unseen maps), by the figures of issue 14's bars: per family, the
first layer's normal error (degrees, over covered pixels the true first layer exists at), the
mean depth error over the layers that exist (scene units), and the share of covered pixels
whose layer count is right; beside it the balloon prior's (the network's input and, untrained,
its normals): its front normal against the first layer, and its count (two layers inside the
silhouette). Every 3° view of every test object is a photo (`layers.json`'s views); figures are
means over the objects of a family.

N2 (the paper's: the inward normal where the *refracted* ray leaves) is approximated here by
the straight ray's: minus the second layer's normal. "N2, straight, true layers" measures that
approximation on the true layers against the dataset's N2, so the predicted layers' N2 can be
read beside its floor (tracing the refracted ray through the layers, `src/layers/`, removes it).

Depth–normal agreement (item 1: "normals and depths must agree"): the first layer's normal
against the normal of the surface its depths describe (the points depth × pixel-centre ray,
`layers.crop_rays` through the crop window; `layers.depth_normals`, pixels whose four
neighbours have the layer too), for the prediction and, as the floor the pixel grid allows,
for the true layers.

A third table splits the first layer's pixels by where in the image they are: the *rim*
(within `RIM` pixels of the silhouette, where the contour fixes the normal), the *creases* (a
pixel band around places where the true first-layer normal turns by more than `CREASE_DEG`
between 4-neighbours: a union's seams, a box's edges, a wall's lip; a smooth prediction cannot
follow them) and the *smooth* rest, with each region's share of the pixels and the network's
and the balloon's error there: whether what is left is the shape's discontinuities or its
smooth interior.

A second table splits the normal and depth errors by layer (the k-th interface along the ray,
over covered pixels where the true ray crosses at least k; the predicted k-th layer whether the
network says it exists or not), means over the objects that have such pixels: where along the
ray the error is.

`--mirror` averages each prediction with the network's on the mirrored photo, mirrored back
(existence logits and depths averaged, normals' x negated and the two normals' mean made unit):
a test-time ensemble of the mirroring the training already augments with.

With the prior mix (`train.py --prior-mix`) a last table gives, per family, the first layer's
mean mix weight g over the pixels the first layer exists at (0: the balloon, 1: the surface of
revolution; the unmirrored run's): what the network chose.

`--no-physics`: a network with the physics channels (`train.py --physics`) evaluated without
them, as when the photo's environment is unknown; by default they are given (the prior rendered
in each test object's own environment, `layers.physics_inputs`).

    .venv-train/bin/python models/train/evaluate_layers.py --ckpt models/checkpoints/s1lw.pt [--limit N] [--mirror] [--no-physics] [--split train] [--half-res]
"""

import argparse
import os
import sys
from collections import defaultdict

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import data  # noqa: E402
import layers  # noqa: E402
import prior as prior_  # noqa: E402

# Layers reported one by one in the second table.
LAYER_ROWS = 4
# The third table's regions: the rim's width (pixels from the silhouette) and the turn of the
# true normal between 4-neighbours that makes a crease (degrees; 10° between pixels of a
# 128-pixel crop is a radius of curvature under ~6 pixels, no smooth glass wall's).
RIM = 3
CREASE_DEG = 10.0
REGIONS = ("rim", "crease", "smooth")

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def depth_normal_angle(depth, normals, present, dirs):
    """Mean angle (°) between the first layer's `normals` [B,3,H,W] and the normals of the
    surface its `depth` [B,H,W] describes along `dirs` [H,W,3] (`layers.depth_normals`), over
    pixels where `present` [B,H,W] holds at the pixel and its four neighbours."""
    g = layers.depth_normals(depth.unsqueeze(1), dirs.expand(depth.shape[0], -1, -1, -1))[:, 0]
    inner = layers.interior(present.float().unsqueeze(1))[:, 0] > 0
    ang = torch.rad2deg(torch.acos((g * normals).sum(dim=1).clamp(-1.0, 1.0)))
    return float(ang[inner].mean()) if inner.any() else float("nan")


def regions(first, cover, true_n):
    """The first layer's pixels [B,H,W] split into `REGIONS`: the rim (within `RIM` pixels of
    the silhouette `cover`), the creases (a 3×3 band around 4-neighbour pairs whose true
    normals `true_n` [B,3,H,W] differ by more than `CREASE_DEG`, both on the first layer), the
    smooth rest."""
    c = cover.float().unsqueeze(1)
    inner = -F.max_pool2d(-c, 2 * RIM + 1, stride=1, padding=RIM)[:, 0] > 0.5
    cos_max = np.cos(np.deg2rad(CREASE_DEG))
    f = first.float()
    turn = torch.zeros_like(f)
    dx = ((true_n[..., :, 1:] * true_n[..., :, :-1]).sum(dim=1) < cos_max).float() * f[..., :, 1:] * f[..., :, :-1]
    dy = ((true_n[..., 1:, :] * true_n[..., :-1, :]).sum(dim=1) < cos_max).float() * f[..., 1:, :] * f[..., :-1, :]
    turn[..., :, 1:] += dx
    turn[..., :, :-1] += dx
    turn[..., 1:, :] += dy
    turn[..., :-1, :] += dy
    band = F.max_pool2d(turn.unsqueeze(1), 3, stride=1, padding=1)[:, 0] > 0
    rim = first & ~inner
    crease = first & inner & band
    return {"rim": rim, "crease": crease, "smooth": first & inner & ~band}


def predict(net, img, mask, use_prior, mirror, phys=None, rays=None, half=False):
    """The network's layers of `img`/`mask` (and the physics inputs `phys`, None if not given;
    the crop's camera rays [S,S,3] `rays`, which a network with the revolution prior needs)
    and the prior it was fed (the balloon's N1/N2 first); with `mirror`, averaged with its
    layers of the mirrored photo, mirrored back. With `half`, the network is given every plane
    at the even pixels, the prior made at full size first (as `layers.halve` gives it in
    training), and what is returned is at half size; not with `mirror`."""
    revolution = getattr(net, "revolution", False)

    def prior_of(m, d):
        p_ = layers.prior_input(m, d.expand(m.shape[0], -1, -1, -1), revolution) if revolution else prior_.prior_batch(m)
        return layers.even_pixels(p_) if half else p_

    p = prior_of(mask, rays)
    if half:
        img, mask, phys = layers.even_pixels(img), layers.even_pixels(mask), layers.even_pixels(phys)
    pred = net(img, mask, p if use_prior else None, phys)
    if not mirror:
        return pred, p
    fi, fm = torch.flip(img, dims=[-1]), torch.flip(mask, dims=[-1])
    fp = torch.flip(phys, dims=[-1]) if phys is not None else None
    fd = None
    if rays is not None:
        fd = torch.flip(rays, dims=[1]).clone()
        fd[..., 0] *= -1
    q = net(fi, fm, prior_of(fm, fd) if use_prior else None, fp)
    exist = 0.5 * (pred[0] + torch.flip(q[0], dims=[-1]))
    depth = 0.5 * (pred[1] + torch.flip(q[1], dims=[-1]))
    nq = torch.flip(q[2], dims=[-1]).clone()
    nq[:, :, 0] = -nq[:, :, 0]
    return (exist, depth, layers.unit3(pred[2] + nq)), p


@torch.no_grad()
def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.path.join(REPO, "assets", "dataset"))
    ap.add_argument("--ckpt", default=os.path.join(REPO, "models", "checkpoints", "s1l.pt"))
    ap.add_argument("--limit", type=int, default=0, help="first N objects only")
    ap.add_argument("--split", choices=["test", "train"], default="test",
                    help="the split to measure (train: how far the network fits what it saw, beside the test figure)")
    ap.add_argument("--mirror", action="store_true", help="average with the prediction on the mirrored photo")
    ap.add_argument("--half-res", action="store_true",
                    help="every plane at the even pixels (64×64 crops; the network trained with train.py --half-res sees these)")
    ap.add_argument("--no-physics", action="store_true",
                    help="a network with the physics channels (train.py --physics) without them: the photo's environment unknown")
    a = ap.parse_args()
    if a.half_res and a.mirror:
        ap.error("--half-res with --mirror: not measured (the mirrored run is made at full size)")
    net, ck = layers.from_checkpoint(a.ckpt)
    use_prior, physics = net.prior, net.physics
    ds = data.Dataset(a.data, a.split)
    n = len(ds) if a.limit <= 0 else min(a.limit, len(ds))
    sums = defaultdict(lambda: np.zeros(10))
    levels_cache = {}
    # Per layer k < LAYER_ROWS: [objects, normal error sum, depth error sum].
    per_layer = defaultdict(lambda: np.zeros((LAYER_ROWS, 3)))
    # The prior mix's first-layer gate: the head's output of the first forward run per batch.
    heads, mix_sums = [], defaultdict(lambda: np.zeros(2))
    # Per region: [objects, pixel share sum, network error sum, balloon error sum].
    per_region = defaultdict(lambda: np.zeros((len(REGIONS), 4)))
    if getattr(net, "prior_mix", False):
        net.decoder.head.register_forward_hook(lambda _m, _i, out: heads.append(out))
    for i in range(n):
        fam = ds.objects[i]["family"]
        lay, crops, img, mask = layers.layer_views(ds, i)
        phys = None
        if physics and not a.no_physics:
            phys = torch.stack([layers.physics_inputs(ds, i, int(v), mask[k], 1.0, levels_cache) for k, v in enumerate(ds.layer_view_index)])
        heads.clear()
        pred, p = predict(net, img, mask, use_prior, a.mirror, phys, layers.crop_rays(ds, i), a.half_res)
        if a.half_res:
            lay, crops, img, mask = (layers.even_pixels(t) for t in (lay, crops, img, mask))
        e1, ez, right = layers.metrics(pred, lay, mask)
        # The balloon: its front normal for the first layer, two layers inside the silhouette.
        count, _, nrm, _ = layers.targets(lay)
        cover = mask[:, 0] > 0.5
        first = cover & (count > 0)
        prior_err = layers.angle_deg(p[:, 0:3], nrm[:, 0])
        b1 = float(prior_err[first].mean())
        bright = 100.0 * float((count[cover] == 2).float().mean())
        net_err = layers.angle_deg(pred[2][:, 0], nrm[:, 0])
        for r, at in enumerate(regions(first, cover, nrm[:, 0]).values()):
            if at.any():
                share = 100.0 * float(at.sum()) / float(first.sum())
                for key in (fam, "all"):
                    per_region[key][r] += [1, share, float(net_err[at].mean()), float(prior_err[at].mean())]
        # N2 by the straight ray: minus the second layer's normal, against the dataset's N2,
        # over covered pixels whose true ray crosses at least two interfaces.
        n2 = crops[:, 6:9]
        two = cover & (count >= 2)

        def ang(a_, b_):
            return float(layers.angle_deg(a_, b_)[two].mean())

        e2 = ang(-pred[2][:, 1], n2)
        t2 = ang(-nrm[:, 1], n2)
        dirs = layers.crop_rays(ds, i)
        if a.half_res:
            dirs = dirs[::2, ::2]
        pred_count = layers.count(pred[0])
        c1 = depth_normal_angle(pred[1][:, 0], pred[2][:, 0], cover & (pred_count > 0), dirs)
        ct = depth_normal_angle(layers.targets(lay)[1][:, 0], nrm[:, 0], cover & (count > 0), dirs)
        _, tz, _, valid = layers.targets(lay)
        for k in range(LAYER_ROWS):
            at = cover & (valid[:, k] > 0)
            if at.any():
                dk = (pred[2][:, k] * nrm[:, k]).sum(dim=1).clamp(-1.0, 1.0)
                ek = float(torch.rad2deg(torch.acos(dk))[at].mean())
                zk = float((pred[1][:, k] - tz[:, k]).abs()[at].mean())
                for key in (fam, "all"):
                    per_layer[key][k] += [1, ek, zk]
        if heads:
            g = float(torch.sigmoid(heads[0][:, net.mix_at])[first].mean())
            for key in (fam, "all"):
                mix_sums[key] += [1, g]
        row = [1, e1, ez, right, b1, bright, e2, t2, c1, ct]
        sums[fam] += row
        sums["all"] += row
        print(f"[{i + 1}/{n}] {ds.objects[i]['shape']}: L1 normal {e1:.2f}° depth {ez:.4f} count right {right:.1f} %", flush=True)
    print(f"\n{a.ckpt} (step {ck.get('step')}, {ck.get('elapsed', 0) / 60:.1f} min), {a.split} split, {len(ds.layer_views)} views per object"
          + (", mirrored and averaged" if a.mirror else "")
          + ("" if not physics else ", physics channels " + ("NOT given (environment unknown)" if a.no_physics else "given (the photo's environment)")))
    print("| family | objects | L1 normal ° | depth error | count right % | N2, straight ° | L1 normal vs its depths ° | balloon L1 normal ° | balloon count right % | N2, straight, true layers ° | true L1 normal vs its depths ° |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for fam in sorted(k for k in sums if k != "all") + ["all"]:
        s = sums[fam]
        m = s[1:] / s[0]
        print(f"| {fam} | {int(s[0])} | {m[0]:.2f} | {m[1]:.4f} | {m[2]:.1f} | {m[5]:.2f} | {m[7]:.2f} | {m[3]:.2f} | {m[4]:.1f} | {m[6]:.2f} | {m[8]:.2f} |")
    print("\nBy layer along the ray (normal error ° / depth error; objects with such pixels):")
    print("| family | " + " | ".join(f"L{k + 1}" for k in range(LAYER_ROWS)) + " |")
    print("|---|" + "---|" * LAYER_ROWS)
    for fam in sorted(k for k in per_layer if k != "all") + ["all"]:
        cells = []
        for n_obj, en, ez in per_layer[fam]:
            cells.append(f"{en / n_obj:.2f} / {ez / n_obj:.4f} ({int(n_obj)})" if n_obj else "—")
        print(f"| {fam} | " + " | ".join(cells) + " |")
    print(f"\nWhere in the image the first layer's error is (rim: within {RIM} px of the silhouette; crease: a 3x3 band around"
          f" 4-neighbours whose true normals turn by > {CREASE_DEG:g}°; share of the first layer's pixels %, network ° / balloon °):")
    print("| family | " + " | ".join(REGIONS) + " |")
    print("|---|" + "---|" * len(REGIONS))
    for fam in sorted(k for k in per_region if k != "all") + ["all"]:
        cells = []
        for n_obj, share, en, eb in per_region[fam]:
            cells.append(f"{share / n_obj:.1f} %: {en / n_obj:.2f} / {eb / n_obj:.2f}" if n_obj else "—")
        print(f"| {fam} | " + " | ".join(cells) + " |")
    if mix_sums:
        print("\nThe prior mix's first-layer weight (0: balloon, 1: surface of revolution), mean over the first layer's pixels:")
        print("| family | " + " | ".join(sorted(k for k in mix_sums if k != "all")) + " | all |")
        print("|---|" + "---|" * len(mix_sums))
        print("| g | " + " | ".join(f"{mix_sums[k][1] / mix_sums[k][0]:.3f}" for k in sorted(k for k in mix_sums if k != "all") + ["all"]) + " |")


if __name__ == "__main__":
    main()
