#!/usr/bin/env python3
"""Counts the library's `pub` declarations, as issue 34 counted them, and those a caller can
reach: declared in a file whose every enclosing module is `pub mod`.

    python3 research/scripts/pub_items.py [REPO]      # REPO defaults to the current folder

The first figure is `grep -rE "^\\s*pub (fn|struct|enum|trait|type|const|static|mod|use)" src`
(478 at commit 14e6d3d, where the issue was filed). Files a `mod` line does not reach (a
`#[path]` module, say) are not counted by the second figure.
"""
import os
import re
import sys

root = sys.argv[1] if len(sys.argv) > 1 else "."
src = os.path.join(root, "src")
item = re.compile(r"^\s*pub (fn|struct|enum|trait|type|const|static|mod|use)\b", re.M)
module = re.compile(r"^\s*(pub(?:\([^)]*\))?\s+)?mod (\w+)\s*;", re.M)


def file_of(folder, name):
    for f in (os.path.join(folder, name + ".rs"), os.path.join(folder, name, "mod.rs")):
        if os.path.exists(f):
            return f
    return None


reachable = {}


def walk(path, public, folder):
    reachable[path] = public
    for m in module.finditer(open(path).read()):
        child = file_of(folder, m.group(2))
        if child:
            vis = (m.group(1) or "").strip()
            walk(child, public and vis == "pub", os.path.join(folder, m.group(2)))


walk(os.path.join(src, "lib.rs"), True, src)
total = sum(len(item.findall(open(os.path.join(d, f)).read()))
            for d, _, fs in os.walk(src) for f in fs if f.endswith(".rs"))
reach = sum(len(item.findall(open(f).read())) for f, pub in reachable.items() if pub)
crate = sum(len(re.findall(r"pub\(crate\)", open(os.path.join(d, f)).read()))
            for d, _, fs in os.walk(src) for f in fs if f.endswith(".rs"))
print(f"pub declarations in src/: {total}")
print(f"  in modules a caller can reach: {reach}")
print(f"pub(crate): {crate}")
internals = sum(open(os.path.join(d, f)).read().count('visibility::make(pub)')
                for d, _, fs in os.walk(src) for f in fs if f.endswith(".rs"))
print(f"  of which public with the `internals` feature (tests, benches, research/): {internals}")

# Public functions by the error they return: `tnvs::Result` (the file does not import anyhow's
# `Result`, or names `crate::Result`) or `anyhow::Result`.
typed = untyped = 0
for d, _, fs in os.walk(src):
    for f in fs:
        if not f.endswith(".rs"):
            continue
        text = open(os.path.join(d, f)).read()
        anyhow_result = bool(re.search(r"use anyhow::\{?[^;]*\bResult\b", text))
        for m in re.finditer(r"^\s*pub fn [^{;]*?->\s*([\w:]*Result)\b", text, re.M | re.S):
            r = m.group(1)
            if r in ("crate::Result", "tnvs::Result") or (r == "Result" and not anyhow_result):
                typed += 1
            elif r == "anyhow::Result" or r == "Result":
                untyped += 1
print(f"pub fns returning tnvs::Result: {typed}, anyhow::Result: {untyped}")
