"""Exports trained weights to the ONNX files the `tnvs` binary embeds (docs/design.md "Networks: the I/O contract"), in three
numeric variants, and writes the fixed-input reference outputs the Rust tract test compares
against.

    .venv-train/bin/python models/train/export.py                       # models/weights/{s1,s2}.pt
    .venv-train/bin/python models/train/export.py --random --out tests/fixtures/models
    .venv-train/bin/python models/train/export.py --size 96 --out target/size-models/96 --variants f32,int8w

Graphs (opset 17, static shapes, batch 1, S = nets.SIZE, or `--size`: the nets are fully
convolutional, so other sizes (multiples of 16) are for speed/error studies only; the `tnvs`
binary checks S = 128):

| file | inputs | outputs |
|---|---|---|
| `s1.onnx` | `image` [1,3,S,S] linear RGB ≥ 0, `mask` [1,1,S,S] in [0,1] | `normals` [1,6,S,S]: N1 xyz, N2 xyz, unit, source camera space |
| `s2_encoder.onnx` | `normals` [1,6,S,S], `mask` [1,1,S,S] | `skip0`…`skip4` (16@S, 32@S/2, 64@S/4, 96@S/8, 128@S/16) |
| `s2_decoder.onnx` | `skip0`…`skip4`, `dtheta` [1] degrees (target − source orbit angle) | `normals` [1,6,S,S] tN1, tN2; `mask` [1,1,S,S] coverage in [0,1] |
| `appearance.onnx` | `copy` [1,3,S,S], `bg` [1,3,S,S] linear RGB, `mask` [1,1,S,S], `dtheta` [1] degrees | `residual` [1,3,S,S] linear RGB (target ≈ copy + residual) |
| `s1l.onnx` | `image` [1,3,S,S], `mask` [1,1,S,S], `prior` [1,6,S,S]: the balloon's N1/N2 of the mask (`prior.prior_n1n2`, `src/layers/prior.rs`), or [1,12,S,S] for a network trained with `--revolution`: then also the surface of revolution's N1/N2 of the mask seen along the crop's rays (`prior.revolution_n1n2`) | `exist` [1,K,S,S] logits (layer k exists where > 0; the count is the leading layers that exist), `depth` [1,K,S,S] distance from the eye along the crop pixel's ray (world units, increasing in k), `normal` [1,3K,S,S] layer k's outward unit normal at channels 3k…3k+2, source camera space; K = 6 |

`appearance.onnx` (`nets.Appearance`, `--bounces all`) comes from `--app` (default
`models/checkpoints/app.pt`), `s1l.onnx` (`layers.S1Layers` with the prior, `--bounces layers`)
from `--s1l` (default `models/checkpoints/s1lw.pt`, the embedded layered S1); without its file each is skipped with a
note. Neither has a full-int8 variant.

Variants, each in its own folder under `--out`: `f32/` (BatchNorm folded into the convolutions);
`int8w/` (every convolution weight stored as per-output-channel int8 with a `DequantizeLinear`
on the constant: 4× smaller, folded back to f32 when tract loads it; the layered S1's head
stays f32, `F32_HEAD`); `int8/` (int8
convolutions, QOperator `QLinearConv`, by onnxruntime's static quantizer calibrated on training
crops; the other ops stay f32 because tract has no QOperator versions of them).
`--random` exports seeded random weights instead of trained ones: test fixtures only, so named.

`reference/` beside them holds the PyTorch outputs of the f32 graphs' weights on `fixed_inputs()`,
computed in float64 (`in_float64`) and rounded once to f32.
"""

import argparse
import json
import os
import sys

import numpy as np
import onnx
import torch
from onnx import helper, numpy_helper

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import nets  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
OPSET = 17
SKIPS = [f"skip{k}" for k in range(5)]


class S2DecoderGraph(torch.nn.Module):
    """The decoder with the view code inside the graph, so Rust passes the angle itself."""

    def __init__(self, dec: nets.S2Decoder):
        super().__init__()
        self.dec = dec

    def forward(self, s0, s1, s2, s3, s4, dtheta):
        return self.dec(s0, s1, s2, s3, s4, nets.view_code(dtheta))


