"""Checks the dataset's true layers as training reads them (`data.Dataset.layers`, written by
`src/synth/dataset.rs`) on `assets/dataset` (or the folder given): every count even, depths
inside the unit sphere seen from distance 3, unit normals, layers off the crop's mask only on
a few silhouette pixels (the centre ray grazes what the pixel's coverage samples missed), and
the first layer's normal equal to the crop's N1 — two files written by different code paths
agreeing; and the depth–normal agreement term of the layered S1 (`layers.consistency`) near
zero on the true layers (under 0.05; the same mirrored) and far from it on wrong normals; and
the thin-wall gates of `S1Layers(thin_gate=True)` (`check_thin_gate`), the prior mix of
`S1Layers(prior_mix=True)` (`check_prior_mix`), the angular normal loss (`check_angle_loss`),
the training batch's cached prior (`check_prior_cache`), `train.py --recipe-of` (`check_recipe_of`), a network widened by `layers.migrate`
(`check_widen`)
and the physics channels of `S1Layers(physics=True)` (`check_physics`). Prints what it
measured; exits non-zero on a failure.

    .venv-train/bin/python models/train/test_layers.py [assets/dataset] [--objects 40]
"""

import argparse
import sys

import numpy as np

import torch

import layers
from data import Dataset


def check(root: str, objects: int) -> int:
    failures = 0
    for split in ("train", "test"):
        ds = Dataset(root, split)
        counts = np.zeros(16, dtype=np.int64)
        agree = hit = off = covered = 0
        for i in range(min(objects, len(ds))):
            lay = ds.layers(i).astype(np.float32)
            crops = ds.crops(i).astype(np.float32)
            for j, v in enumerate(ds.layer_view_index):
                count = lay[j, 0]
                mask = crops[v, 9]
                if np.any(count % 2 != 0):
                    print(f"{split} object {i} view {ds.views[v]}: odd count")
                    failures += 1
                off += int((count[mask == 0] != 0).sum())
                covered += int((mask > 0).sum())
                counts += np.bincount(count.astype(np.int64).ravel(), minlength=16)[:16]
                for k in range(ds.max_layers):
                    z, n = lay[j, 1 + 4 * k], lay[j, 2 + 4 * k:5 + 4 * k]
                    there = count > k
                    if np.any((z[there] < 1.99) | (z[there] > 4.01)) or np.any(np.abs(np.linalg.norm(n[:, there], axis=0) - 1) > 3e-3):
                        print(f"{split} object {i} view {ds.views[v]} layer {k + 1}: depth or normal out of range")
                        failures += 1
                full = (mask == 1) & (count > 0)
                n1, l1 = crops[v, 3:6][:, full], lay[j, 2:5][:, full]
                hit += int(full.sum())
                agree += int(((n1 * l1).sum(axis=0) > 0.999).sum())
        share = counts / max(counts.sum(), 1)
        print(f"{split}: {min(objects, len(ds))} objects, layer views {ds.layer_views.tolist()}; pixels by count "
              + ", ".join(f"{k}: {100 * share[k]:.2f} %" for k in range(16) if counts[k]))
        print(f"{split}: L1 normal = crop N1 (cos > 0.999) on {100 * agree / max(hit, 1):.2f} % of {hit} covered pixels")
        print(f"{split}: {off} pixels with layers but no coverage ({100 * off / max(covered, 1):.4f} % of the covered ones)")
        if agree < 0.95 * hit or off > 1e-3 * covered:
            failures += 1
    return failures


def check_consistency(root: str, objects: int) -> int:
    ds = Dataset(root, "train")
    true_terms, wrong_terms, mirrored_terms, worst = [], [], [], 0.0
    for i in range(min(objects, len(ds))):
        lay = torch.from_numpy(np.asarray(ds.layers(i), dtype=np.float32))
        dirs = layers.crop_rays(ds, i).expand(lay.shape[0], -1, -1, -1)
        _, z, nrm, valid = layers.targets(lay)
        true_terms.append(float(layers.consistency((None, z, nrm), valid, dirs)))
        wrong_terms.append(float(layers.consistency((None, z, torch.roll(nrm, 7, dims=-1)), valid, dirs)))
        # The fast form (component planes, inner pixels) is the direct one's value.
        worst = max(worst, abs(true_terms[-1] - float(layers.consistency_reference((None, z, nrm), valid, dirs))))
        # Mirrored as `layers.batch` mirrors: flipped, every NX and the rays' x negated.
        m = torch.flip(lay, dims=[-1]).clone()
        m[:, 2::4] *= -1
        md = torch.flip(dirs, dims=[2]).clone()
        md[..., 0] *= -1
        _, mz, mn, mv = layers.targets(m)
        mirrored_terms.append(float(layers.consistency((None, mz, mn), mv, md)))
    t, w, mt = (float(np.mean(v)) for v in (true_terms, wrong_terms, mirrored_terms))
    print(f"consistency (1 − cos), {len(true_terms)} objects: true layers {t:.4f}, mirrored {mt:.4f}, normals shifted 7 pixels {w:.4f}; "
          f"fast form against direct: {worst:.1e}")
    # Not zero on the true layers: a layer's neighbours can lie on another surface (a wall's
    # inner and outer sides where the count changes), and the pixel grid steps steep walls.
    return int(not (t < 0.05 and abs(mt - t) < 1e-3 and w > 5 * t and worst < 1e-5))


