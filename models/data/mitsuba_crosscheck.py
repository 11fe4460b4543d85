#!/usr/bin/env python3
"""Cross-check tnvs-synth's full-path images against an independent renderer, Mitsuba 3.

    python3 -m venv .venv-mitsuba && .venv-mitsuba/bin/pip install mitsuba numpy
    cargo build --release && python3 models/data/fetch_assets.py
    .venv-mitsuba/bin/python models/data/mitsuba_crosscheck.py [--spp 256] [--size 128x96]

For each scene (a shape, an environment map, a view angle) it renders the view with
`tnvs-synth render` (deterministic Fresnel splitting) and with Mitsuba's `path` integrator on
the same mesh (exported by `tnvs-synth mesh`), the same sanitised map (negative/NaN texels set
to 0, as tnvs does), the same camera (docs/design.md "Frames", "Camera": eye 3·(sin θ, 0, cos θ), horizontal fov
63.4149°) and dielectric (IoR 1.4723), and prints the masked PSNR (tone-mapped, exposure so
the map's mean is 0.18) of the two, beside Mitsuba against Mitsuba with another seed — the
Monte Carlo noise floor. Mitsuba is noisy and tnvs-synth is not, so the first figure is
bounded by the second.
"""
import argparse
import pathlib
import subprocess
import tempfile

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")

SCENES = [("sphere", "apartment.exr", 0.0), ("li:3", "city.exr", 3.0), ("wineglass:2", "studio.exr", 0.0),
          ("torus:1", "lobby.exr", -6.0), ("bottle:5", "venice.exr", 9.0), ("box:2", "forest.exr", 0.0)]


def srgb(x):
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def masked_psnr(a, b, mask):
    d = (srgb(a) - srgb(b)) ** 2
    w = mask[..., None] * np.ones_like(d)
    mse = (d * w).sum() / max(w.sum(), 1e-12)
    return 10 * np.log10(1.0 / mse) if mse > 0 else float("inf")


def layers(path):
    bmp = mi.Bitmap(str(path))
    return {name: np.array(b, copy=False) for name, b in bmp.split()}


def sanitised_env(src, dst):
    img = np.array(mi.Bitmap(str(src)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False), copy=True)
    img = np.nan_to_num(img, nan=0.0, posinf=0.0, neginf=0.0)
    img[img < 0] = 0.0
    mi.Bitmap(img).write(str(dst))
    return img.mean()


def mitsuba_render(shape_ply, env, theta, w, h, spp, seed):
    t = np.radians(theta)
    eye = [3 * np.sin(t), 0.0, 3 * np.cos(t)]
    shape = ({"type": "sphere", "center": [0, 0, 0], "radius": 1.0} if shape_ply is None
             else {"type": "ply", "filename": str(shape_ply), "face_normals": False})
    shape["bsdf"] = {"type": "dielectric", "int_ior": 1.4723, "ext_ior": 1.0}
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 40, "rr_depth": 1000},
        "sensor": {
            "type": "perspective", "fov": 63.4149, "fov_axis": "x",
            "to_world": mi.ScalarTransform4f().look_at(origin=eye, target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": {"type": "box"}, "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": spp, "seed": seed},
        },
        "object": shape,
        "env": {"type": "envmap", "filename": str(env)},
    })
    return np.array(mi.render(scene, spp=spp, seed=seed), copy=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--synth", default="target/release/tnvs-synth")
    ap.add_argument("--envs", default="assets/envmaps", type=pathlib.Path)
    ap.add_argument("--spp", default=256, type=int)
    ap.add_argument("--size", default="128x96")
    args = ap.parse_args()
    w, h = map(int, args.size.split("x"))
    print(f"| scene | masked PSNR tnvs-synth vs Mitsuba ({args.spp} spp) | Mitsuba vs Mitsuba, other seed (noise floor) |")
    print("|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for shape, env_name, theta in SCENES:
            env = tmp / f"clean_{env_name}"
            mean = sanitised_env(args.envs / env_name, env)
            ply = None
            if shape != "sphere":
                ply = tmp / (shape.replace(":", "_") + ".ply")
                subprocess.run([args.synth, "mesh", "--shape", shape, "-o", str(ply)], check=True)
            ours = tmp / (shape.replace(":", "_") + ".exr")
            subprocess.run([args.synth, "render", "--shape", shape, "--env", str(env), "--angle", str(theta),
                            "--size", args.size, "--spp", "16", "--aa-everywhere", "--depth", "40", "-o", str(ours)],
                           check=True, stderr=subprocess.DEVNULL)
            lay = layers(ours)
            rgb = np.stack([lay["R"].reshape(h, w), lay["G"].reshape(h, w), lay["B"].reshape(h, w)], -1) if "R" in lay else None
            if rgb is None:  # Mitsuba groups R G B into one layer named after the default channel set
                key = [k for k in lay if lay[k].ndim == 3 and lay[k].shape[-1] >= 3][0]
                rgb = lay[key][..., :3]
            mask = (lay["mask"] if "mask" in lay else lay["mask.Y"]).reshape(h, w)
            exposure = 0.18 / max(mean, 1e-6)
            a = mitsuba_render(ply, env, theta, w, h, args.spp, seed=1)
            b = mitsuba_render(ply, env, theta, w, h, args.spp, seed=2)
            p1 = masked_psnr(exposure * rgb, exposure * a, mask)
            p2 = masked_psnr(exposure * b, exposure * a, mask)
            print(f"| {shape} in {env_name}, θ = {theta:g}° | {p1:.2f} dB | {p2:.2f} dB |", flush=True)


if __name__ == "__main__":
    main()
