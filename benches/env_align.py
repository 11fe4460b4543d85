#!/usr/bin/env python3
"""The map lined up by itself (issue "Real photos", item 3), measured. Glass objects traced by
`tnvs-synth render` in a map (the photo at 0°, the truth at ±6°); `tnvs` is given the same map
turned by yaw 37° and pitch 5° (resampled, so that turning it back by that rotation gives the
map), with `--env-rotate auto`; printed: the rotation found (`--json` `env_rotation`) against
the truth, and the clip's masked PSNR on the object and the background against the truth, beside
the clip given the map as it was (`--env-rotate off`). Then a map that is not the photo's: what
alignment says.

    pip install OpenEXR numpy
    cargo build --release
    python3 benches/env_align.py [target/release] [assets/envmaps]
"""
import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

from truth import psnr, read, write_rgb, trace_views

BIN = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "target/release")
MAPS = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else "assets/envmaps")
SHAPES = ["tumbler:231510814551816", "vase:242640541856395", "bottle:189257444400499"]
ENVS = ["lobby", "park", "studio", "city"]
SIZE = "320x240"
TURN = (37.0, 5.0, 0.0)


def rot(yaw, pitch, roll):
    y, p, r = np.radians([yaw, pitch, roll])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    return ry @ rx @ rz


def turned(m, r):
    """The map M' with M'(e) = M(rᵀ e), so that turning M' by r (looking up M'(r d)) gives M."""
    h, w, _ = m.shape
    x, y = np.meshgrid((np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h)
    su, cu, sv, cv = np.sin(2 * np.pi * x), np.cos(2 * np.pi * x), np.sin(np.pi * y), np.cos(np.pi * y)
    e = np.stack([su * sv, cv, -cu * sv], -1)
    d = e @ r  # rᵀ e for row vectors
    u = (np.arctan2(d[..., 0], -d[..., 2]) / (2 * np.pi)) % 1.0
    v = np.arccos(np.clip(d[..., 1], -1, 1)) / np.pi
    fx, fy = u * w - 0.5, np.clip(v * h - 0.5, 0, h - 1)
    x0, y0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    ax, ay = (fx - x0)[..., None], (fy - y0)[..., None]
    x0w, x1w, y1 = x0 % w, (x0 + 1) % w, np.minimum(y0 + 1, h - 1)
    return (m[y0, x0w] * (1 - ax) + m[y0, x1w] * ax) * (1 - ay) + (m[y1, x0w] * (1 - ax) + m[y1, x1w] * ax) * ay


def clip(t, photo, mask, env, extra):
    d = pathlib.Path(tempfile.mkdtemp(dir=t))
    out = subprocess.run([BIN / "tnvs", photo, "--mask", mask, "--env", env, "--angles", "-6:6:12", "--size", SIZE, "-o", d / "%03d.exr", "-q", "--json"] + extra, check=True, capture_output=True, text=True)
    return [read(d / f"{k:03d}.exr")[0] for k in range(2)], json.loads(out.stdout)


def main():
    rows = []
    with tempfile.TemporaryDirectory() as t:
        t = pathlib.Path(t)
        for env in ENVS:
            full = MAPS / f"{env}.exr"
            m, _ = read(full)
            turned_path = t / f"{env}_turned.exr"
            write_rgb(turned_path, turned(m, rot(*TURN)))
            for shape in SHAPES:
                views = trace_views(BIN, shape, full, (0, -6, 6), SIZE, t)
                ours, js = clip(t, t / "photo.exr", t / "mask.png", turned_path, [])
                ref, _ = clip(t, t / "photo.exr", t / "mask.png", full, ["--env-rotate", "off"])
                found = js["env_rotation"].get("yaw_pitch_roll", [float("nan")] * 3)
                err = max(abs(((found[0] - TURN[0] + 180) % 360) - 180), abs(found[1] - TURN[1]), abs(found[2] - TURN[2]))
                db = lambda frames, which: np.mean([psnr(f, views[a][0], views[a][1] if which == "object" else 1 - np.clip(views[a][1] * 1e3, 0, 1)) for f, a in zip(frames, (-6, 6))])
                rows.append((env, shape.split(":")[0], found, err, db(ours, "object"), db(ref, "object"), db(ours, "background"), db(ref, "background")))
                r = rows[-1]
                print(f"{r[0]} {r[1]}: found {np.round(r[2], 2).tolist()} (off by {r[3]:.2f}°); object {r[4]:.2f} dB against {r[5]:.2f} aligned; background {r[6]:.2f} against {r[7]:.2f}", flush=True)
        # A map that is not the photo's.
        _, js = clip(t, t / "photo.exr", t / "mask.png", MAPS / "forest.exr", [])
        print("not the photo's map (forest.exr for a photo in city.exr):", json.dumps(js["env_rotation"]))
    errs = [r[3] for r in rows]
    print(f"\n{len(rows)} cases: rotation error mean {np.mean(errs):.2f}°, worst {np.max(errs):.2f}°; "
          f"object dB {np.mean([r[4] for r in rows]):.2f} against aligned {np.mean([r[5] for r in rows]):.2f} (worst gap {max(r[5] - r[4] for r in rows):.2f}); "
          f"background dB {np.mean([r[6] for r in rows]):.2f} against {np.mean([r[7] for r in rows]):.2f}")


if __name__ == "__main__":
    main()
