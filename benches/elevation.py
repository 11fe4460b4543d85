#!/usr/bin/env python3
"""A camera that looks down (issue "Real photos", item 2), measured: glass objects traced by
`tnvs-synth render` (16 samples in every pixel) from 10° above their centre, at the source
view (the photo) and at ±6° and ±9° on the orbit of that height (the truth). `tnvs` then makes
the ±6° and ±9° frames in the photo's own map, as the default model (`auto`) and as copy, with
`--elevation 10`, with the elevation left to the estimate, and with `--elevation 0` (the level
camera every model assumed before). Printed per case, and averaged: the estimated elevation,
the object's masked PSNR, SSIM and FLIP (truth's coverage), and the background's PSNR (pixels
the truth's mask leaves free, 3 px away from the object), tone-mapped as `src/metrics.rs`
(clamp to [0, 1], sRGB).

    pip install OpenEXR numpy pillow flip-evaluator
    cargo build --release
    python3 benches/elevation.py [target/release] [assets/envmaps] [ELEVATION]
"""
import json
import pathlib
import subprocess
import sys
import tempfile

import flip_evaluator as flip
import numpy as np

from truth import dilate, psnr, read, tone, trace_views

BIN = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "target/release")
MAPS = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else "assets/envmaps")
ELEVATION = float(sys.argv[3]) if len(sys.argv) > 3 else 10.0
SHAPES = ["tumbler:231510814551816", "wineglass:186218884525523", "vase:242640541856395", "bottle:189257444400499"]
ENVS = ["lobby", "park", "studio"]
SIZE = (320, 240)
ANGLES = [-9, -6, 6, 9]
# (name, tnvs flags)
RUNS = [
    ("auto, given", ["--elevation", str(ELEVATION)]),
    ("auto, estimated", []),
    ("auto, level", ["--elevation", "0"]),
    ("copy, given", ["--model", "copy", "--elevation", str(ELEVATION)]),
    ("copy, level", ["--model", "copy", "--elevation", "0"]),
]


def blur(x):
    """Gaussian window 11, sigma 1.5, edges reflected (docs/design.md "Metrics")."""
    k = np.exp(-0.5 * ((np.arange(11) - 5) / 1.5) ** 2)
    k /= k.sum()
    for axis in (0, 1):
        p = np.pad(x, [(5, 5) if a == axis else (0, 0) for a in range(x.ndim)], mode="reflect")
        x = sum(k[i] * np.take(p, range(i, i + x.shape[axis]), axis=axis) for i in range(11))
    return x


def ssim(a, b, w):
    a, b = tone(a), tone(b)
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    ma, mb = blur(a), blur(b)
    va, vb, cov = blur(a * a) - ma * ma, blur(b * b) - mb * mb, blur(a * b) - ma * mb
    s = ((2 * ma * mb + c1) * (2 * cov + c2) / ((ma * ma + mb * mb + c1) * (va + vb + c2))).mean(-1)
    return float((s * w).sum() / max(w.sum(), 1e-9))


def masked_flip(a, b, w):
    err, _, _ = flip.evaluate(tone(b).astype(np.float32), tone(a).astype(np.float32), "LDR", applyMagma=False, computeMeanError=False)
    err = np.asarray(err, dtype=np.float64)
    if err.ndim == 3:
        err = err[..., 0]
    return float((err * w).sum() / max(w.sum(), 1e-9))


def main():
    rows = []
    with tempfile.TemporaryDirectory() as t:
        t = pathlib.Path(t)
        for env in ENVS:
            full = MAPS / f"{env}.exr"
            for shape in SHAPES:
                views = trace_views(BIN, shape, full, [0] + ANGLES, f"{SIZE[0]}x{SIZE[1]}", t, extra=["--elevation", str(ELEVATION)])
                for name, flags in RUNS:
                    d = pathlib.Path(tempfile.mkdtemp(dir=t))
                    cmd = [BIN / "tnvs", t / "photo.exr", "--mask", t / "mask.png", "--env", full, "--exposure", "1", "--angles", "-9:9:3", "--size", f"{SIZE[0]}x{SIZE[1]}", "-o", d / "%03d.exr", "-q", "--json"] + flags
                    summary = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
                    obj, bg, ss, fl = [], [], [], []
                    for a in ANGLES:
                        ours, _ = read(d / f"{(a + 9) // 3:03d}.exr")
                        truth, tm = views[a]
                        free = 1.0 - dilate((tm > 0.002).astype(np.float64), 3)
                        bg.append(psnr(ours, truth, free))
                        obj.append(psnr(ours, truth, tm))
                        ss.append(ssim(ours, truth, tm))
                        fl.append(masked_flip(ours, truth, tm))
                    row = (env, shape.split(":")[0], name, summary["model"]["name"], summary["elevation"]["degrees"], np.mean(obj), np.mean(ss), np.mean(fl), np.mean(bg))
                    rows.append(row)
                    print(f"{row[0]} {row[1]} {row[2]}: {row[3]}, elevation {row[4]:.2f}, object {row[5]:.2f} dB SSIM {row[6]:.3f} FLIP {row[7]:.3f}, background {row[8]:.2f} dB", flush=True)
    print(f"\n{len(rows) // len(RUNS)} cases, the camera {ELEVATION}° above, views ±6° and ±9°\n")
    print("| shape | run | takes | elevation (mean, range) | object PSNR | SSIM | FLIP | background PSNR |\n|---|---|---|---|---|---|---|---|")
    for shape in [s.split(":")[0] for s in SHAPES] + ["all"]:
        for name, _ in RUNS:
            sel = [r for r in rows if r[2] == name and shape in ("all", r[1])]
            takes = {}
            for r in sel:
                takes[r[3]] = takes.get(r[3], 0) + 1
            el = [r[4] for r in sel]
            print(f"| {shape} | {name} | {', '.join(f'{k} {v}' for k, v in sorted(takes.items()))} | {np.mean(el):.2f} ({min(el):.2f} to {max(el):.2f}) | {np.mean([r[5] for r in sel]):.2f} | {np.mean([r[6] for r in sel]):.3f} | {np.mean([r[7] for r in sel]):.3f} | {np.mean([r[8] for r in sel]):.2f} |")


if __name__ == "__main__":
    main()
