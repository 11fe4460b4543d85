"""How far each f32 computation of the layered S1 is from the float64 reference `export.py`
writes (`export.in_float64`) on the fixed inputs: PyTorch in f32 with BatchNorm unfolded, the
BatchNorm folded into the convolutions in f32 then run in float64, and onnxruntime on an
exported `f32/s1l.onnx` (tract's own figure is `tests/models.rs`'s). Max |Δ| per output.

    .venv-train/bin/python models/train/export.py --s1l models/checkpoints/s1lw.pt --variants f32 --out /tmp/exp
    OMP_NUM_THREADS=2 .venv-train/bin/python models/train/experiments/reference_error.py --ckpt models/checkpoints/s1lw.pt --onnx /tmp/exp/f32/s1l.onnx
"""

import argparse
import copy
import os
import sys

import torch
from torch.nn.utils.fusion import fuse_conv_bn_eval

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # models/train/
import export  # noqa: E402
import layers  # noqa: E402


def folded(graph: torch.nn.Module) -> torch.nn.Module:
    """A copy of `graph` with every Conv2d followed by a BatchNorm2d fused into one convolution."""
    g = copy.deepcopy(graph)

    def fold(mod):
        names = list(mod._modules)
        for i, n in enumerate(names):
            m = mod._modules[n]
            nxt = mod._modules[names[i + 1]] if i + 1 < len(names) else None
            if isinstance(m, torch.nn.Conv2d) and isinstance(nxt, torch.nn.BatchNorm2d):
                mod._modules[n] = fuse_conv_bn_eval(m, nxt)
                mod._modules[names[i + 1]] = torch.nn.Identity()
            elif m is not None:
                fold(m)

    fold(g)
    return g


@torch.no_grad()
def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ckpt", required=True)
    ap.add_argument("--onnx", default=None, help="an exported f32/s1l.onnx of the same checkpoint (onnxruntime's row)")
    a = ap.parse_args()
    net, _ = layers.from_checkpoint(a.ckpt)
    g = export.S1LayersGraph(net).eval()
    image, mask, _ = export.fixed_inputs()
    prior = export.s1l_prior(mask, export.fixed_rays(), net.revolution)
    ref = export.in_float64(g, image, mask, prior)
    rows = {"PyTorch f32, BatchNorm unfolded": g(image, mask, prior),
            "BatchNorm folded in f32, then float64": export.in_float64(folded(g), image, mask, prior)}
    if a.onnx:
        import onnxruntime as ort  # noqa: PLC0415

        sess = ort.InferenceSession(a.onnx, providers=["CPUExecutionProvider"])
        out = sess.run(None, {"image": image.numpy(), "mask": mask.numpy(), "prior": prior.numpy()})
        rows[f"onnxruntime f32 ({a.onnx})"] = tuple(torch.from_numpy(o) for o in out)
    print(f"largest |logit| {float(ref[0].abs().max()):.1f}")
    print("| computed by | exist logits | depth | normal |\n|---|---|---|---|")
    for name, out in rows.items():
        print(f"| {name} | " + " | ".join(f"{float((o - r).abs().max()):.2e}" for o, r in zip(out, ref)) + " |")


if __name__ == "__main__":
    main()
