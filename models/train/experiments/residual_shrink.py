"""The prior mix's residual (issue 14 diagnostic): the first-layer normal error on the test split
of the network as it is, of the mixed prior alone, of the residual shrunk (a = 0.5, 0.75), of
the gate rounded to 0/1, of the revolution prior, and the per-pixel best of network and
revolution prior. For a --prior-mix checkpoint.

    OMP_NUM_THREADS=2 .venv-train/bin/python models/train/experiments/residual_shrink.py models/checkpoints/s1lm.pt [LIMIT]
"""
import os
import sys
from collections import defaultdict
import numpy as np, torch
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # models/train/
import data, layers
torch.set_num_threads(2)
net, ck = layers.from_checkpoint(sys.argv[1])
ds = data.Dataset("assets/dataset", "test")
lim = int(sys.argv[2]) if len(sys.argv) > 2 else len(ds)
outs = []
net.decoder.head.register_forward_hook(lambda m, i, o: outs.append(o))
names = ["net", "mix only", "a=0.5", "a=0.75", "hard gate", "hard gate a=.5", "rev prior", "best(net,rev)"]
acc = defaultdict(lambda: np.zeros(len(names) + 1))
def u(v):
    return layers.unit3(v.unsqueeze(1))[:, 0]
k = net.k
with torch.no_grad():
    for i in range(lim):
        fam = ds.objects[i]["family"]
        lay, _, img, mask = layers.layer_views(ds, i)
        rays = layers.crop_rays(ds, i)
        p = layers.prior_input(mask, rays.expand(mask.shape[0], -1, -1, -1), True)
        outs.clear()
        pred = net(img, mask, p, None)
        out = outs[0]
        raw = out[:, 2 * k:2 * k + 3]
        g = torch.sigmoid(out[:, net.mix_at:net.mix_at + 1])
        ball, rev = p[:, 0:3], p[:, 6:9]
        mixed = ball + g * (rev - ball)
        gh = (g > 0.5).float()
        mh = ball + gh * (rev - ball)
        count, tz, tn, valid = layers.targets(lay)
        first = (mask[:, 0] > 0.5) & (count > 0)
        t = tn[:, 0]
        cands = [u(raw + mixed), u(mixed), u(0.5 * raw + mixed), u(0.75 * raw + mixed),
                 u(raw + mh), u(0.5 * raw + mh), u(rev)]
        errs = [layers.angle_deg(c, t) for c in cands]
        errs.append(torch.minimum(errs[0], errs[6]))
        dmax = float((cands[0] - pred[2][:, 0]).abs().max()); assert dmax < 1e-3, dmax
        row = [1] + [float(e[first].mean()) for e in errs]
        acc[fam] += row
        acc["all"] += row
        print(i, fam, file=sys.stderr, flush=True)
print("| family | n | " + " | ".join(names) + " |")
print("|---|---|" + "---|" * len(names))
for f in sorted(x for x in acc if x != "all") + ["all"]:
    s = acc[f]
    print(f"| {f} | {int(s[0])} | " + " | ".join(f"{v / s[0]:.2f}" for v in s[1:]) + " |")
