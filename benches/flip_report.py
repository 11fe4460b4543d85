#!/usr/bin/env python3
"""Masked FLIP (NVIDIA's perceptual difference, PyPI `flip-evaluator`: no network weights) of
the images `research/examples/revolution_report.rs --dump DIR` writes: per family, the mean over
views of the FLIP error map averaged over the truth's coverage, for the revolution model, copy
and the relit revolution model. Lower is better.

    pip install flip-evaluator pillow numpy
    python3 benches/flip_report.py DIR
"""
import collections
import pathlib
import re
import sys

import flip_evaluator as flip
import numpy as np
from PIL import Image


def load(p):
    return np.asarray(Image.open(p).convert("RGB"), dtype=np.float32) / 255.0


def masked_flip(ref, test, mask):
    err, _, _ = flip.evaluate(ref, test, "LDR", applyMagma=False, computeMeanError=False)
    err = np.asarray(err, dtype=np.float64)
    if err.ndim == 3:
        err = err[..., 0]
    return float((err * mask).sum() / max(mask.sum(), 1e-9))


def main():
    d = pathlib.Path(sys.argv[1])
    sums = collections.defaultdict(lambda: collections.defaultdict(list))
    for truth in sorted(d.glob("*_truth.png")):
        m = re.fullmatch(r"(\d+)_(\w+?)_([+-]\d+)_truth\.png", truth.name)
        if not m:
            continue
        stem = truth.name[: -len("_truth.png")]
        family = m.group(2)
        mask = np.asarray(Image.open(d / f"{stem}_mask.png"), dtype=np.float64) / 255.0
        remask = np.asarray(Image.open(d / f"{stem}_remask.png"), dtype=np.float64) / 255.0
        ref, reref = load(truth), load(d / f"{stem}_retruth.png")
        sums[family]["revolution"].append(masked_flip(ref, load(d / f"{stem}_rev.png"), mask))
        sums[family]["copy"].append(masked_flip(ref, load(d / f"{stem}_copy.png"), mask))
        sums[family]["relit"].append(masked_flip(reref, load(d / f"{stem}_relit.png"), remask))
        for mode in ("photo", "auto"):
            if (d / f"{stem}_{mode}.png").exists():
                sums[family][mode].append(masked_flip(ref, load(d / f"{stem}_{mode}.png"), mask))
    cols = ["revolution", "copy", "photo", "auto", "relit"]
    print("| family | views | " + " | ".join(f"FLIP {c}" for c in cols) + " |\n|---|---|" + "---|" * len(cols))
    cell = lambda v: f"{np.mean(v):.3f}" if v else "–"
    for family, s in sums.items():
        print(f"| {family} | {len(s['copy'])} | " + " | ".join(cell(s[c]) for c in cols) + " |")


if __name__ == "__main__":
    main()