def perturbed_plain(seed: int, **options) -> torch.nn.Module:
    """A plain layered S1 with the prior (`S1Layers(prior=True, **options)`), its weights moved
    off their initial values (a zero-initialised head would hide what migrating into a grown
    one does)."""
    torch.manual_seed(seed)
    plain = layers.S1Layers(prior=True, **options).eval()
    with torch.no_grad():
        for p in plain.parameters():
            p.add_(0.02 * torch.randn_like(p))
    return plain


def check_thin_gate() -> int:
    """The gated network (`S1Layers(thin_gate=True)`) migrated from a plain one
    (`layers.migrate`): with its gates shut (logit −30) it is the plain network to float
    precision; with them open and no residual, each leaving layer's normal is minus the
    entering one's before it (the thin wall)."""
    plain = perturbed_plain(3)
    gated = layers.S1Layers(prior=True, thin_gate=True).eval()
    grown = layers.migrate(gated, plain.state_dict())
    failures = int(sorted(grown) != ["decoder.head.bias", "decoder.head.weight"])
    img, mask = torch.rand(2, 3, 32, 32), (torch.rand(2, 1, 32, 32) > 0.3).float()
    prior = torch.randn(2, 6, 32, 32)
    with torch.no_grad():
        gated.decoder.head.bias[5 * layers.K:] = -30.0
        a, b = plain(img, mask, prior), gated(img, mask, prior)
        shut = max(float((x - y).abs().max()) for x, y in zip(a, b))
        gated.decoder.head.bias[5 * layers.K:] = 30.0
        gated.decoder.head.weight.zero_()
        gated.decoder.head.bias[:5 * layers.K] = 0.0
        n = gated(img, mask, prior)[2]
        wall = float((n[:, 1::2] + n[:, 0::2]).abs().max())
    print(f"thin gate: migrated {grown}; shut gates against the plain network {shut:.2e}; open gates, no residual: |n_leave + n_enter| ≤ {wall:.2e}")
    failures += int(shut > 1e-5) + int(wall > 1e-5)
    return failures


def check_prior_mix() -> int:
    """The prior mix (`S1Layers(prior_mix=True)`) grown from a revolution network without it
    (`layers.migrate`; `has_prior_mix` tells the two apart): with its gates shut (logit −30)
    it is that network to float precision; with them open and no residual every layer is the
    revolution prior's (front normals entering, minus its N2 leaving); `from_checkpoint`'s
    shape test finds the mix and no thin gate."""
    plain = perturbed_plain(5, revolution=True)
    mix = layers.S1Layers(prior=True, revolution=True, prior_mix=True).eval()
    grown = layers.migrate(mix, plain.state_dict())
    st = mix.state_dict()
    failures = int(sorted(grown) != ["decoder.head.bias", "decoder.head.weight"])
    failures += int(not layers.has_prior_mix(st) or layers.has_thin_gate(st) or layers.has_prior_mix(plain.state_dict()))
    img, mask = torch.rand(2, 3, 32, 32), (torch.rand(2, 1, 32, 32) > 0.3).float()
    prior = torch.randn(2, 12, 32, 32)
    k = layers.K
    with torch.no_grad():
        mix.decoder.head.bias[5 * k:] = -30.0
        a, b = plain(img, mask, prior), mix(img, mask, prior)
        shut = max(float((x - y).abs().max()) for x, y in zip(a, b))
        mix.decoder.head.bias[5 * k:] = 30.0
        mix.decoder.head.weight.zero_()
        mix.decoder.head.bias[:5 * k] = 0.0
        n = mix(img, mask, prior)[2]
        front = prior[:, 6:9] / prior[:, 6:9].norm(dim=1, keepdim=True)
        back = -prior[:, 9:12] / prior[:, 9:12].norm(dim=1, keepdim=True)
        rev = max(float((n[:, 0::2] - front.unsqueeze(1)).abs().max()), float((n[:, 1::2] - back.unsqueeze(1)).abs().max()))
    print(f"prior mix: migrated {grown}; shut gates against the revolution network {shut:.2e}; open gates, no residual: "
          f"against the revolution prior {rev:.2e}")
    return failures + int(shut > 1e-5) + int(rev > 1e-5)


