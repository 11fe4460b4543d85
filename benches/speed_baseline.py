"""Issue "Speed": today's binary against the baseline's, same inputs, one run. The baseline is
commit 3d138c1 (the issue's "today"), built once into the system's temporary folder,
tnvs-baseline-COMMIT/ (a source export with its own target folder, outside this workspace so
the working tree's build is untouched; `--fresh` rebuilds it). Both binaries make the 19-frame 480×360 GIF of the README's fixture (`--bounces 2`,
built-in encoder) RUNS times each, alternating, so both see the same machine; then:

* wall time: medians, and new/baseline (the bar: ≤ 0.4);
* frames: the same clip as PNG frames from both, the PSNR of the new frames against the
  baseline's ("inf" where they are equal to the byte);
* the GIF's own PSNR against its PNG frames, for each (the bar: new ≥ baseline − 0.3 dB);
* peak RSS of the new binary for 19 and 361 frames (the bar: ≤ 80 MB), and both binaries' sizes.

    cargo build --release --bin tnvs && cargo build --release -p tnvs-research --example clip_psnr && python3 benches/speed_baseline.py [RUNS] [--fresh] [--new BINARY]

Uses only the Python standard library; image comparisons by `research/examples/clip_psnr.rs`.
"""

import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BASE = "3d138c1"
PHOTO = os.path.join(REPO, "tests/fixtures/bottle.png")
MASK = os.path.join(REPO, "tests/fixtures/bottle_mask.png")
COMMON = ["--size", "480x360", "--angles", "-9:9:1", "--bounces", "2"]


def baseline_binary(fresh):
    """The baseline's release `tnvs`, built from a `git archive` of BASE unless already there."""
    root = os.path.join(tempfile.gettempdir(), f"tnvs-baseline-{BASE}")
    binary = os.path.join(root, "target", "release", "tnvs")
    if fresh and os.path.exists(root):
        shutil.rmtree(root)
    if not os.path.exists(binary):
        src = os.path.join(root, "src")
        os.makedirs(src, exist_ok=True)
        archive = subprocess.run(["git", "-C", REPO, "archive", BASE], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", src], input=archive, check=True)
        print(f"building the baseline {BASE} (release) in {root} …", flush=True)
        env = dict(os.environ, CARGO_TARGET_DIR=os.path.join(root, "target"))
        subprocess.run(["cargo", "build", "--release", "--locked", "--bin", "tnvs", "--manifest-path", os.path.join(src, "Cargo.toml")], check=True, env=env)
    return binary


def clip(binary, out, extra=()):
    t = time.perf_counter()
    p = subprocess.run([binary, PHOTO, "--mask", MASK, *COMMON, "-o", out, "-q", *extra], capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{binary} failed: {p.stderr}")
    return time.perf_counter() - t, p.stdout


def peak_rss_mb(binary, angles, out):
    code = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, capture_output=True); "
            "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    cmd = [binary, PHOTO, "--mask", MASK, "--size", "480x360", "--angles", angles, "-o", out, "-q"]
    return int(subprocess.run([sys.executable, "-c", code, *cmd], capture_output=True, text=True, check=True).stdout) / 1024


def psnr(*args):
    tool = os.path.join(REPO, "target", "release", "examples", "clip_psnr")
    if not os.path.exists(tool):
        sys.exit("speed_baseline.py: run `cargo build --release -p tnvs-research --example clip_psnr` first")
    return json.loads(subprocess.run([tool, *args], check=True, capture_output=True, text=True).stdout)["psnr_db"]


def main():
    args = sys.argv[1:]
    fresh = "--fresh" in args
    new = os.path.join(REPO, "target", "release", "tnvs")
    if "--new" in args:
        new = os.path.abspath(args[args.index("--new") + 1])
    runs = next((int(a) for a in args if a.isdigit()), 5)
    base = baseline_binary(fresh)
    print(f"new: {os.path.relpath(new, REPO)}; baseline: {BASE} ({base})")
    with tempfile.TemporaryDirectory() as d:
        walls = {"baseline": [], "new": []}
        stages = {"baseline": [], "new": []}
        for _ in range(runs):
            for label, b in (("baseline", base), ("new", new)):
                w, out = clip(b, os.path.join(d, f"{label}.gif"), ("--json",))
                walls[label].append(w)
                stages[label].append(json.loads(out)["seconds"])
        for label in walls:
            med = {k: statistics.median(s[k] for s in stages[label]) for k in stages[label][0]}
            print(f"{label}: wall median {statistics.median(walls[label]):.3f} s (min {min(walls[label]):.3f}, max {max(walls[label]):.3f}); "
                  "stages (median s): " + ", ".join(f"{k} {v:.3f}" for k, v in med.items()))
        ratio = statistics.median(walls["new"]) / statistics.median(walls["baseline"])
        print(f"wall time new/baseline: {ratio:.3f} (bar ≤ 0.4)")
        for label, b in (("baseline", base), ("new", new)):
            os.makedirs(os.path.join(d, label))
            clip(b, os.path.join(d, label, "%03d.png"))
        print(f"frames, new against baseline (8-bit sRGB PNG): {psnr('frames', os.path.join(d, 'new'), os.path.join(d, 'baseline'))} dB")
        gb = psnr("gif", os.path.join(d, "baseline.gif"), os.path.join(d, "baseline"))
        gn = psnr("gif", os.path.join(d, "new.gif"), os.path.join(d, "new"))
        print(f"GIF against its own frames: baseline {gb} dB, new {gn} dB (bar: new ≥ baseline − 0.3)")
        for frames, angles in ((19, "-9:9:1"), (361, "-9:9:0.05")):
            print(f"peak RSS, new, {frames} frames: {peak_rss_mb(new, angles, os.path.join(d, 'rss.gif')):.1f} MB (bar ≤ 80)")
    for label, b in (("baseline", base), ("new", new)):
        print(f"binary size, {label}: {os.path.getsize(b) / 1e6:.1f} MB ({b})")


if __name__ == "__main__":
    main()
