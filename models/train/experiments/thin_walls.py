"""Thin walls along the straight ray (issue 14 diagnostic): per pair of layers (L1-L2, L3-L4),
binned by the predicted gap between them, the true wedge angle between the inner normal and
minus the outer one, the predicted inner normal's error, and the error of snapping it to minus
the predicted outer normal. Test split, mirrored and averaged.

    OMP_NUM_THREADS=2 .venv-train/bin/python models/train/experiments/thin_walls.py models/checkpoints/s1lm.pt [LIMIT]
"""
import os, sys
from collections import defaultdict
import numpy as np, torch
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # models/train/
import data, layers
import evaluate_layers as ev
torch.set_num_threads(2)
net, ck = layers.from_checkpoint(sys.argv[1])
ds = data.Dataset("assets/dataset", "test")
lim = int(sys.argv[2]) if len(sys.argv) > 2 else len(ds)
BINS = [0.0, 0.06, 0.1, 0.15, 0.25, 9]
acc = defaultdict(lambda: np.zeros(5))  # n, true wedge, pred L2 err, snap err, pred wedge
with torch.no_grad():
    for i in range(lim):
        fam = ds.objects[i]["family"]
        fam = "li" if fam == "li" else "glass"
        lay, _, img, mask = layers.layer_views(ds, i)
        pred, p = ev.predict(net, img, mask, net.prior, True, None, layers.crop_rays(ds, i))
        count, tz, tn, valid = layers.targets(lay)
        cover = mask[:, 0] > 0.5
        for (a, b) in ((0, 1), (2, 3)):
            at = cover & (count >= b + 1)
            gp = pred[1][:, b] - pred[1][:, a]
            tw = layers.angle_deg(tn[:, b], -tn[:, a])
            e2 = layers.angle_deg(pred[2][:, b], tn[:, b])
            es = layers.angle_deg(-pred[2][:, a], tn[:, b])
            pw = layers.angle_deg(pred[2][:, b], -pred[2][:, a])
            for k in range(len(BINS) - 1):
                sel = at & (gp >= BINS[k]) & (gp < BINS[k + 1])
                if sel.any():
                    acc[(fam, a, k)] += [float(sel.sum()), float(tw[sel].sum()), float(e2[sel].sum()), float(es[sel].sum()), float(pw[sel].sum())]
        print(i, fam, flush=True, file=sys.stderr)
print("pair | fam | pred gap bin | pixels | true wedge ° | pred L_b err ° | snap (-L_a) err ° | pred wedge °")
for key in sorted(acc):
    fam, a, k = key
    s = acc[key]
    print(f"L{a+1}-L{a+2} | {fam} | {BINS[k]}-{BINS[k+1]} | {int(s[0])} | {s[1]/s[0]:.2f} | {s[2]/s[0]:.2f} | {s[3]/s[0]:.2f} | {s[4]/s[0]:.2f}")
