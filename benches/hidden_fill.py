#!/usr/bin/env python3
"""The directions the object hid, filled from the photo's surroundings where the map does not
line up (issue "Real photos"), measured. Glass objects traced by `tnvs-synth render` in one map
(the truth, 16 samples in every pixel) at the source view and at ±9°; the source view is the
photo, and `tnvs` is given the map of *another* place, as a user with the wrong capture, or one
that does not line up, would give it. `--env-rotate auto` (the default) then finds no rotation
and falls back; the hidden directions come from the photo's surroundings (each row bridged,
then pull-push: `src/envmap/fill.rs`). `--env-rotate 0` takes the same map, unturned, as the user's own,
and fills them from that map, as before. Printed: masked PSNR against the truth at ±9°
(tone-mapped as `src/metrics.rs`) of the object, of the background beside it (free pixels 3 to
24 px from the object, where what it hid is revealed) and of all the background; and the
object's FLIP (PyPI `flip-evaluator`) where it is installed.

    pip install OpenEXR numpy pillow flip-evaluator
    cargo build --release
    python3 benches/hidden_fill.py [target/release] [assets/envmaps]
"""
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

from truth import dilate, psnr, read, tone, trace_views

try:
    import flip_evaluator as flip
except ImportError:
    flip = None

BIN = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "target/release")
MAPS = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else "assets/envmaps")
SHAPES = ["tumbler:231510814551816", "wineglass:186218884525523", "vase:242640541856395", "bottle:189257444400499"]
# (the truth's map, the map given)
PAIRS = [("lobby", "park"), ("park", "studio"), ("studio", "lobby")]
SIZE = (320, 240)
ANGLES = [-9, 9]
RUNS = [("auto: hidden from the photo", []), ("--env-rotate 0: hidden from the map", ["--env-rotate", "0"])]


def masked_flip(ours, truth, mask):
    if flip is None:
        return float("nan")
    f, _, _ = flip.evaluate(tone(truth).astype(np.float32), tone(ours).astype(np.float32), "LDR", applyMagma=False, computeMeanError=False)
    f = np.asarray(f).reshape(mask.shape)
    return float((f * mask).sum() / max(mask.sum(), 1e-9))


def main():
    rows = []
    with tempfile.TemporaryDirectory() as t:
        t = pathlib.Path(t)
        for truth_env, given_env in PAIRS:
            for shape in SHAPES:
                views = trace_views(BIN, shape, MAPS / f"{truth_env}.exr", [0] + ANGLES, f"{SIZE[0]}x{SIZE[1]}", t)
                for name, flag in RUNS:
                    d = pathlib.Path(tempfile.mkdtemp(dir=t))
                    cmd = [BIN / "tnvs", t / "photo.exr", "--mask", t / "mask.png", "--env", MAPS / f"{given_env}.exr", "--exposure", "1", "--angles", "-9:9:18", "--size", f"{SIZE[0]}x{SIZE[1]}", "-o", d / "%03d.exr", "-q"] + flag
                    subprocess.run(cmd, check=True)
                    obj, near, bg, fl = [], [], [], []
                    for k, a in enumerate(ANGLES):
                        ours, _ = read(d / f"{k:03d}.exr")
                        truth, tm = views[a]
                        solid = (tm > 0.002).astype(np.float64)
                        free = 1.0 - dilate(solid, 3)
                        beside = free * dilate(solid, 24)
                        obj.append(psnr(ours, truth, tm))
                        near.append(psnr(ours, truth, beside))
                        bg.append(psnr(ours, truth, free))
                        fl.append(masked_flip(ours, truth, tm))
                    rows.append((name, truth_env, given_env, shape.split(":")[0], np.mean(obj), np.mean(fl), np.mean(near), np.mean(bg)))
                    print(*rows[-1][:4], " ".join(f"{v:.3f}" for v in rows[-1][4:]), flush=True)
    print("\n| hidden directions | object dB at ±9° | object FLIP | background beside it dB | all background dB | cases |\n|---|---|---|---|---|---|")
    for name, _ in RUNS:
        sel = [r for r in rows if r[0] == name]
        m = [np.mean([r[k] for r in sel]) for k in range(4, 8)]
        print(f"| {name} | {m[0]:.2f} | {m[1]:.3f} | {m[2]:.2f} | {m[3]:.2f} | {len(sel)} |")


if __name__ == "__main__":
    main()
