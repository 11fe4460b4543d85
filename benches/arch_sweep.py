"""Network designs against tract's gap to onnxruntime (issue "Speed against error": "if tract
is more than 1.5× slower than onnxruntime on the default models … change the network design or
the graph so that it is not"). Each candidate design of S1 / S2 encoder / S2 decoder is built
with seeded random weights (speed does not depend on the values; these graphs are test
fixtures, never shipped), exported f32 like `models/train/export.py` does to
`target/arch-models/NAME/f32/`, and timed in one run, one thread each:

* onnxruntime (CPU provider, `intra_op_num_threads` = 1, all graph optimisations): median of
  `--runs` calls after a warm-up, interleaved over the designs, `--rounds` times;
* tract: `target/release/examples/size_speed target/arch-models --variants f32 --threads 1`
  (the same loader as the binary's: static input facts, `into_optimized`, one plan).

Designs (`nets.ARCHS` plus two built here):

| name | what |
|---|---|
| `full` | the shipped design: 3×3 convolutions, widths 16/32/64/96/128 from 128² down |
| `s2d` | space-to-depth stem (2×2 stride-2 convolution), widths 32/64/96/128/128 from 64² down |
| `s2d48`, `s2d64` | the stem with 48 or 64 channels at 64² |
| `sep-full`, `sep-s2d` | every 3×3 block as 1×1 expand (2×) → 3×3 depthwise → 1×1 project |
| `pw-s2d` | the stem, then only 1×1 convolutions within a scale and 2×2 stride-2 ones between |

    cargo build --release -p tnvs-research --example size_speed
    .venv-train/bin/python benches/arch_sweep.py [--runs 20] [--rounds 3] [--json target/arch_sweep.json]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np
import onnxruntime as ort
import torch
import torch.nn as nn

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "models", "train"))
import export  # noqa: E402
import nets  # noqa: E402

ROOT = os.path.join(REPO, "target", "arch-models")
GRAPHS = ("s1", "s2_encoder", "s2_decoder")


def separable_block(cin, cout, stride=1):
    """MobileNet-style stand-in for `nets.conv_block`: 1×1 to 2× channels, 3×3 depthwise, 1×1."""
    mid = max(cin, cout) * 2
    return nn.Sequential(
        nn.Conv2d(cin, mid, 1, bias=False), nn.BatchNorm2d(mid), nn.ReLU(inplace=True),
        nn.Conv2d(mid, mid, 3, stride=stride, padding=1, groups=mid, bias=False), nn.BatchNorm2d(mid), nn.ReLU(inplace=True),
        nn.Conv2d(mid, cout, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
    )


def pointwise_block(cin, cout, stride=1):
    """Spatial mixing only by the resolution changes: 1×1 convolutions at a scale, 2×2
    stride-2 convolutions between scales (no overlapping windows, nothing to pad)."""
    k = 2 if stride == 2 else 1
    return nn.Sequential(nn.Conv2d(cin, cout, k, stride=stride, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


DESIGNS = {
    "full": ("full", None),
    "s2d": ("s2d", None),
    "s2d48": ({"widths": (48, 64, 96, 128, 128), "stem": True}, None),
    "s2d64": ({"widths": (64, 64, 96, 128, 128), "stem": True}, None),
    "sep-full": ("full", separable_block),
    "sep-s2d": ("s2d", separable_block),
    "pw-s2d": ("s2d", pointwise_block),
}


def build(name):
    """Exports design `name` (random weights) and returns its ORT feeds per graph and FLOPs."""
    arch, block = DESIGNS[name]
    if isinstance(arch, dict):
        nets.ARCHS[name] = arch
        arch = name
    saved = nets.conv_block
    if block is not None:
        nets.conv_block = block
    try:
        torch.manual_seed(0)
        s1, enc = nets.S1(arch=arch).eval(), nets.S2Encoder(arch=arch).eval()
        dec = export.S2DecoderGraph(nets.S2Decoder(arch=arch)).eval()
    finally:
        nets.conv_block = saved
    image, mask, normals = export.fixed_inputs()
    dtheta = torch.tensor([4.0])
    with torch.no_grad():
        skips = enc(normals, mask)
    out = os.path.join(ROOT, name, "f32")
    os.makedirs(out, exist_ok=True)
    export.export(s1, (image, mask), os.path.join(out, "s1.onnx"), ["image", "mask"], ["normals"])
    export.export(enc, (normals, mask), os.path.join(out, "s2_encoder.onnx"), ["normals", "mask"], export.SKIPS)
    export.export(dec, (*skips, dtheta), os.path.join(out, "s2_decoder.onnx"), export.SKIPS + ["dtheta"], ["normals", "mask"])
    gflop = [nets.flops(s1, image, mask) / 1e9, nets.flops(enc, normals, mask) / 1e9, nets.flops(dec, *skips, dtheta) / 1e9]
    feeds = [
        {"image": image.numpy(), "mask": mask.numpy()},
        {"normals": normals.numpy(), "mask": mask.numpy()},
        {**{k: v.numpy() for k, v in zip(export.SKIPS, skips)}, "dtheta": dtheta.numpy()},
    ]
    return out, feeds, gflop


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    so = ort.SessionOptions()
    so.intra_op_num_threads, so.inter_op_num_threads = 1, 1
    built = {}
    for name in DESIGNS:
        out, feeds, gflop = build(name)
        sessions = [ort.InferenceSession(os.path.join(out, g + ".onnx"), so, providers=["CPUExecutionProvider"]) for g in GRAPHS]
        built[name] = (sessions, feeds, gflop)
    ort_ms = {name: [[] for _ in GRAPHS] for name in DESIGNS}
    for _ in range(args.rounds):
        for name, (sessions, feeds, _) in built.items():
            for k, (sess, feed) in enumerate(zip(sessions, feeds)):
                sess.run(None, feed)
                ts = []
                for _ in range(args.runs):
                    t = time.perf_counter()
                    sess.run(None, feed)
                    ts.append((time.perf_counter() - t) * 1e3)
                ort_ms[name][k].append(statistics.median(ts))
    tract_bin = os.path.join(REPO, "target", "release", "examples", "size_speed")
    res = subprocess.run([tract_bin, ROOT, "--variants", "f32", "--threads", "1", "--runs", str(args.runs * args.rounds), "--json"],
                         check=True, capture_output=True, text=True)
    tract = {r["label"]: [r["s1_ms"], r["enc_ms"], r["dec_ms"]] for r in json.loads(res.stdout)["rows"]}
    rows = []
    print(f"one thread; onnxruntime {ort.__version__}: median of {args.runs} calls, median over {args.rounds} rounds; "
          f"tract: median of {args.runs * args.rounds} interleaved rounds\n")
    print("| design | graph | GFLOP | tract ms | ORT ms | tract/ORT |\n|---|---|---:|---:|---:|---:|")
    for name, (_, _, gflop) in built.items():
        for k, g in enumerate(GRAPHS):
            o = statistics.median(ort_ms[name][k])
            t = tract[name][k]
            rows.append({"design": name, "graph": g, "gflop": gflop[k], "tract_ms": t, "ort_ms": o, "ratio": t / o})
            print(f"| {name} | {g} | {gflop[k]:.3f} | {t:.1f} | {o:.1f} | {t / o:.2f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "runs": args.runs, "rounds": args.rounds}, f, indent=1)


if __name__ == "__main__":
    main()
