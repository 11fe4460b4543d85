"""Folds a layered S1 trained with the physics channels (`train.py --physics`, run `s1lx`) back
into the plain layered S1 (`s1l`) it was grown from, as the next stage of that run.

With the flag plane 0 every physics channel the network sees is 0 (`layers.S1Layers.forward`),
so the first convolution's weights on them never contribute: dropping those input columns
gives a network without the physics input that computes exactly what the grown one computes
without the photo's environment (checked here on random inputs). The optimiser's moments of
that convolution are cut the same way, and the step, the elapsed minutes (the linear schedule's
clock) and the log continue from the `s1l` checkpoint the physics run started from, so
`train.py --stage s1l --name s1l ...` resumes from the result.

    .venv-train/bin/python models/train/experiments/drop_physics.py [--physics models/checkpoints/s1lx.pt] \
        [--base models/checkpoints/s1l.pt] [--out models/checkpoints/s1l.pt]
"""

import argparse
import csv
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # models/train/
import layers  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
PLAIN_INPUTS = 4 + 6  # image, mask, the prior's N1/N2


def main():
    ck_dir = os.path.join(REPO, "models", "checkpoints")
    ap = argparse.ArgumentParser()
    ap.add_argument("--physics", default=os.path.join(ck_dir, "s1lx.pt"))
    ap.add_argument("--base", default=os.path.join(ck_dir, "s1l.pt"), help="the checkpoint the physics run was grown from")
    ap.add_argument("--out", default=os.path.join(ck_dir, "s1l.pt"))
    a = ap.parse_args()
    phys = torch.load(a.physics, map_location="cpu", weights_only=False)
    base = torch.load(a.base, map_location="cpu", weights_only=False)
    assert layers.has_physics(phys["model"]), f"{a.physics}: no physics channels"
    assert not layers.has_physics(base["model"]), f"{a.base}: has physics channels"
    first = layers.first_conv(phys["model"])
    model = dict(phys["model"])
    model[first] = model[first][:, :PLAIN_INPUTS].contiguous()
    # Adam's state is keyed by parameter index, in the order of the model's parameters.
    names = [n for n, _ in layers.S1Layers(prior=True, physics=True).named_parameters()]
    index = names.index(first)
    opt = phys["opt"]
    opt["state"] = {k: dict(v) for k, v in opt["state"].items()}
    for key in ("exp_avg", "exp_avg_sq"):
        opt["state"][index][key] = opt["state"][index][key][:, :PLAIN_INPUTS].contiguous()

    # The same outputs without the environment, to float precision.
    torch.manual_seed(0)
    grown, plain = layers.S1Layers(prior=True, physics=True).eval(), layers.S1Layers(prior=True).eval()
    grown.load_state_dict(phys["model"])
    plain.load_state_dict(model)
    img, mask = torch.rand(2, 3, 64, 64), (torch.rand(2, 1, 64, 64) > 0.4).float()
    prior = torch.randn(2, 6, 64, 64)
    with torch.no_grad():
        worst = max(float((x - y).abs().max()) for x, y in zip(grown(img, mask, prior), plain(img, mask, prior)))
    assert worst < 1e-5, f"the plain network differs by {worst}"

    out = {"model": model, "opt": opt, "step": base["step"] + phys["step"], "elapsed": base["elapsed"] + phys["elapsed"],
           "snap_done": base.get("snap_done", False), "rng": phys["rng"], "torch_rng": phys["torch_rng"], "args": base["args"]}
    tmp = a.out + ".tmp"
    torch.save(out, tmp)
    os.replace(tmp, a.out)
    # The log: the base run's rows up to its step, then the physics run's, shifted.
    base_log, phys_log = (os.path.splitext(p)[0] + ".log.csv" for p in (a.base, a.physics))
    out_log = os.path.splitext(a.out)[0] + ".log.csv"
    with open(base_log, newline="") as f:
        rows = list(csv.reader(f))
    rows = rows[:1] + [r for r in rows[1:] if r and int(r[0]) <= base["step"]]
    with open(phys_log, newline="") as f:
        for r in list(csv.reader(f))[1:]:
            if r:
                rows.append([str(int(r[0]) + base["step"]), f"{float(r[1]) + base['elapsed'] / 60:.3f}"] + r[2:])
    with open(out_log, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    print(f"{a.out}: step {out['step']}, {out['elapsed'] / 60:.1f} min (the physics run's {phys['step']} steps after {base['step']}); "
          f"without the environment the same outputs to {worst:.1e}; log {out_log} ({len(rows) - 1} rows)")


if __name__ == "__main__":
    main()
