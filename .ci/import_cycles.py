#!/usr/bin/env python3
"""Finds import cycles between the source files of each crate (`src/`, the model; `cli/src/`,
the programs), and between its folders (issue "A house"): no arrows running upwards. A file's
edges are the modules it names through `crate::a::b` or `super::x` paths (in `use` lines and
in code); each path is resolved to the deepest file that exists. The folder check collapses,
inside every folder, each child (a file or a sub-folder with everything under it) to one node,
so `layers/mesh.rs -> trace/bvh.rs` and `trace/peel.rs -> layers/mod.rs` make a cycle between
`layers` and `trace` although no two files import each other. Test modules are left out
(inline `mod tests { … }` and `tests.rs` files alike).
Prints every cycle (strongly connected group of files or folders) and exits 1 if there is one.

    python3 .ci/import_cycles.py
"""
import pathlib, re, sys

repo = pathlib.Path(__file__).resolve().parent.parent


def check(root):
    """Prints the cycles among the library files under `root`; returns how many."""
    files = {}
    for p in root.rglob("*.rs"):
        rel = p.relative_to(root).with_suffix("")
        parts = list(rel.parts)
        # Test modules are left out, inline (below) or in their own `tests.rs`.
        if parts == ["main"] or parts[0] == "bin" or parts[-1] == "tests":
            continue
        if parts[-1] in ("mod", "lib"):
            parts = parts[:-1]
        files[tuple(parts)] = p

    def resolve(path):
        """The deepest module file a path like ('encode', 'clip', 'FrameSink') names."""
        for n in range(len(path), 0, -1):
            if tuple(path[:n]) in files:
                return tuple(path[:n])
        return None

    edges = {m: set() for m in files}
    for mod, p in files.items():
        text = re.sub(r"#\[cfg\(test\)\]\s*mod tests \{.*", "", p.read_text(), flags=re.S)
        text = re.sub(r"//.*", "", text)
        # `super` is the parent module, for a `mod.rs` as for any other file.
        parent = list(mod[:-1])
        for m in re.finditer(r"\b(crate|super)((?:::\w+)+)", text):
            segs = m.group(2).split("::")[1:]
            target = resolve(([] if m.group(1) == "crate" else parent) + segs)
            # A parent module naming its own children is not an upward arrow.
            if target and target != mod and target[: len(mod)] != mod:
                edges[mod].add(target)
        # `use crate::a::{b, c}` and `use super::{a, b}` groups.
        for m in re.finditer(r"\b(crate|super)((?:::\w+)*)::\{([^}]*)\}", text):
            segs = [s for s in m.group(2).split("::") if s]
            base = [] if m.group(1) == "crate" else parent
            for item in m.group(3).split(","):
                name = item.strip().split("::")[0].split(" ")[0]
                if name and name != "self":
                    target = resolve(base + segs + [name])
                    if target and target != mod and target[: len(mod)] != mod:
                        edges[mod].add(target)

    sccs = strongly_connected(edges)
    name = lambda m: "::".join(m) or "crate"
    for comp in sccs:
        members = set(comp)
        print("cycle:", ", ".join(sorted(name(m) for m in comp)))
        for m in sorted(comp):
            for t in sorted(edges[m] & members):
                print(f"    {name(m)} -> {name(t)}")
    folder_cycles = 0
    folders = {m[:n] for m in files for n in range(len(m))}
    for folder in sorted(folders):
        # The children of `folder`: each module under it, cut to one segment past the folder.
        child = lambda m: m[: len(folder) + 1] if m[: len(folder)] == folder and len(m) > len(folder) else None
        fedges = {}
        for m, targets in edges.items():
            a = child(m)
            if a is None:
                continue
            fedges.setdefault(a, set())
            for t in targets:
                b = child(t)
                if b is not None and b != a:
                    fedges[a].add(b)
                    fedges.setdefault(b, set())
        for comp in strongly_connected(fedges):
            folder_cycles += 1
            members = set(comp)
            print(f"folder cycle in {name(folder)}:", ", ".join(sorted(name(m) for m in comp)))
            for m in sorted(comp):
                for t in sorted(fedges[m] & members):
                    why = sorted(name(f) + " -> " + name(g) for f in edges if child(f) == m for g in edges[f] if child(g) == t)
                    print(f"    {name(m)} -> {name(t)} ({'; '.join(why[:3])})")
    print(f"{root.relative_to(repo)}: {len(files)} files, {sum(len(e) for e in edges.values())} imports, "
          f"{len(sccs)} file cycle(s), {len(folders)} folders, {folder_cycles} folder cycle(s)")
    return len(sccs) + folder_cycles


def strongly_connected(edges):
    """Tarjan's strongly connected components of more than one node."""
    index, low, stack, on, sccs, counter = {}, {}, [], set(), [], [0]
    def visit(v):
        index[v] = low[v] = counter[0]; counter[0] += 1
        stack.append(v); on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w); low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop(); on.discard(w); comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(comp)
    sys.setrecursionlimit(10000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sccs


# `main.rs` and `bin/` are the binaries' roots, outside the library's module tree.
cycles = sum(check(repo / crate) for crate in ("src", "cli/src"))
sys.exit(1 if cycles else 0)
