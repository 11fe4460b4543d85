#!/usr/bin/env python3
"""The photo as the environment where it saw it (issue "Real photos", item 1), measured: glass
objects traced by `tnvs-synth render` in a map (the truth, 16 samples in every pixel) at the
source view and at ±9°; the source view is the photo. `tnvs` then makes the ±9° frames given
the full map or the map box-reduced 4× each way (512×256 → 128×64), with and without the
photo standing in for the map (`--no-photo-env`). Printed: masked PSNR of the background
(pixels the truth's mask leaves free, 3 px away from the object) and of the object, against
the truth, tone-mapped as `src/metrics.rs` does (clamp to [0, 1], sRGB).

    pip install OpenEXR numpy pillow
    cargo build --release
    python3 benches/photo_env.py [target/release] [assets/envmaps]
"""
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

from truth import dilate, psnr, read, write_rgb, trace_views

BIN = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "target/release")
MAPS = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else "assets/envmaps")
SHAPES = ["tumbler:231510814551816", "wineglass:186218884525523", "vase:242640541856395", "bottle:189257444400499"]
ENVS = ["lobby", "park", "studio"]
SIZE = (320, 240)
ANGLES = [-9, 9]


def main():
    rows = []
    with tempfile.TemporaryDirectory() as t:
        t = pathlib.Path(t)
        for env in ENVS:
            full = MAPS / f"{env}.exr"
            rgb, _ = read(full)
            h, w, _ = rgb.shape
            coarse = t / f"{env}_coarse.exr"
            write_rgb(coarse, rgb.reshape(h // 4, 4, w // 4, 4, 3).mean((1, 3)))
            for shape in SHAPES:
                views = trace_views(BIN, shape, full, [0] + ANGLES, f"{SIZE[0]}x{SIZE[1]}", t)
                for given, name in [(full, "full"), (coarse, "128x64")]:
                    for flag in [[], ["--no-photo-env"]]:
                        d = pathlib.Path(tempfile.mkdtemp(dir=t))
                        cmd = [BIN / "tnvs", t / "photo.exr", "--mask", t / "mask.png", "--env", given, "--exposure", "1", "--angles", "-9:9:18", "--size", f"{SIZE[0]}x{SIZE[1]}", "-o", d / "%03d.exr", "-q"] + flag
                        subprocess.run(cmd, check=True)
                        bg, obj = [], []
                        for k, a in enumerate(ANGLES):
                            ours, _ = read(d / f"{k:03d}.exr")
                            truth, tm = views[a]
                            free = 1.0 - dilate((tm > 0.002).astype(np.float64), 3)
                            bg.append(psnr(ours, truth, free))
                            obj.append(psnr(ours, truth, tm))
                        rows.append((env, shape.split(":")[0], name, "off" if flag else "on", np.mean(bg), np.mean(obj)))
                        print(*rows[-1][:4], f"{rows[-1][4]:.2f} {rows[-1][5]:.2f}", flush=True)
    print("\n| map given | photo as environment | background dB at ±9° | object dB at ±9° | cases |\n|---|---|---|---|---|")
    for name in ["full", "128x64"]:
        for on in ["on", "off"]:
            sel = [r for r in rows if r[2] == name and r[3] == on]
            print(f"| {name} | {on} | {np.mean([r[4] for r in sel]):.2f} | {np.mean([r[5] for r in sel]):.2f} | {len(sel)} |")


if __name__ == "__main__":
    main()
