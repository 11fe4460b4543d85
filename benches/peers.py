"""tract against its peers (issue "Speed against error"): milliseconds per call of S1, the S2
encoder and the S2 decoder in three engines, in one run, on the same ONNX files and inputs:

* tract, the project's engine: `target/release/examples/infer_speed --json` (built here with
  `cargo build --release -p tnvs-research --example infer_speed` when missing or older than its source; `--build`
  forces the cargo call), one warm-up then `--runs` calls;
* onnxruntime (CPU provider, `intra_op_num_threads` = N, `inter_op_num_threads` = 1, sequential,
  all graph optimisations) on the same `models/{f32,int8w,int8}/*.onnx`;
* PyTorch eager, the training code's own modules (`nets.S1`, `nets.S2Encoder`, and
  `nets.S2Decoder` behind `export.S2DecoderGraph`, so the view code is inside as in the graph),
  loaded from `models/checkpoints/{s1,s2}.pt` like `evaluate.TorchNets`, f32,
  `torch.set_num_threads(N)`, `torch.inference_mode()`.

Inputs: `export.fixed_inputs()` (the closed-form inputs `src/infer/fixed.rs` makes for tract),
checked against the shapes each graph declares; the decoder gets the skips that engine's own
encoder (same variant) gives on them and Δθ = 4°, as `infer_speed` does. Each cell is the median
of `--runs` calls after `--warmup` calls; the three engines are run in turn `--rounds` times (3)
and each cell is the median over rounds. The machine may be shared: ratios are taken within one
run, and the load average before each thread count is printed and kept (with several threads a
busy machine hurts the engines whose workers spin at barriers most: PyTorch/OpenMP, onnxruntime).

onnxruntime keeps the `int8w` graphs' weight `DequantizeLinear` nodes at run time (its constant
folding leaves DequantizeLinear alone for its QDQ fusions), so it dequantizes every call and its
convolutions see non-constant weights; tract folds them at load, so its `int8w` does the `f32`
arithmetic: compare tract `int8w` with onnxruntime `f32` as well (the "vs ORT f32" column).

Work per call is counted from the f32 ONNX graph with onnx shape inference: Conv/QLinearConv,
ConvTranspose, MatMul/Gemm at 2 FLOP per multiply-add ("GFLOP"; shapes onnx shape inference
leaves open come from one onnxruntime run); the output elements of all other ops are counted
apart ("other elements", not in GFLOP/s). The peak is a 2048×2048 f32 matrix product at the same
thread count, in torch (MKL) and numpy (OpenBLAS): the best of `--runs` calls of the faster
library (medians in the JSON too); each engine's GFLOP/s is also given as a fraction of it.

    .venv-train/bin/python benches/peers.py --json target/peers.json
    .venv-train/bin/python benches/peers.py --threads 1 --runs 20 --rounds 3 --json target/peers.json
"""

import argparse
import ctypes
import glob
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np
import onnx
import onnxruntime as ort
import torch
from onnx import shape_inference

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "models", "train"))
import export  # noqa: E402
import nets  # noqa: E402

TRACT_BIN = os.path.join(REPO, "target", "release", "examples", "infer_speed")
TRACT_SRC = os.path.join(REPO, "research", "examples", "infer_speed.rs")
VARIANTS = ["f32", "int8w", "int8"]
DEFAULT_VARIANT = "int8w"
MODELS = [("s1", "s1.onnx", "S1"), ("enc", "s2_encoder.onnx", "S2 encoder"), ("dec", "s2_decoder.onnx", "S2 decoder")]
DTHETA = 4.0
PEAK_N = 2048


def times_ms(fn, warmup, runs):
    for _ in range(warmup):
        fn()
    ms = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        ms.append((time.perf_counter() - t) * 1e3)
    return ms


def timed(fn, warmup, runs):
    return statistics.median(times_ms(fn, warmup, runs))


# ---------------------------------------------------------------- work per call, from the graph