def check_widen() -> int:
    """A network widened (`nets.ARCHS["wide"]`, `layers.migrate` from "full"): it computes
    what the narrow one did (eval mode, to float precision), every widened tensor is among the
    migrated names, `arch_of` tells the two designs apart, and a change to a new channel's
    outgoing weights moves the output (the new channels are wired in)."""
    narrow = perturbed_plain(8, revolution=True, prior_mix=True)
    wide = layers.S1Layers(prior=True, revolution=True, prior_mix=True, arch="wide").eval()
    grown = layers.migrate(wide, narrow.state_dict())
    failures = int(layers.arch_of(narrow.state_dict()) != "full" or layers.arch_of(wide.state_dict()) != "wide")
    failures += int(not any(n.startswith("encoder.levels.4") for n in grown) or not any(n.startswith("decoder.blocks.0") for n in grown))
    # In float64, so that the comparison sees the migration and not the convolutions' order
    # of summation, which the widths change.
    narrow, wide = narrow.double(), wide.double()
    img, mask = torch.rand(2, 3, 64, 64, dtype=torch.float64), (torch.rand(2, 1, 64, 64) > 0.3).double()
    prior = torch.randn(2, 12, 64, 64, dtype=torch.float64)
    with torch.no_grad():
        a, b = narrow(img, mask, prior), wide(img, mask, prior)
        same = max(float((x - y).abs().max()) for x, y in zip(a, b))
        # The bottleneck's new channels into the decoder (the untrained network's activations
        # there are about 1e-3, hence the large weight).
        wide.decoder.ups[0].weight[128:] = 5.0
        moved = max(float((x - y).abs().max()) for x, y in zip(a, wide(img, mask, prior)))
    print(f"widen: {len(grown)} tensors grown; against the narrow network {same:.2e} (float64); new channels given weight move it by {moved:.2e}")
    return failures + int(same > 1e-9) + int(moved < 1e-3)


def check_angle_loss() -> int:
    """`layers.normal_error(kind="angle")` is the angle between the vectors (against acos of
    their dot, away from 0 and 180° where acos loses digits), zero where the target is not
    valid, and its gradient finite there and at a prediction equal to its target."""
    torch.manual_seed(6)
    n = torch.randn(2, 3, 3, 8, 8)
    n = (n / n.norm(dim=2, keepdim=True)).requires_grad_(True)
    t = torch.randn(2, 3, 3, 8, 8)
    t = t / t.norm(dim=2, keepdim=True)
    valid = (torch.rand(2, 3, 8, 8) > 0.3).float()
    t = torch.where(valid.unsqueeze(2) > 0, t, torch.zeros_like(t))
    t[0, 0, :, 0, 0] = n[0, 0, :, 0, 0].detach()
    valid[0, 0, 0, 0] = 1.0
    e = layers.normal_error(n, t, valid, "angle")
    ref = torch.acos((n * t).sum(dim=2).clamp(-1.0, 1.0))
    away = (valid > 0) & (ref > 0.01) & (ref < 3.13)
    worst = float((e - ref).abs()[away].max())
    off = float(e[valid == 0].abs().max())
    (e * valid).sum().backward()
    finite = bool(torch.isfinite(n.grad).all())
    print(f"angle loss: against acos {worst:.2e}; where not valid {off:.2e}; gradient finite {finite}")
    return int(worst > 1e-5) + int(off > 1e-5) + int(not finite)


