"""The speed-against-error plot of `benches/README.md` (`benches/speed_vs_error.png`), from the
JSON the measuring scripts write, nothing typed in:

* error axis — `models/train/evaluate.py --limit 30 --json …` on the test split:
  `target/size_{96,128,160}.json` (PyTorch at each network input size, `--size S`) and
  `target/variant_{int8w,int8}.json` (`--onnx models/VARIANT`, onnxruntime on the shipped files);
* speed axis — tract under the network part of a 19-frame clip (S1 + S2 encoder + 19 S2
  decoder calls, ms): `target/size_speed.json` (`research/examples/size_speed.rs`, 2 threads) for the
  sizes, `target/peers.json` (`benches/peers.py`, tract column, 2 threads) for the variants.

    .venv-train/bin/python benches/plot_report.py

Prints the table it plots as markdown.
"""

import json
import os
import statistics

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
T = os.path.join(REPO, "target")
ANGLES = range(-9, 10)


def errors(path):
    m = json.load(open(path))["mean"]
    return {
        "tn1": statistics.mean(m[f"tn1_{a}"] for a in ANGLES),
        "tn2": statistics.mean(m[f"tn2_{a}"] for a in ANGLES),
        "psnr": statistics.mean(m[f"full_ours_psnr_mask_{a}"] for a in ANGLES if a),
        "psnr_tb": statistics.mean(m[f"tb_ours_psnr_mask_{a}"] for a in (-3, -2, -1, 1, 2, 3)),
        "copy": statistics.mean(m[f"full_copy_psnr_mask_{a}"] for a in ANGLES if a),
    }


def clip_ms(s1, enc, dec):
    return s1 + enc + 19 * dec


def main():
    pts = []
    sizes = json.load(open(os.path.join(T, "size_speed.json")))["rows"]
    for r in sizes:
        if r["variant"] != "int8w":
            continue
        e = errors(os.path.join(T, f"size_{r['size']}.json"))
        pts.append(dict(label=f"int8w @ {r['size']}²", kind="size", run="research/examples/size_speed.rs", ms=clip_ms(r["s1_ms"], r["enc_ms"], r["dec_ms"]), **e))
    peers = json.load(open(os.path.join(T, "peers.json")))
    for v in ("f32", "int8w", "int8"):
        ms = {row["model"]: row["tract_ms"] for row in peers["rows"] if row["variant"] == v and row["threads"] == 2}
        src = os.path.join(T, "size_128.json") if v == "f32" else os.path.join(T, f"variant_{v}.json")
        e = errors(src)
        pts.append(dict(label=f"{v} @ 128²", kind="variant", run="benches/peers.py", ms=clip_ms(ms["s1"], ms["enc"], ms["dec"]), **e))
    print("| configuration | timed by (one run each) | tract ms, 19-frame clip's networks (2 threads) | tN1 ° | tN2 ° | masked PSNR vs full path, dB (copy) | masked PSNR vs two-bounce ±1–3°, dB |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for p in pts:
        print(f"| {p['label']} | `{p['run']}` | {p['ms']:.0f} | {p['tn1']:.2f} | {p['tn2']:.2f} | {p['psnr']:.2f} ({p['copy']:.2f}) | {p['psnr_tb']:.2f} |")
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for i, p in enumerate(pts):
        mk = "o" if p["kind"] == "size" else "s"
        dy = 3 + 9 * (i % 2)  # f32 and int8w at 128² nearly coincide: stagger their labels
        ax[0].scatter(p["ms"], p["tn1"], marker=mk, color="C0")
        ax[0].scatter(p["ms"], p["tn2"], marker=mk, color="C1")
        ax[0].annotate(p["label"], (p["ms"], p["tn2"]), fontsize=7, xytext=(3, dy), textcoords="offset points")
        ax[1].scatter(p["ms"], p["psnr_tb"], marker=mk, color="C2")
        ax[1].annotate(p["label"], (p["ms"], p["psnr_tb"]), fontsize=7, xytext=(3, dy), textcoords="offset points")
    ax[0].set_xlabel("tract, networks of a 19-frame clip (ms, 2 threads)")
    ax[0].set_ylabel("angular error, ° (tN1 blue, tN2 orange; −9…9°)")
    ax[1].set_xlabel("tract, networks of a 19-frame clip (ms, 2 threads)")
    ax[1].set_ylabel("masked PSNR vs two-bounce, ±1–3° (dB)")
    ax[0].set_title("normals error (lower is better)")
    ax[1].set_title("image error (higher is better)")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("Speed against error: circles = network input sizes (int8w; timed by research/examples/size_speed.rs),\n"
                 "squares = model variants at 128² (timed by benches/peers.py); error on 30 test objects", fontsize=9)
    fig.tight_layout()
    out = os.path.join(REPO, "benches", "speed_vs_error.png")
    fig.savefig(out, dpi=110)
    print(f"wrote {os.path.relpath(out, REPO)}")


if __name__ == "__main__":
    main()