class AppearanceGraph(torch.nn.Module):
    """The appearance network with the view code inside the graph (Rust passes Δθ itself)."""

    def __init__(self, app: nets.Appearance):
        super().__init__()
        self.app = app

    def forward(self, copy, bg, mask, dtheta):
        return self.app(copy, bg, mask, nets.view_code(dtheta))


class S1LayersGraph(torch.nn.Module):
    """The layered S1 with its normals as one [1, 3K, S, S] tensor (layer-major, xyz)."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, image, mask, prior):
        exist, depth, normals = self.net(image, mask, prior)
        return exist, depth, normals.reshape(normals.shape[0], -1, *normals.shape[3:])


# The window of `fixed_rays` (src/infer/fixed.rs FIXED_FRAME, FIXED_WINDOW): the S×S crop at
# (64, 32) of the source camera's 256×192 frame, one crop pixel per frame pixel.
FIXED_FRAME = (256, 192)
FIXED_WINDOW = (64.0, 32.0)


def fixed_rays(s=nets.SIZE):
    """[S, S, 3] camera-space pixel rays of the fixed inputs' crop (`FixedInputs::rays`)."""
    import twin  # noqa: PLC0415

    return twin.camera_rays(*FIXED_FRAME, x0=FIXED_WINDOW[0], y0=FIXED_WINDOW[1], scale=1.0, out_width=s, out_height=s)


def s1l_prior(mask, rays, revolution):
    """The layered S1's `prior` input for a [1, 1, S, S] mask seen along `rays` [S, S, 3]
    (what Rust computes itself): the balloon's N1/N2, with `revolution` then the surface of
    revolution's (`layers.prior_input`)."""
    import layers  # noqa: PLC0415 (scipy only where the layered S1 is exported)

    return layers.prior_input(mask, rays[None], revolution)


def in_float64(graph, *inputs):
    """`graph` on `inputs` computed in float64 and rounded once to float32: the reference
    `tests/models.rs` holds tract's f32 graph to. An f32 PyTorch reference would carry PyTorch's
    own rounding, so the test would measure the sum of two libraries' errors against the bar
    rather than tract's alone (the widened s1lw: 1.07e-4 against f32 PyTorch). The inputs are
    the f32 tensors tract is fed, widened exactly; the weights are the f32 ones exported."""
    import copy  # noqa: PLC0415

    out = copy.deepcopy(graph).double()(*(x.double() for x in inputs))
    return tuple(o.float() for o in out) if isinstance(out, tuple) else out.float()


def appearance_inputs(image, mask):
    """The appearance graph's fixed inputs from `fixed_inputs()`' image and mask (the Rust test
    makes the same): background bg = 0.5·image + 0.1, copy = mask·image + (1 − mask)·bg."""
    bg = 0.5 * image + 0.1
    return mask * image + (1 - mask) * bg, bg


def fixed_inputs(s=nets.SIZE):
    """Deterministic inputs defined in closed form (computed in f64, rounded to f32), so the
    Rust test (`tests/models.rs`) makes the same ones without a file: pixel (i, j) (column,
    row) of S×S, x = −1 + 2i/(S−1), y = −1 + 2j/(S−1); mask = [x² + y² < 0.6];
    image_c = (0.25 + 0.2·(1 + sin(0.11 i + 0.07 j + 1.3 c)))·(0.5 + 0.5|x|);
    N1 = unit(x, −y, z), N2 = unit(−x, y, z) with z = √max(1 − x² − y², 0.05), zero off the mask."""
    j, i = np.meshgrid(np.arange(s, dtype=np.float64), np.arange(s, dtype=np.float64), indexing="ij")
    x, y = -1 + 2 * i / (s - 1), -1 + 2 * j / (s - 1)
    mask = (x * x + y * y < 0.6).astype(np.float64)
    image = np.stack([(0.25 + 0.2 * (1 + np.sin(0.11 * i + 0.07 * j + 1.3 * c))) * (0.5 + 0.5 * np.abs(x)) for c in range(3)])
    z = np.sqrt(np.maximum(1 - x * x - y * y, 0.05))
    unit = lambda v: v / np.sqrt((v * v).sum(0, keepdims=True))  # noqa: E731
    n = np.concatenate([unit(np.stack([x, -y, z])), unit(np.stack([-x, y, z]))]) * mask
    t = lambda a: torch.from_numpy(a.astype(np.float32))[None]  # noqa: E731
    return t(image), t(mask[None]), t(n)