def check_prior_cache(root: str) -> int:
    """`layers.batch`'s prior from the sampler's cache (`layers.cached_prior`, mirrored by
    `data.mirror_normals` for a mirrored sample) against the prior computed on the batch's
    own masks and rays (`layers.prior_input`, as before the cache): the same to 1e-5, with and
    without the revolution prior, the cache filled and reused."""
    import data  # noqa: PLC0415

    ds = Dataset(root, "train")
    failures, worst = 0, 0.0
    for revolution in (False, True):
        sampler = data.Sampler(ds, seed=7)
        for _ in range(3):
            b = layers.batch(sampler, 8, prior=True, revolution=revolution)
            direct = layers.prior_input(b[1], b[4], revolution)
            worst = max(worst, float((b[3] - direct).abs().max()))
            failures += int(b[3].shape != direct.shape)
        failures += int(len(sampler.prior_cache) == 0)
    print(f"prior cache: cached (and mirrored) against computed on the batch {worst:.2e}")
    return failures + int(worst > 1e-5)


def check_halve(root: str) -> int:
    """`layers.halve` (`train.py --half-res`): half the size each way, and the true layers'
    depths and normals, taken with the rays at the same pixels, still agree (the depth–normal
    term within twice its full-size value). Printed beside: how far the prior made afresh from
    the half-size mask is from the full-size prior `halve` keeps (the balloon's discretisation;
    the full-size one is what the network is given at inference)."""
    import data  # noqa: PLC0415

    ds = Dataset(root, "train")
    b = layers.batch(data.Sampler(ds, seed=3), 8, prior=True, revolution=True)
    h = layers.halve(b)
    c = b[0].shape[-1]
    shapes = all(t.shape[-2:] == (c // 2, c // 2) for t in (h[0], h[1], h[2], h[3])) and h[4].shape[1:3] == (c // 2, c // 2)
    direct = layers.prior_input(h[1], h[4], True)
    valid = h[1][:, 0] >= 0.5
    ang = torch.rad2deg(torch.acos((h[3][:, 0:3] * direct[:, 0:3]).sum(1).clamp(-1, 1)))[valid]
    def term(x):
        _, z, nrm, v = layers.targets(x[2])
        return float(layers.consistency((None, z, nrm), v, x[4]))
    full, half = term(b), term(h)
    print(f"halve: shapes {'right' if shapes else 'WRONG'}; prior kept vs made afresh at half size {float(ang.mean()):.2f}° mean; "
          f"depth–normal term of the true layers {full:.4f} full size, {half:.4f} half")
    return int(not shapes) + int(not half < 2 * full)


def check_bn_frozen() -> int:
    """`train.bn_stats_frozen` (a half-size step, `--half-res`): BatchNorm's running statistics
    stay as they were through a forward inside it, the momentum comes back after, and without
    it the statistics move."""
    import train  # noqa: PLC0415

    m = torch.nn.Sequential(torch.nn.Conv2d(3, 4, 3), torch.nn.BatchNorm2d(4)).train()
    before = m[1].running_mean.clone()
    with train.bn_stats_frozen(m, True):
        m(torch.randn(2, 3, 8, 8))
    kept = torch.equal(before, m[1].running_mean) and m[1].momentum == 0.1
    with train.bn_stats_frozen(m, False):
        m(torch.randn(2, 3, 8, 8))
    moved = not torch.equal(before, m[1].running_mean)
    print(f"BatchNorm statistics: {'kept' if kept else 'MOVED'} on a frozen forward, {'moved' if moved else 'NOT moved'} otherwise")
    return int(not kept) + int(not moved)


def check_recipe_of() -> int:
    """`train.recipe_of` (`--recipe-of CKPT`, `gpu_run.sh`): the stored recipe replaces the
    command line's defaults, the machine's flags stay the command line's, a recipe flag given
    and agreeing is accepted, one given and disagreeing is refused."""
    import argparse  # noqa: PLC0415

    import train  # noqa: PLC0415

    defaults = {k: None for k in train.RECIPE} | {"stage": None, "arch": "base", "lr": 2e-3, "prior": False}
    stored = dict(defaults, stage="s1l", arch="wide", lr=5e-4, prior=True, batch=8, name="s1lw")
    args = argparse.Namespace(**defaults, batch=32, name="s1lw", minutes=200.0)
    got = train.recipe_of(args, stored, defaults)
    ok = (got.stage, got.arch, got.lr, got.prior, got.batch, got.minutes) == ("s1l", "wide", 5e-4, True, 32, 200.0)
    agreeing = train.recipe_of(argparse.Namespace(**vars(args) | {"arch": "wide"}), stored, defaults).arch == "wide"
    try:
        train.recipe_of(argparse.Namespace(**vars(args) | {"lr": 1e-3}), stored, defaults)
        refused = False
    except SystemExit as e:
        refused = "--lr" in str(e)
    print(f"--recipe-of: recipe {'taken' if ok else 'NOT taken'}, an agreeing flag {'accepted' if agreeing else 'REFUSED'}, "
          f"a disagreeing one {'refused' if refused else 'NOT refused'}")
    return int(not ok) + int(not agreeing) + int(not refused)


def check_batch_objects(root: str) -> int:
    """`layers.batch(objects=…)` (`train.py --half-res-family`): a batch drawn from a family's
    objects holds that family's crops only (each sample's mask is one of theirs)."""
    import data  # noqa: PLC0415

    ds = Dataset(root, "train")
    fam = ds.objects[0]["family"]
    objects = np.array([i for i, o in enumerate(ds.objects) if o["family"] == fam])
    b = layers.batch(data.Sampler(ds, seed=5), 8, objects=objects)
    masks = {int(i): torch.from_numpy(np.asarray(ds.crops(int(i))[ds.layer_view_index, 9], dtype=np.float32)) for i in objects}
    own = 0
    for m in b[1][:, 0]:
        own += int(any(((m - v).abs().amax(dim=(-2, -1)) == 0).any() or ((torch.flip(m, dims=[-1]) - v).abs().amax(dim=(-2, -1)) == 0).any()
                       for v in masks.values()))
    print(f"batch objects: {own} of {b[1].shape[0]} samples from the {len(objects)} {fam} objects")
    return int(own != b[1].shape[0])


def check_physics(root: str) -> int:
    """The physics channels (`S1Layers(physics=True)`): grown from a network without them
    (`layers.migrate`, the new input weights zero) it computes what that network did, with the
    render given or not; a trained-looking change of those weights makes the render matter;
    and the render of `layers.physics_inputs` is the photo's own background off the object
    (the environment, yaw, orbit angle and exposure conventions of the dataset)."""
    plain = perturbed_plain(4)
    phys = layers.S1Layers(prior=True, physics=True).eval()
    grown = layers.migrate(phys, plain.state_dict())
    failures = int(len(grown) != 1 or not layers.has_physics(phys.state_dict()) or layers.has_physics(plain.state_dict()))
    img, mask = torch.rand(2, 3, 32, 32), (torch.rand(2, 1, 32, 32) > 0.3).float()
    prior = torch.randn(2, 6, 32, 32)
    given = torch.cat([torch.rand(2, 4, 32, 32), torch.ones(2, 1, 32, 32)], dim=1)
    with torch.no_grad():
        a = plain(img, mask, prior)
        same = max(max(float((x - y).abs().max()) for x, y in zip(a, phys(img, mask, prior, ph))) for ph in (None, given))
        w = phys.state_dict()[layers.first_conv(phys.state_dict())]
        w[:, 10:] = 0.1
        moved = max(float((x - y).abs().max()) for x, y in zip(a, phys(img, mask, prior, given)))
    print(f"physics: grown {grown}; zero new weights against the plain network {same:.2e}; changed weights move it by {moved:.2e}")
    failures += int(same > 1e-5) + int(moved < 1e-3)
    ds = Dataset(root, "train")
    worst = 0.0
    for i in range(min(4, len(ds))):
        view = int(ds.layer_view_index[i % len(ds.layer_views)])
        a = torch.from_numpy(np.asarray(ds.crops(i)[view], dtype=np.float32))
        ph = layers.physics_inputs(ds, i, view, a[9:10], 1.0, {})
        bg = a[9] < 1e-3
        worst = max(worst, float(((ph[0:3] - a[0:3]).abs()[:, bg]).mean() / a[0:3][:, bg].mean()))
        failures += int(ph.shape != (layers.PHYSICS_INPUTS, *a.shape[1:]) or not bool(torch.isfinite(ph).all()) or float(ph[4].min()) != 1.0)
    print(f"physics: the prior's render against the photo's background, mean relative error (worst of 4 crops) {worst:.2e}")
    failures += int(worst > 1e-3)
    return failures


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("root", nargs="?", default="assets/dataset")
    ap.add_argument("--objects", type=int, default=40)
    a = ap.parse_args()
    f = check_prior_cache(a.root) + check_halve(a.root) + check_batch_objects(a.root) + check_bn_frozen() + check_recipe_of() + check_physics(a.root) + check_thin_gate() + check_prior_mix() + check_widen() + check_angle_loss() + check(a.root, a.objects) + check_consistency(a.root, min(a.objects, 20))
    print("ok" if f == 0 else f"{f} failure(s)")
    sys.exit(1 if f else 0)
