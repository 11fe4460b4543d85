"""Two builds of `tnvs` on the same clip, alternated in one run (issue "Speed": what a build
setting costs): the README's fixture at 480×360, 19 frames, `--bounces 2`, built-in GIF; per
binary the median of N runs of the wall time and of the stages `--json` reports, and whether
the GIFs are the same bytes.

    python3 benches/dist_compare.py A B [N]
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(binary, out):
    cmd = [binary, os.path.join(REPO, "tests/fixtures/bottle.png"), "--mask", os.path.join(REPO, "tests/fixtures/bottle_mask.png"),
           "--size", "480x360", "-o", out, "--json", "-q"]
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return time.perf_counter() - t, json.loads(p.stdout)["seconds"]


def main():
    a, b = sys.argv[1], sys.argv[2]
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 7
    rows = {a: [], b: []}
    with tempfile.TemporaryDirectory() as tmp:
        outs = {a: os.path.join(tmp, "a.gif"), b: os.path.join(tmp, "b.gif")}
        for _ in range(n):
            for binary in (a, b):
                rows[binary].append(run(binary, outs[binary]))
        same = open(outs[a], "rb").read() == open(outs[b], "rb").read()
    keys = ["networks", "first_frame", "s1", "s2", "render", "encode"]
    print(f"| binary | size (bytes) | wall (median of {n}) | " + " | ".join(keys) + " |")
    print("|---|---|---|" + "---|" * len(keys))
    for binary in (a, b):
        wall = statistics.median(r[0] for r in rows[binary])
        parts = [statistics.median(r[1].get(k, 0.0) for r in rows[binary]) for k in keys]
        print(f"| {binary} | {os.path.getsize(binary)} | {wall:.3f} s | " + " | ".join(f"{p:.3f}" for p in parts) + " |")
    print(f"GIFs the same bytes: {same}")


if __name__ == "__main__":
    main()
