"""Issue "Appearance beyond two bounces", first measurements: can the source photo's own
appearance, moved to the target view, beat the *copy* baseline against full-path ground truth?
Each candidate is scored like `evaluate.py` scores the model (masked PSNR over the true target
coverage, crop SSIM, tone-mapped), on the first N test objects, at every target view ≠ 0°:

* `copy` — the source object pixels over the exact target background (the baseline);
* `ours` — the two-bounce rendering layer on S1 + S2's tN1/tN2 and coverage (today's output);
* `delta{α}_m0` / `delta{α}_tm` — *delta rendering*: the photo plus α × the change the
  rendering layer predicts between the source and the target view, R(S2 at θ) − R(S2 at 0°)
  (both from the same S2, so S2's own reconstruction error cancels and θ = 0° is exact), inside
  the source mask (m0) or the predicted target mask (tm, rendered where only it covers);
* `delta_s1ref` — the same with R(S1's normals) as the source render (α = 0.5);
* `delta_oracle` — delta rendering with the *true* N1/N2 and tN1/tN2 and true target coverage:
  what it would give with perfect networks;
* `bgshift{β}` — the photo plus β × the change of the background behind each pixel
  (window-like glass shows the background nearly undistorted).

    .venv-train/bin/python models/train/experiments/appearance_experiment.py 20

Prints one line per candidate: `angle:PSNR/SSIM` for each angle (`--bg` for the bgshift and
copy-with-true-mask candidates only, per family too).
"""

import os
import sys
from collections import defaultdict

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # models/train/
import data  # noqa: E402
import evaluate as E  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    bg_mode = "--bg" in sys.argv
    limit = int(args[0]) if args else 20
    torch.set_grad_enabled(False)
    torch.set_num_threads(1)
    ds = data.Dataset(os.path.join(REPO, "assets", "dataset"), "test")
    model = E.TorchNets(os.path.join(REPO, "models/checkpoints/s1.pt"), os.path.join(REPO, "models/checkpoints/s2.pt"))
    views = [float(v) for v in ds.views]
    src = views.index(0.0)
    c = ds.crop
    acc = defaultdict(list)
    cache = {}
    for oi, o in enumerate(ds.objects[:limit]):
        scene = E.ObjectScene(ds, o, cache)
        crops, fam, render, background = scene.crops, o["family"], scene.render, scene.background
        ones = torch.ones(1, 1, c, c)

        img, nt, m0 = crops[src, 0:3][None], crops[src, 3:9][None], crops[src, 9:10][None]
        npred = model.run_s1(img, m0)
        s2p = model.run_s2(npred, m0, [v - views[src] for v in views])
        bg0 = background(0.0)
        # Object radiance alone (coverage 1 everywhere: no background blend).
        r0p, r0t, r0s1 = render(s2p[src][0], ones, 0.0), render(nt, ones, 0.0), render(npred, ones, 0.0)
        for t, th in enumerate(views):
            a = int(round(th))
            if a == 0 or (bg_mode and abs(a) < 3):
                continue
            full, mt, tnt = crops[t, 0:3][None], crops[t, 9:10][None], crops[t, 3:9][None]
            tn, tm = s2p[t]
            bg = background(th)
            cands = {"copy": m0 * img + (1 - m0) * bg}
            if bg_mode:
                for b in (0.25, 0.5, 0.75, 1.0):
                    cands[f"bgshift{b}"] = m0 * (img + b * (bg - bg0)) + (1 - m0) * bg
                cands["copy_truemask"] = mt * (m0 * img + (1 - m0) * bg) + (1 - mt) * bg
            else:
                cands["ours"] = render(tn, tm, th)
                rtp, rtt = render(tn, ones, th), render(tnt, ones, th)
                for alpha in (1.0, 0.5, 0.25):
                    cands[f"delta{alpha}_tm"] = (1 - tm) * bg + tm * (img * m0 + (1 - m0) * rtp + alpha * m0 * (rtp - r0p))
                    cands[f"delta{alpha}_m0"] = (1 - m0) * bg + m0 * (img + alpha * (rtp - r0p))
                cands["delta_s1ref"] = (1 - m0) * bg + m0 * (img + 0.5 * (rtp - r0s1))
                cands["delta_oracle"] = (1 - mt) * bg + mt * (img * m0 + (1 - m0) * rtt + m0 * (rtt - r0t))
            for k, im in cands.items():
                p = E.psnr(im, full, mt)
                acc[f"{k}|{a}"].append(p)
                acc[f"{k}|s{a}"].append(E.ssim(im, full))
                acc[f"{k}|{fam}"].append(p)
        print(oi, fam, file=sys.stderr, flush=True)
    keys = sorted({k.split("|")[0] for k in acc})
    shown = (-9, -6, -3, 3, 6, 9) if bg_mode else (-9, -6, -3, -1, 1, 3, 6, 9)
    fams = sorted({o["family"] for o in ds.objects[:limit]})
    for k in keys:
        line = " ".join(f"{a:+d}:{np.mean(acc[f'{k}|{a}']):5.2f}/{np.mean(acc[f'{k}|s{a}']):.3f}" for a in shown)
        per_fam = " ".join(f"{f}:{np.mean(acc[f'{k}|{f}']):.2f}" for f in fams) if bg_mode else ""
        print(f"{k:16s} {line}" + (f" | {per_fam}" if per_fam else ""))


if __name__ == "__main__":
    main()
