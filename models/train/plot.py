"""Loss curves of the training runs as one PNG (`models/loss_curves.png`).

    .venv-train/bin/python models/train/plot.py s1 s2 s1_notex
"""

import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


def read(name):
    with open(os.path.join(HERE, "runs", name, "log.csv")) as f:
        return list(csv.DictReader(f))


def smooth(xs, k=50):
    out, acc = [], []
    for x in xs:
        acc.append(x)
        if len(acc) > k:
            acc.pop(0)
        out.append(sum(acc) / len(acc))
    return out


def main():
    names = sys.argv[1:] or ["s1", "s2"]
    fig, (ax_l, ax_v) = plt.subplots(1, 2, figsize=(12, 4.5))
    for name in names:
        rows = read(name)
        steps = [int(r["step"]) for r in rows if r["loss"]]
        loss = [float(r["loss"]) for r in rows if r["loss"]]
        ax_l.plot(steps, smooth(loss), label=f"{name} (training loss, 50-step mean)")
        val = [(int(r["step"]), float(r["val_n1_deg"]), float(r["val_n2_deg"])) for r in rows if r["val_n1_deg"]]
        if val:
            ax_v.plot([v[0] for v in val], [v[1] for v in val], "o-", label=f"{name}: first surface")
            ax_v.plot([v[0] for v in val], [v[2] for v in val], "s--", label=f"{name}: second surface")
    ax_l.set_xlabel("step (batch 8)")
    ax_l.set_ylabel("loss")
    ax_l.set_yscale("log")
    ax_l.legend()
    ax_v.set_xlabel("step")
    ax_v.set_ylabel("validation mean angular error (°), 32 test-split samples")
    ax_v.set_ylim(bottom=0)
    ax_v.legend()
    fig.tight_layout()
    out = os.path.join(REPO, "models", "loss_curves.png")
    fig.savefig(out, dpi=90)
    print(f"wrote {os.path.relpath(out, REPO)}")


if __name__ == "__main__":
    main()
