"""Issue "Layered scene model", the clip's bar ("the 19-frame clip stays within 1.5× of today's
wall time"): the 19-frame 480×360 GIF of the README's fixture made by `--bounces layers`,
beside the clip the issue's "today" made — the baseline commit 3d138c1's default clip
(`--bounces 2`; the commit `benches/speed_baseline.py` builds, the last before the issues
"Layered scene model" and "Speed" were filed) — and beside today's `--bounces 2` clips (the
default, and `--s2-step 0`, which decodes S2 at every angle as the clip did then). All clips
RUNS times each, in rotating order, so each sees the same machine; prints the wall medians and
the ratios of `--bounces layers` to each.

    cargo build --profile dist -p tnvs-cli --bin tnvs --no-default-features && python3 benches/layered_clip.py [RUNS] [--new BINARY]

The baseline is built by `speed_baseline.py`'s `baseline_binary` (once, ~19 minutes) where it
is not there yet. Uses only the Python standard library.
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import speed_baseline  # noqa: E402

REPO = speed_baseline.REPO
ARGS = [speed_baseline.PHOTO, "--mask", speed_baseline.MASK, "--size", "480x360", "--angles", "-9:9:1", "-q"]


def wall(cmd):
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{cmd[0]} failed: {p.stderr}")
    return time.perf_counter() - t


def main():
    args = sys.argv[1:]
    new = next((p for p in (os.path.join(REPO, "target", d, "tnvs") for d in ("dist", "release")) if os.path.exists(p)), "")
    if "--new" in args:
        new = os.path.abspath(args[args.index("--new") + 1])
    runs = next((int(a) for a in args if a.isdigit()), 5)
    base = speed_baseline.baseline_binary(False)
    print(f"new: {os.path.relpath(new, REPO)}; baseline: {speed_baseline.BASE} ({base})")
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "clip.gif")
        clips = {
            f"{speed_baseline.BASE} --bounces 2 (the issue's today)": [base, *ARGS, "--bounces", "2", "-o", out],
            "today --bounces 2 (default)": [new, *ARGS, "--bounces", "2", "-o", out],
            "today --bounces 2 --s2-step 0": [new, *ARGS, "--bounces", "2", "--s2-step", "0", "-o", out],
            "today --bounces layers": [new, *ARGS, "--bounces", "layers", "-o", out],
        }
        walls = {k: [] for k in clips}
        names = list(clips)
        for r in range(runs):
            for k in names[r % len(names):] + names[:r % len(names)]:
                walls[k].append(wall(clips[k]))
    med = {k: statistics.median(v) for k, v in walls.items()}
    for k, v in walls.items():
        print(f"{k}: wall median {med[k]:.3f} s (min {min(v):.3f}, max {max(v):.3f}, {len(v)} runs)")
    layers = med["today --bounces layers"]
    for k in names[:3]:
        print(f"--bounces layers / {k}: {layers / med[k]:.2f}")


if __name__ == "__main__":
    main()