def graph_work(path):
    """{"gflop", "conv_gflop", "convt_gflop", "gemm_gflop", "other_gelem", "ops"} of one call."""
    m = shape_inference.infer_shapes(onnx.load(path))
    g = m.graph
    shapes = {}
    for vi in list(g.input) + list(g.value_info) + list(g.output):
        dims = [d.dim_value if d.HasField("dim_value") else None for d in vi.type.tensor_type.shape.dim]
        shapes[vi.name] = dims
    inits = {init.name for init in g.initializer}
    for init in g.initializer:
        shapes[init.name] = list(init.dims)
    for node in g.node:
        if node.op_type == "Constant":
            for a in node.attribute:
                if a.name == "value":
                    shapes[node.output[0]] = list(a.t.dims)

    # What onnx shape inference leaves open (the FiLM slices of the decoder go through
    # Shape/Gather), one onnxruntime run of the graph on zeros of its declared input shapes fills.
    open_ = sorted({o for n in g.node for o in n.output if o and (o not in shapes or None in shapes[o])})
    if open_:
        shapes.update(run_shapes(m, open_))

    def shape(name):
        s = shapes.get(name)
        if s is None or any(d is None for d in s):
            raise SystemExit(f"{path}: no static shape for {name!r}")
        return s

    attrs = lambda node: {a.name: onnx.helper.get_attribute_value(a) for a in node.attribute}  # noqa: E731
    work = {"conv_gflop": 0.0, "convt_gflop": 0.0, "gemm_gflop": 0.0, "other_gelem": 0.0}
    ops = {}
    for node in g.node:
        op = node.op_type
        ops[op] = ops.get(op, 0) + 1
        if op in ("Conv", "QLinearConv"):
            w = shape(node.input[3] if op == "QLinearConv" else node.input[1])  # [Cout, Cin/g, kh, kw]
            out = shape(node.output[0])
            work["conv_gflop"] += 2 * np.prod(out) * np.prod(w[1:]) / 1e9
        elif op == "ConvTranspose":
            w = shape(node.input[1])  # [Cin, Cout/g, kh, kw]
            x = shape(node.input[0])
            work["convt_gflop"] += 2 * np.prod(x) * np.prod(w[1:]) / 1e9
        elif op == "MatMul":
            a, out = shape(node.input[0]), shape(node.output[0])
            work["gemm_gflop"] += 2 * np.prod(out) * a[-1] / 1e9
        elif op == "Gemm":
            a, out = shape(node.input[0]), shape(node.output[0])
            k = a[0] if attrs(node).get("transA", 0) else a[-1]
            work["gemm_gflop"] += 2 * np.prod(out) * k / 1e9
        elif op in ("Constant", "Shape", "Unsqueeze", "Gather", "Reshape") or (
            op == "DequantizeLinear" and node.input[0] in inits
        ):
            pass  # no arithmetic, or a weight dequantisation both engines fold at load
        elif node.output[0] in shapes and all(d is not None for d in shapes[node.output[0]]):
            # Elementwise ops and reductions: one op per output element.
            work["other_gelem"] += np.prod(shapes[node.output[0]]) / 1e9
    work = {k: float(v) for k, v in work.items()}
    work["gflop"] = work["conv_gflop"] + work["convt_gflop"] + work["gemm_gflop"]
    work["ops"] = ops
    return work


def run_shapes(model, names):
    """{name: shape} of these intermediate tensors, from one onnxruntime run on zeros."""
    m = onnx.ModelProto()
    m.CopyFrom(model)
    known = {o.name for o in m.graph.output}
    for name in names:
        if name not in known:
            m.graph.output.append(onnx.helper.make_empty_tensor_value_info(name))
    o = ort.SessionOptions()
    o.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    o.intra_op_num_threads = 1
    sess = ort.InferenceSession(m.SerializeToString(), o, providers=["CPUExecutionProvider"])
    inits = {i.name for i in m.graph.initializer}
    feed = {i.name: np.zeros([d.dim_value for d in i.type.tensor_type.shape.dim], np.float32)
            for i in m.graph.input if i.name not in inits}
    outs = sess.run(names, feed)
    return {n: list(np.shape(v)) for n, v in zip(names, outs)}


def declared_inputs(path):
    m = onnx.load(path)
    inits = {i.name for i in m.graph.initializer}
    return [(i.name, [d.dim_value for d in i.type.tensor_type.shape.dim]) for i in m.graph.input if i.name not in inits]


# ---------------------------------------------------------------- peak


def openblas_set_threads():
    """numpy's bundled OpenBLAS thread setter, or None (it reads its thread count at import)."""
    libs = glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs", "libscipy_openblas*.so"))
    for lib in libs:
        try:
            dll = ctypes.CDLL(lib)
        except OSError:
            continue
        for name in ("scipy_openblas_set_num_threads64_", "openblas_set_num_threads64_", "openblas_set_num_threads"):
            if hasattr(dll, name):
                return getattr(dll, name)
    return None


