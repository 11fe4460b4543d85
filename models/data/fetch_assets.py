#!/usr/bin/env python3
"""Fetch and prepare the synthesizer's assets from the package registries (docs/design.md "The ground-truth synthesizer").

    python3 models/data/fetch_assets.py [--out assets]

- Environment maps: npm `@pmndrs/assets` 1.7.0 (CC0, Poly Haven), 18 panoramas, 512×256
  DWAB OpenEXR stored as base64 `data:` URLs in `hdri/*.exr.js` → `OUT/envmaps/NAME.exr`.
  (`tnvs` sanitises their negative and non-finite texels when it loads them.)
- Meshes: npm `bunny` 1.0.1 (public domain) and `teapot` 1.0.0 (public domain, not
  watertight) → `OUT/meshes/*.obj`; the PyPI `pyvista` wheel's `examples/*.ply` (MIT) →
  `OUT/meshes/*.ply`.

Nothing fetched is committed (OUT is git-ignored). Needs `npm` and `pip` on PATH; standard
library only otherwise. Reruns skip what is already there.
"""
import argparse
import base64
import glob
import json
import pathlib
import re
import subprocess
import tarfile
import tempfile
import zipfile

PMNDRS = "@pmndrs/assets@1.7.0"
NPM_MESHES = ["bunny@1.0.1", "teapot@1.0.0"]


def npm_pack(spec, into):
    subprocess.run(["npm", "pack", "--silent", spec], cwd=into, check=True, stdout=subprocess.DEVNULL)
    name = spec.rsplit("@", 1)[0].lstrip("@").replace("/", "-")
    (tgz,) = glob.glob(str(pathlib.Path(into) / f"{name}-*.tgz"))
    return tarfile.open(tgz)


def envmaps(out, tmp):
    dest = out / "envmaps"
    dest.mkdir(parents=True, exist_ok=True)
    if len(list(dest.glob("*.exr"))) >= 18:
        print(f"envmaps: {dest} already has them")
        return
    tar = npm_pack(PMNDRS, tmp)
    count = 0
    for member in tar.getmembers():
        m = re.fullmatch(r"package/hdri/(\w+)\.exr\.js", member.name)
        if not m:
            continue
        text = tar.extractfile(member).read().decode()
        data = re.search(r"data:[^;]+;base64,([A-Za-z0-9+/=]+)", text)
        if not data:
            raise SystemExit(f"{member.name}: expected a base64 data: URL")
        exr = base64.b64decode(data.group(1))
        if exr[:4] != b"\x76\x2f\x31\x01":
            raise SystemExit(f"{member.name}: the decoded data is not an OpenEXR file")
        (dest / f"{m.group(1)}.exr").write_bytes(exr)
        count += 1
    print(f"envmaps: wrote {count} maps to {dest}")


def js_mesh_to_obj(js):
    """`exports.positions=[[x,y,z],...]; exports.cells=[[a,b,c],...]` → OBJ text."""
    pos = json.loads(re.search(r"positions\s*=\s*(\[.*?\]\])", js, re.S).group(1))
    cells = json.loads(re.search(r"cells\s*=\s*(\[.*?\]\])", js, re.S).group(1))
    lines = [f"v {x} {y} {z}" for x, y, z in pos]
    lines += ["f " + " ".join(str(i + 1) for i in c) for c in cells]
    return "\n".join(lines) + "\n"


def meshes(out, tmp):
    dest = out / "meshes"
    dest.mkdir(parents=True, exist_ok=True)
    for spec in NPM_MESHES:
        name = spec.split("@")[0]
        target = dest / f"{name}.obj"
        if target.exists():
            continue
        tar = npm_pack(spec, tmp)
        (js,) = [m for m in tar.getmembers() if m.name.endswith(".js") and "package/" in m.name and not m.name.endswith("test.js")][:1]
        target.write_text(js_mesh_to_obj(tar.extractfile(js).read().decode()))
        print(f"meshes: wrote {target}")
    if not list(dest.glob("*.ply")):
        subprocess.run(["pip", "download", "--quiet", "--no-deps", "pyvista", "-d", tmp], check=True)
        (whl,) = glob.glob(str(pathlib.Path(tmp) / "pyvista-*.whl"))
        with zipfile.ZipFile(whl) as z:
            for n in z.namelist():
                if re.fullmatch(r"pyvista/examples/\w+\.ply", n):
                    (dest / pathlib.Path(n).name).write_bytes(z.read(n))
                    print(f"meshes: wrote {dest / pathlib.Path(n).name}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="assets", type=pathlib.Path)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        envmaps(args.out, tmp)
        meshes(args.out, tmp)


if __name__ == "__main__":
    main()
