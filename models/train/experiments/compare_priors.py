"""The mask-only priors against the true first layer, beside a layered S1 (issue 14 item 2):
per family of the test split, the mean angular error (°) over covered pixels whose ray meets
the object of the balloon's front normal (`prior.balloon`), of the union of the silhouette's
maximal balls (`prior.union_of_balls`: each lobe its own sphere), of the surface-of-revolution
prior's (`prior.revolution`, with its median pixel), of the network's first layer (with its
median), and "per-pixel best": the mean of the smaller of the revolution prior's and the
network's error at each pixel, what a perfect choice between the two would reach. Means over
each object's layer views (every 3°), then over the objects of a family.

    OMP_NUM_THREADS=1 .venv-train/bin/python models/train/experiments/compare_priors.py [--ckpt models/checkpoints/s1lw.pt] [--limit N] [--families li,box]
"""

import argparse
import os
import sys
from collections import defaultdict

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # models/train/
import data  # noqa: E402
import evaluate_layers  # noqa: E402
import layers  # noqa: E402
import prior  # noqa: E402

REPO = evaluate_layers.REPO


def angle_deg(a, b):
    """Per-pixel angle (°) between [3, H, W] unit fields."""
    return np.degrees(np.arccos(np.clip((a * b).sum(0), -1.0, 1.0)))


@torch.no_grad()
def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.path.join(REPO, "assets", "dataset"))
    ap.add_argument("--ckpt", default=os.path.join(REPO, "models", "checkpoints", "s1l.pt"))
    ap.add_argument("--limit", type=int, default=0, help="first N test objects only")
    ap.add_argument("--families", default="", help="comma-separated families to measure (default: all)")
    a = ap.parse_args()
    families = set(a.families.split(",")) if a.families else None
    net, ck = layers.from_checkpoint(a.ckpt)
    assert net.prior, f"{a.ckpt}: a layered S1 without the balloon prior; the comparison reads the prior-fed network"
    ds = data.Dataset(a.data, "test")
    n = len(ds) if a.limit <= 0 else min(a.limit, len(ds))
    sums = defaultdict(lambda: np.zeros(8))
    for i in range(n):
        if families is not None and ds.objects[i]["family"] not in families:
            continue
        lay, crops, img, mask = layers.layer_views(ds, i)
        rays = layers.crop_rays(ds, i)
        pred, _ = evaluate_layers.predict(net, img, mask, True, False, None, rays)
        count, _, nrm, _ = layers.targets(lay)
        acc = np.zeros(7)
        for k in range(crops.shape[0]):
            m = mask[k, 0].numpy()
            cover = (m > 0.5) & (count[k].numpy() > 0)
            truth = nrm[k, 0].numpy()
            e_rev = angle_deg(prior.revolution(m, rays.numpy())[0:3], truth)[cover]
            e_net = angle_deg(pred[2][k, 0].numpy(), truth)[cover]
            e_bal = angle_deg(prior.balloon(m)[0:3], truth)[cover]
            e_uob = angle_deg(prior.union_of_balls(m), truth)[cover]
            acc += [e_bal.mean(), e_uob.mean(), e_rev.mean(), np.median(e_rev), e_net.mean(), np.median(e_net), np.minimum(e_rev, e_net).mean()]
        row = np.concatenate([[1], acc / crops.shape[0]])
        for key in (ds.objects[i]["family"], "all"):
            sums[key] += row
    print(f"{a.ckpt} (step {ck.get('step')}), test split, {len(ds.layer_views)} views per object")
    print("| family | objects | balloon | union of balls | revolution (median) | network (median) | per-pixel best |")
    print("|---|---|---|---|---|---|---|")
    for fam in sorted(k for k in sums if k != "all") + ["all"]:
        s = sums[fam]
        m = s[1:] / s[0]
        print(f"| {fam} | {int(s[0])} | {m[0]:.2f} | {m[1]:.2f} | {m[2]:.2f} ({m[3]:.2f}) | {m[4]:.2f} ({m[5]:.2f}) | {m[6]:.2f} |")


if __name__ == "__main__":
    main()