def export(model, args, path, input_names, output_names):
    model.eval()
    torch.onnx.export(model, args, path, opset_version=OPSET, input_names=input_names, output_names=output_names,
                      do_constant_folding=True)
    m = onnx.load(path)
    onnx.checker.check_model(m)
    ops = sorted({n.op_type for n in m.graph.node})
    if "BatchNormalization" in ops:
        raise SystemExit(f"{path}: BatchNormalization was not folded")
    return ops


# The graphs whose last convolution (the head) keeps f32 weights in `int8w/`: the layered S1's
# head turns 16 features into every layer's depth, and its int8 rounding alone moved the
# depths by 5.4e-3 on average (the whole graph's: 7.0e-3; `tests/models.rs` allows 5e-3) for
# 20 KB saved.
F32_HEAD = ("s1l.onnx",)


def int8_weights(src: str, dst: str, f32_head: bool = False):
    """Conv/ConvTranspose weights → int8 per output channel + DequantizeLinear (f32 compute);
    with `f32_head` the graph's last convolution keeps its f32 weights."""
    m = onnx.load(src)
    inits = {i.name: i for i in m.graph.initializer}
    convs = [n for n in m.graph.node if n.op_type in ("Conv", "ConvTranspose") and n.input[1] in inits]
    keep = {convs[-1].input[1]} if f32_head and convs else set()
    new_nodes = []
    for node in m.graph.node:
        if node.op_type in ("Conv", "ConvTranspose") and node.input[1] in inits and node.input[1] not in keep:
            name = node.input[1]
            w = numpy_helper.to_array(inits[name]).astype(np.float32)
            axis = 0 if node.op_type == "Conv" else 1
            red = tuple(k for k in range(w.ndim) if k != axis)
            scale = np.maximum(np.abs(w).max(axis=red), 1e-12) / 127.0
            shape = [1] * w.ndim
            shape[axis] = -1
            q = np.clip(np.round(w / scale.reshape(shape)), -127, 127).astype(np.int8)
            m.graph.initializer.remove(inits[name])
            m.graph.initializer.extend([
                numpy_helper.from_array(q, name + "_q"),
                numpy_helper.from_array(scale.astype(np.float32), name + "_scale"),
                numpy_helper.from_array(np.zeros_like(scale, dtype=np.int8), name + "_zp"),
            ])
            new_nodes.append(helper.make_node("DequantizeLinear", [name + "_q", name + "_scale", name + "_zp"], [name], axis=axis))
        new_nodes.append(node)
    del m.graph.node[:]
    m.graph.node.extend(new_nodes)
    onnx.checker.check_model(m)
    onnx.save(m, dst)


def int8_full(src: str, dst: str, feeds: list):
    """Static QOperator quantization (QLinearConv), calibrated on `feeds`."""
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    class Reader(CalibrationDataReader):
        def __init__(self):
            self.it = iter(feeds)

        def get_next(self):
            return next(self.it, None)

    pre = dst + ".pre.onnx"
    quant_pre_process(src, pre, skip_symbolic_shape=True)
    # Convolutions only: onnxruntime's QOperator versions of Mul/Add/Concat/Sigmoid/Gemm are
    # com.microsoft ops that tract does not implement (it then cannot load the graph at all).
    quantize_static(pre, dst, Reader(), quant_format=QuantFormat.QOperator, per_channel=True,
                    weight_type=QuantType.QInt8, activation_type=QuantType.QUInt8, op_types_to_quantize=["Conv"])
    os.remove(pre)


