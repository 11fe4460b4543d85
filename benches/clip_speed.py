"""The filter's speed and footprint (issue "The `tnvs` filter", "Speed and footprint"):
wall time, time to first frame and peak RSS of `tnvs` making a 480×360 GIF from the repository's
fixture photo on the embedded models, median of N runs, for `--bounces 2` (the default) and
`--s2-step 0` (the S2 decoder at every angle, as when issue "Layered scene model" was filed),
`--bounces all` (the appearance network, issue "beyond two bounces") and `--bounces layers`
(the layered S1's layers traced, issue "Layered scene model": its wall time over
`--s2-step 0`'s, same run, is that issue's clip bar, ≤ 1.5; also measured over interleaved
pairs of clips, which the machine's drift does not bias); the same for a 361-frame
clip (memory must not grow with the number of frames); the release binary's size.

    cargo build --profile dist --bin tnvs && python3 benches/clip_speed.py [RUNS] [BINARY]

BINARY defaults to the shipped build, target/dist/tnvs (`[profile.dist]` in Cargo.toml: fat LTO,
panics abort), else target/release/tnvs.

Uses only the Python standard library (resource.getrusage of the children for peak RSS).
"""

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = next((p for p in (os.path.join(REPO, "target", d, "tnvs") for d in ("dist", "release")) if os.path.exists(p)), "")


def run_once(angles, out_dir, extra=()):
    out = os.path.join(out_dir, "clip.gif")
    if os.path.exists(out):
        os.remove(out)
    cmd = [BIN, os.path.join(REPO, "tests/fixtures/bottle.png"), "--mask", os.path.join(REPO, "tests/fixtures/bottle_mask.png"),
           "--size", "480x360", "--angles", angles, "-o", out, "--json", "-q", *extra]
    t = time.perf_counter()
    # A fresh child each run, so ru_maxrss of RUSAGE_CHILDREN after it is its peak (the max
    # over children so far: runs go from small to large, see main).
    p = subprocess.run(cmd, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t
    summary = json.loads(p.stdout)
    return wall, summary


def peak_rss_mb(angles, out_dir, extra=()):
    """Peak RSS of one run, measured in a fresh Python child so earlier runs do not count."""
    code = (
        "import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, capture_output=True); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    out = os.path.join(out_dir, "rss.gif")
    if os.path.exists(out):
        os.remove(out)
    cmd = [BIN, os.path.join(REPO, "tests/fixtures/bottle.png"), "--mask", os.path.join(REPO, "tests/fixtures/bottle_mask.png"),
           "--size", "480x360", "--angles", angles, "-o", out, "-q", *extra]
    kb = int(subprocess.run([sys.executable, "-c", code, *cmd], capture_output=True, text=True, check=True).stdout)
    return kb / 1024


def main():
    global BIN
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    if len(sys.argv) > 2:
        BIN = os.path.abspath(sys.argv[2])
    if not os.path.exists(BIN):
        sys.exit("clip_speed.py: no tnvs binary; run `cargo build --profile dist --bin tnvs` first")
    print(f"binary: {os.path.relpath(BIN, REPO)}")
    medians = {}
    with tempfile.TemporaryDirectory() as d:
        for label, extra in (("GIF, built-in encoder (default)", ()), ("GIF, ffmpeg palettegen/paletteuse (--ffmpeg-gif)", ("--ffmpeg-gif",)),
                             ("GIF, built-in encoder, --s2-step 0", ("--s2-step", "0")),
                             ("GIF, built-in encoder, --bounces all", ("--bounces", "all")),
                             ("GIF, built-in encoder, --bounces layers", ("--bounces", "layers"))):
            walls, firsts, stages = [], [], []
            for _ in range(runs):
                w, s = run_once("-9:9:1", d, extra)
                walls.append(w)
                firsts.append(s["seconds"]["first_frame"])
                stages.append(s["seconds"])
            med = {k: statistics.median(st[k] for st in stages) for k in stages[0]}
            medians[label] = statistics.median(walls)
            print(f"19 frames 480×360, {label}: wall median {statistics.median(walls):.3f} s "
                  f"(min {min(walls):.3f}, max {max(walls):.3f}, {runs} runs); first frame {statistics.median(firsts):.3f} s; "
                  f"stages (median s): " + ", ".join(f"{k} {v:.3f}" for k, v in med.items()))
        base, layered = medians["GIF, built-in encoder (default)"], medians["GIF, built-in encoder, --bounces layers"]
        every = medians["GIF, built-in encoder, --s2-step 0"]
        # Issue 13's bar is against the `--bounces 2` clip of when it was filed, which decoded
        # every angle: `--s2-step 0` today (issue "Speed" made the default decode key angles).
        print(f"--bounces layers / --bounces 2 --s2-step 0 wall time (medians, this run): {layered / every:.2f}; "
              f"/ --bounces 2 (key angles, the default): {layered / base:.2f}")
        # The same ratio from interleaved pairs (one clip of each, back to back): this shared
        # machine's speed drifts by ±15 % over a minute, which the blocks above take into the
        # ratio and the pairs do not.
        ratios = []
        for _ in range(2 * runs):
            w2, _ = run_once("-9:9:1", d, ("--s2-step", "0"))
            wl, _ = run_once("-9:9:1", d, ("--bounces", "layers"))
            ratios.append(wl / w2)
        print(f"--bounces layers / --bounces 2 --s2-step 0 wall time, {2 * runs} interleaved pairs: median {statistics.median(ratios):.2f} "
              f"(min {min(ratios):.2f}, max {max(ratios):.2f})")
        for frames, angles in ((19, "-9:9:1"), (361, "-9:9:0.05")):
            print(f"peak RSS, {frames} frames 480×360 GIF (built-in encoder): {peak_rss_mb(angles, d):.1f} MB")
        for frames, angles in ((19, "-9:9:1"), (361, "-9:9:0.05")):
            print(f"peak RSS, {frames} frames 480×360 GIF, --bounces all: {peak_rss_mb(angles, d, ('--bounces', 'all')):.1f} MB")
        for frames, angles in ((19, "-9:9:1"), (361, "-9:9:0.05")):
            print(f"peak RSS, {frames} frames 480×360 GIF, --bounces layers: {peak_rss_mb(angles, d, ('--bounces', 'layers')):.1f} MB")
    print(f"binary size: {os.path.getsize(BIN) / 1e6:.1f} MB ({os.path.getsize(BIN)} bytes, {os.path.relpath(BIN, REPO)})")


if __name__ == "__main__":
    main()