def peak(threads, warmup, runs):
    n = PEAK_N
    flop = 2.0 * n**3
    rng = np.random.default_rng(0)
    a = rng.standard_normal((n, n), dtype=np.float32)
    b = rng.standard_normal((n, n), dtype=np.float32)
    out = {}
    torch.set_num_threads(threads)
    ta, tb = torch.from_numpy(a), torch.from_numpy(b)
    with torch.inference_mode():
        ms = times_ms(lambda: torch.mm(ta, tb), warmup, runs)
    out["torch_gflops"], out["torch_gflops_median"] = flop / min(ms) / 1e6, flop / statistics.median(ms) / 1e6
    setter = openblas_set_threads()
    if setter is not None:
        setter(threads)
        ms = times_ms(lambda: a @ b, warmup, runs)
        out["numpy_gflops"], out["numpy_gflops_median"] = flop / min(ms) / 1e6, flop / statistics.median(ms) / 1e6
    out["peak_gflops"] = max(out["torch_gflops"], out.get("numpy_gflops", 0.0))
    return out


# ---------------------------------------------------------------- engines


def tract(models_dir, threads, runs):
    cmd = [TRACT_BIN, models_dir, "--threads", str(threads), "--runs", str(runs), "--json"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{res.stderr}")
    out = {}
    for v, r in json.loads(res.stdout)["variants"].items():
        if "s1_ms" in r:
            out[v] = {"s1": r["s1_ms"], "enc": r["enc_ms"], "dec": r["dec_ms"], "load_s": r["load_s"]}
        else:
            out[v] = {"error": r.get("error", "absent")}
    return out


def ort_engine(models_dir, variant, threads, feeds, warmup, runs):
    o = ort.SessionOptions()
    o.intra_op_num_threads = threads
    o.inter_op_num_threads = 1
    o.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    o.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    vdir = os.path.join(models_dir, variant)
    t = time.perf_counter()
    sess = {k: ort.InferenceSession(os.path.join(vdir, f), o, providers=["CPUExecutionProvider"]) for k, f, _ in MODELS}
    out = {"load_s": time.perf_counter() - t}
    s1_in = {"image": feeds["image"], "mask": feeds["mask"]}
    enc_in = {"normals": feeds["normals"], "mask": feeds["mask"]}
    out["s1"] = timed(lambda: sess["s1"].run(None, s1_in), warmup, runs)
    out["enc"] = timed(lambda: sess["enc"].run(None, enc_in), warmup, runs)
    dec_in = {f"skip{k}": s for k, s in enumerate(sess["enc"].run(None, enc_in))}
    dec_in["dtheta"] = np.array([DTHETA], dtype=np.float32)
    out["dec"] = timed(lambda: sess["dec"].run(None, dec_in), warmup, runs)
    del sess
    return out


def torch_nets(s1_path, s2_path):
    s1 = nets.S1(texture=True).eval()
    s1.load_state_dict({k.removeprefix("s1."): v for k, v in nets.load_state(s1_path).items()})
    enc, dec = nets.S2Encoder().eval(), nets.S2Decoder().eval()
    st = nets.load_state(s2_path)
    enc.load_state_dict({k.removeprefix("enc."): v for k, v in st.items() if k.startswith("enc.")})
    dec.load_state_dict({k.removeprefix("dec."): v for k, v in st.items() if k.startswith("dec.")})
    return s1, enc, export.S2DecoderGraph(dec).eval()


def torch_engine(modules, threads, feeds, warmup, runs):
    torch.set_num_threads(threads)
    s1, enc, dec = modules
    image, mask, normals = (torch.from_numpy(feeds[k]) for k in ("image", "mask", "normals"))
    dtheta = torch.tensor([DTHETA])
    out = {}
    with torch.inference_mode():
        out["s1"] = timed(lambda: s1(image, mask), warmup, runs)
        out["enc"] = timed(lambda: enc(normals, mask), warmup, runs)
        skips = enc(normals, mask)
        out["dec"] = timed(lambda: dec(*skips, dtheta), warmup, runs)
    return out


# ---------------------------------------------------------------- main


def fmt_ms(v):
    return f"{v:.1f}" if isinstance(v, float) else "—"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", default=os.path.join(REPO, "models"), help="folder of f32/ int8w/ int8/")
    ap.add_argument("--s1", default=os.path.join(REPO, "models", "checkpoints", "s1.pt"))
    ap.add_argument("--s2", default=os.path.join(REPO, "models", "checkpoints", "s2.pt"))
    ap.add_argument("--threads", default="1,2", help="comma-separated thread counts (default 1,2)")
    ap.add_argument("--runs", type=int, default=10, help="timed calls per cell, after the warm-up (default 10)")
    ap.add_argument("--warmup", type=int, default=2, help="untimed calls first (Python engines; tract's example does 1)")
    ap.add_argument("--rounds", type=int, default=3, help="run the three engines in turn this many times; median over rounds (default 3)")
    ap.add_argument("--build", action="store_true", help="run cargo build for the tract example even when it looks fresh")
    ap.add_argument("--json", metavar="PATH", help="also write every figure here")
    args = ap.parse_args()
    threads_list = [int(t) for t in args.threads.split(",")]
    if args.runs < 10:
        print(f"note: --runs {args.runs} < 10", file=sys.stderr)

    if args.build or not os.path.exists(TRACT_BIN) or os.path.getmtime(TRACT_BIN) < os.path.getmtime(TRACT_SRC):
        print("building the tract example (cargo may wait for another build's lock)…", file=sys.stderr)
        subprocess.run(["cargo", "build", "--release", "-p", "tnvs-research", "--example", "infer_speed"], cwd=REPO, check=True)

    image, mask, normals = (t.numpy() for t in export.fixed_inputs())
    feeds = {"image": image, "mask": mask, "normals": normals}
    for v in VARIANTS:
        for key, f, _ in MODELS[:2]:
            for name, dims in declared_inputs(os.path.join(args.models, v, f)):
                if list(feeds[name].shape) != dims:
                    raise SystemExit(f"{v}/{f}: input {name} declared {dims}, fixed inputs give {list(feeds[name].shape)}")

    work = {key: graph_work(os.path.join(args.models, "f32", f)) for key, f, _ in MODELS}
    for v in VARIANTS[1:]:
        for key, f, _ in MODELS:
            w = graph_work(os.path.join(args.models, v, f))
            if abs(w["gflop"] - work[key]["gflop"]) > 1e-6 * work[key]["gflop"]:
                print(f"warning: {v}/{f} counts {w['gflop']:.4f} GFLOP, f32 {work[key]['gflop']:.4f}", file=sys.stderr)
    modules = torch_nets(args.s1, args.s2)

    report = {
        "command": " ".join([os.path.relpath(sys.executable, REPO)] + sys.argv),
        "machine": {"cpu": cpu_model(), "cores": os.cpu_count()},
        "versions": {"onnxruntime": ort.__version__, "torch": torch.__version__, "onnx": onnx.__version__,
                     "numpy": np.__version__, "tract": "tract-onnx 0.23.10 (Cargo.toml)"},
        "settings": {"runs": args.runs, "warmup_python": args.warmup, "warmup_tract": 1, "rounds": args.rounds,
                     "dtheta_deg": DTHETA, "peak": f"{PEAK_N}x{PEAK_N} f32 matmul"},
        "work": work,
        "threads": {},
        "rows": [],
    }

    for th in threads_list:
        load = os.getloadavg()
        rounds = []
        for _ in range(args.rounds):
            r = {"tract": tract(args.models, th, args.runs)}
            r["ort"] = {v: ort_engine(args.models, v, th, feeds, args.warmup, args.runs) for v in VARIANTS}
            r["torch"] = torch_engine(modules, th, feeds, args.warmup, args.runs)
            r["peak"] = peak(th, args.warmup, args.runs)
            rounds.append(r)
        med = lambda get: statistics.median(get(r) for r in rounds)  # noqa: E731
        pk = {k: med(lambda r, k=k: r["peak"][k]) for k in rounds[0]["peak"]}
        res = {"loadavg_before": list(load), "peak": pk, "tract": {}, "ort": {}, "torch": {}}
        for v in VARIANTS:
            if "error" in rounds[0]["tract"][v]:
                res["tract"][v] = rounds[0]["tract"][v]
            else:
                res["tract"][v] = {k: med(lambda r, k=k: r["tract"][v][k]) for k in ("s1", "enc", "dec", "load_s")}
            res["ort"][v] = {k: med(lambda r, k=k: r["ort"][v][k]) for k in ("s1", "enc", "dec", "load_s")}
        res["torch"]["f32"] = {k: med(lambda r, k=k: r["torch"][k]) for k in ("s1", "enc", "dec")}
        report["threads"][str(th)] = res

        peak_g = pk["peak_gflops"]
        print(f"\n### threads {th} (load average before: {load[0]:.1f}): peak {peak_g:.0f} GFLOP/s ({PEAK_N}² f32 matmul: torch {pk['torch_gflops']:.0f}"
              + (f", numpy {pk['numpy_gflops']:.0f}" if "numpy_gflops" in pk else "") + ")\n")
        print("| model | GFLOP | variant | tract ms | ORT ms | PyTorch f32 ms | tract/ORT | tract/ORT f32 | tract/PyTorch "
              "| tract GFLOP/s (% peak) | ORT GFLOP/s (% peak) | PyTorch GFLOP/s (% peak) |")
        print("|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for key, _, label in MODELS:
            gf = work[key]["gflop"]
            pt = res["torch"]["f32"][key]
            for v in VARIANTS:
                tr = res["tract"][v].get(key)
                on = res["ort"][v][key]
                rate = lambda ms: gf / ms * 1e3 if isinstance(ms, float) else None  # noqa: E731
                row = {"threads": th, "model": key, "variant": v, "gflop": gf, "tract_ms": tr, "ort_ms": on,
                       "torch_f32_ms": pt, "tract_over_ort": tr / on if tr else None,
                       "tract_over_ort_f32": tr / res["ort"]["f32"][key] if tr else None,
                       "tract_over_torch": tr / pt if tr else None}
                for eng, ms in (("tract", tr), ("ort", on), ("torch", pt)):
                    row[f"{eng}_gflops"] = rate(ms)
                    row[f"{eng}_peak_frac"] = rate(ms) / peak_g if rate(ms) else None
                report["rows"].append(row)
                cell = lambda eng: (f"{row[eng + '_gflops']:.0f} ({100 * row[eng + '_peak_frac']:.0f}%)"  # noqa: E731
                                    if row[eng + "_gflops"] else "—")
                print(f"| {label} | {gf:.3f} | {v}{' *' if v == DEFAULT_VARIANT else ''} | {fmt_ms(tr)} | {on:.1f} | {pt:.1f} "
                      f"| {row['tract_over_ort']:.2f} | {row['tract_over_ort_f32']:.2f} | {row['tract_over_torch']:.2f} "
                      f"| {cell('tract')} | {cell('ort')} | {cell('torch')} |" if tr else
                      f"| {label} | {gf:.3f} | {v} | {res['tract'][v].get('error', '—')} | {on:.1f} | {pt:.1f} | | | | | | |")
        d = [r for r in report["rows"] if r["threads"] == th and r["variant"] == DEFAULT_VARIANT and r["tract_ms"]]
        if d:
            tot_t, tot_o = sum(r["tract_ms"] for r in d), sum(r["ort_ms"] for r in d)
            tot_p = sum(r["torch_f32_ms"] for r in d)
            tot_f = sum(res["ort"]["f32"][k] for k, _, _ in MODELS)
            res["default_total"] = {"variant": DEFAULT_VARIANT, "tract_ms": tot_t, "ort_ms": tot_o, "ort_f32_ms": tot_f,
                                    "torch_f32_ms": tot_p, "tract_over_ort": tot_t / tot_o,
                                    "tract_over_ort_f32": tot_t / tot_f, "tract_over_torch": tot_t / tot_p}
            print(f"\n{DEFAULT_VARIANT} (*, shipped) S1 + encoder + one decoder call: tract {tot_t:.1f} ms, ORT {tot_o:.1f} ms "
                  f"(ORT on f32 {tot_f:.1f} ms), PyTorch f32 {tot_p:.1f} ms; tract/ORT {tot_t / tot_o:.2f}, "
                  f"tract/ORT f32 {tot_t / tot_f:.2f}, tract/PyTorch {tot_t / tot_p:.2f}")

    print("\nwork per call (f32 graphs): " + "; ".join(
        f"{label} {work[k]['gflop']:.3f} GFLOP (conv {work[k]['conv_gflop']:.3f}, convT {work[k]['convt_gflop']:.3f}, "
        f"gemm {work[k]['gemm_gflop']:.4f}) + {work[k]['other_gelem'] * 1e3:.1f} M other elements"
        for k, _, label in MODELS))
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
        print(f"wrote {args.json}")


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


if __name__ == "__main__":
    main()
