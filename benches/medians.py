#!/usr/bin/env python3
"""Print the medians of the last `cargo bench` run (criterion's estimates.json files) as a
markdown table, with each benchmark's speed-up over a baseline in the same group.

    cargo bench --bench render && python3 benches/medians.py render_480x360_full_cover scalar_reference/threads=1
"""
import json
import pathlib
import sys

root = pathlib.Path(__file__).resolve().parent.parent / "target" / "criterion"
group = sys.argv[1] if len(sys.argv) > 1 else None
baseline = sys.argv[2] if len(sys.argv) > 2 else None

rows = []
for est in sorted(root.glob("*/**/new/estimates.json")):
    bench = json.loads((est.parent / "benchmark.json").read_text())
    if group and bench["group_id"] != group:
        continue
    median_ns = json.loads(est.read_text())["median"]["point_estimate"]
    name = bench["function_id"] or ""
    if bench.get("value_str"):
        name += "/" + bench["value_str"]
    rows.append((bench["group_id"], name, median_ns))

base = {g: t for g, n, t in rows if n == baseline}
print("| group | benchmark | median (ms) |" + (f" speed-up vs {baseline} |" if baseline else ""))
print("|---|---|---|" + ("---|" if baseline else ""))
for g, n, t in rows:
    extra = f" {base[g] / t:.1f}× |" if g in base else (" |" if baseline else "")
    print(f"| {g} | {n} | {t / 1e6:.2f} |{extra}")