def calibration_feeds(s1, enc, n=16):
    """Inputs for int8 calibration: real training crops when the dataset is there."""
    feeds = {"s1": [], "enc": [], "dec": []}
    try:
        import data

        ds = data.Dataset(os.path.join(REPO, "assets", "dataset"), "train")
        sampler = data.Sampler(ds, seed=99)
        samples = [sampler.s1_batch(1) for _ in range(n)]
    except (AssertionError, FileNotFoundError):
        samples = [fixed_inputs()[:2] + (None,)]
    with torch.no_grad():
        for k, (img, mask, _) in enumerate(samples):
            feeds["s1"].append({"image": img.numpy(), "mask": mask.numpy()})
            normals = s1(img, mask)
            feeds["enc"].append({"normals": normals.numpy(), "mask": mask.numpy()})
            skips = enc(normals, mask)
            d = {name: t.numpy() for name, t in zip(SKIPS, skips)}
            d["dtheta"] = np.array([float(k % 19) - 9.0], dtype=np.float32)
            feeds["dec"].append(d)
    return feeds


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--s1", default=os.path.join(REPO, "models", "checkpoints", "s1.pt"))
    ap.add_argument("--s2", default=os.path.join(REPO, "models", "checkpoints", "s2.pt"))
    ap.add_argument("--app", default=os.path.join(REPO, "models", "checkpoints", "app.pt"),
                    help="appearance network checkpoint (skipped with a note when absent)")
    ap.add_argument("--s1l", default=os.path.join(REPO, "models", "checkpoints", "s1lw.pt"),
                    help="layered S1 checkpoint (skipped with a note when absent)")
    ap.add_argument("--out", default=os.path.join(REPO, "models"))
    ap.add_argument("--random", action="store_true", help="seeded random weights (test fixtures)")
    ap.add_argument("--no-texture", action="store_true")
    ap.add_argument("--variants", default="f32,int8w,int8")
    ap.add_argument("--size", type=int, default=nets.SIZE, help="network input size S (multiple of 16)")
    args = ap.parse_args()

    torch.manual_seed(0)
    s1 = nets.S1(texture=not args.no_texture)
    enc, dec = nets.S2Encoder(), nets.S2Decoder()
    app = nets.Appearance()
    import layers  # noqa: PLC0415

    s1l = layers.S1Layers(prior=True)
    if args.random:
        # The trained head starts at zero; a random fixture must not give a zero residual.
        torch.nn.init.normal_(app.decoder.head.weight, std=0.02)
        torch.nn.init.normal_(app.decoder.head.bias, std=0.02)
        # Non-trivial BatchNorm statistics, so the folding is exercised.
        torch.nn.init.normal_(s1l.decoder.head.weight, std=0.02)
        for mod in (s1, enc, dec, app, s1l):
            for m in mod.modules():
                if isinstance(m, torch.nn.BatchNorm2d):
                    m.running_mean.uniform_(-0.1, 0.1)
                    m.running_var.uniform_(0.5, 1.5)
                if isinstance(m, torch.nn.Linear):
                    torch.nn.init.normal_(m.weight, std=0.05)
    else:
        st1 = nets.load_state(args.s1)
        s1.load_state_dict({k.removeprefix("s1."): v for k, v in st1.items()})
        st2 = nets.load_state(args.s2)
        enc.load_state_dict({k.removeprefix("enc."): v for k, v in st2.items() if k.startswith("enc.")})
        dec.load_state_dict({k.removeprefix("dec."): v for k, v in st2.items() if k.startswith("dec.")})
        if os.path.exists(args.app):
            app.load_state_dict({k.removeprefix("app."): v for k, v in nets.load_state(args.app).items()})
        else:
            print(f"{args.app}: absent, no appearance.onnx exported", file=sys.stderr)
            app = None
        if os.path.exists(args.s1l):
            state = nets.load_state(args.s1l)
            s1l = layers.S1Layers(prior=True, arch=layers.arch_of(state), thin_gate=layers.has_thin_gate(state),
                                  revolution=layers.has_revolution(state), prior_mix=layers.has_prior_mix(state))
            s1l.load_state_dict(state)
        else:
            print(f"{args.s1l}: absent, no s1l.onnx exported", file=sys.stderr)
            s1l = None
    for m in (s1, enc, dec) + ((app,) if app is not None else ()) + ((s1l,) if s1l is not None else ()):
        m.eval()
    s1lg = S1LayersGraph(s1l).eval() if s1l is not None else None
    decg = S2DecoderGraph(dec).eval()
    appg = AppearanceGraph(app).eval() if app is not None else None

    assert args.size % 16 == 0, f"--size {args.size}: must be a multiple of 16"
    variants = args.variants.split(",")
    # int8 calibration samples training crops at nets.SIZE: no other size for that variant.
    assert args.size == nets.SIZE or "int8" not in variants, "--size: only the f32 and int8w variants"
    image, mask, normals = fixed_inputs(args.size)
    dtheta = torch.tensor([4.0])
    with torch.no_grad():
        skips = enc(normals, mask)
        dn, dm = in_float64(decg, *skips, dtheta)
        ref = {"s1_normals": in_float64(s1, image, mask), "dec_normals": dn, "dec_mask": dm}
        if appg is not None:
            copy, bg = appearance_inputs(image, mask)
            ref["app_residual"] = in_float64(appg, copy, bg, mask, dtheta)
        if s1lg is not None:
            rays = fixed_rays()
            prior_in = s1l_prior(mask, rays, s1l.revolution)
            ref["s1l_rays"] = rays
            ref["s1l_prior"] = prior_in
            ref["s1l_exist"], ref["s1l_depth"], ref["s1l_normal"] = in_float64(s1lg, image, mask, prior_in)
    # Raw little-endian f32 (shapes in index.json): what tests/models.rs compares tract against.
    rdir = os.path.join(args.out, "reference")
    os.makedirs(rdir, exist_ok=True)
    index = {}
    for k, v in ref.items():
        v.numpy().astype("<f4").tofile(os.path.join(rdir, f"{k}.f32"))
        index[k] = list(v.shape)
    index["dtheta_deg"] = float(dtheta[0])
    with open(os.path.join(rdir, "index.json"), "w") as f:
        json.dump(index, f, indent=1)

    f32 = os.path.join(args.out, "f32")
    os.makedirs(f32, exist_ok=True)
    ops = {}
    ops["s1"] = export(s1, (image, mask), os.path.join(f32, "s1.onnx"), ["image", "mask"], ["normals"])
    ops["enc"] = export(enc, (normals, mask), os.path.join(f32, "s2_encoder.onnx"), ["normals", "mask"], SKIPS)
    ops["dec"] = export(decg, (*skips, dtheta), os.path.join(f32, "s2_decoder.onnx"), SKIPS + ["dtheta"], ["normals", "mask"])
    if appg is not None:
        ops["app"] = export(appg, (copy, bg, mask, dtheta), os.path.join(f32, "appearance.onnx"), ["copy", "bg", "mask", "dtheta"], ["residual"])
    if s1lg is not None:
        ops["s1l"] = export(s1lg, (image, mask, prior_in), os.path.join(f32, "s1l.onnx"), ["image", "mask", "prior"], ["exist", "depth", "normal"])
    np.savez(os.path.join(args.out, "reference.npz"), **ref)
    for k, v in ops.items():
        print(f"{k}: ops {', '.join(v)}")
    names = ["s1.onnx", "s2_encoder.onnx", "s2_decoder.onnx"]
    extra = (["appearance.onnx"] if appg is not None else []) + (["s1l.onnx"] if s1lg is not None else [])
    if "int8w" in variants:
        d = os.path.join(args.out, "int8w")
        os.makedirs(d, exist_ok=True)
        for n in names + extra:
            int8_weights(os.path.join(f32, n), os.path.join(d, n), f32_head=n in F32_HEAD)
    if "int8" in variants:
        d = os.path.join(args.out, "int8")
        os.makedirs(d, exist_ok=True)
        feeds = calibration_feeds(s1, enc)
        for n, key in zip(names, ["s1", "enc", "dec"]):
            int8_full(os.path.join(f32, n), os.path.join(d, n), feeds[key])
    for v in variants:
        for n in names + (extra if v != "int8" else []):
            p = os.path.join(args.out, v, n)
            print(f"{os.path.relpath(p, REPO)}: {os.path.getsize(p) / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
