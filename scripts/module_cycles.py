#!/usr/bin/env python3
"""Import circles among the library's modules (issue 13).

Reads every `src/**/*.rs` of the library (not the binary's `src/main.rs` and
`src/cli/`), collects the modules each file names through `crate::…` paths
(in `use` lines, `use crate::{a, b}` groups and inline paths) and `super::…`
paths, and looks for cycles in the resulting graph, twice:

  * between top-level modules (`energy`, `biology`, `io`, …), and
  * between file modules (`biology::layers`, `io::config`, …).

A module's `#[cfg(test)] mod … { }` blocks are left out: unit tests may use
`testkit`, which sits above every layer, and are compiled only for tests.
Exit code 0 if there is no cycle, 1 (and the cycles printed) otherwise.

    python3 scripts/module_cycles.py [SRC_DIR]
"""
import os
import re
import sys

src = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "src")
src = os.path.normpath(src)

def module_of(path):
    rel = os.path.relpath(path, src)[:-3].split(os.sep)
    if rel[-1] in ("mod", "lib"):
        rel = rel[:-1]
    return tuple(rel)

files = {}
for root, _, names in os.walk(src):
    for n in names:
        if not n.endswith(".rs"):
            continue
        p = os.path.join(root, n)
        rel = os.path.relpath(p, src)
        if rel == "main.rs" or rel.split(os.sep)[0] == "cli":
            continue  # the binary
        files[module_of(p)] = open(p, encoding="utf-8").read()

modules = set(files)

def resolve(parts):
    """The longest known module that is a prefix of `parts`."""
    for k in range(len(parts), 0, -1):
        if tuple(parts[:k]) in modules:
            return tuple(parts[:k])
    return None

def strip_comments(text):
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return "\n".join(line.split("//")[0] for line in text.splitlines())

ident = r"[A-Za-z_][A-Za-z0-9_]*"

def references(mod, text):
    text = strip_comments(text)
    refs = set()
    # crate::a::b::{c, d::e}: expand one level of braces.
    for m in re.finditer(r"crate((?:::" + ident + r")*)(::\{([^{}]*)\})?", text):
        base = [p for p in m.group(1).split("::") if p]
        if m.group(3) is not None:
            for item in m.group(3).split(","):
                item = item.strip()
                if not item:
                    continue
                tail = [p.strip() for p in item.split(" as ")[0].split("::") if p.strip()]
                tail = [p for p in tail if p != "self"]
                refs.add(resolve(base + tail))
        refs.add(resolve(base))
    # super::a::b (relative to the module's parent).
    for m in re.finditer(r"\b((?:super::)+)((?:" + ident + r"::)*" + ident + r")?", text):
        ups = m.group(1).count("super::")
        parent = list(mod[: len(mod) - ups])
        tail = [p for p in (m.group(2) or "").split("::") if p]
        refs.add(resolve(parent + tail))
    refs.discard(None)
    refs.discard(())
    refs.discard(mod)
    return refs

def strip_test_modules(text):
    """Remove `#[cfg(test)] mod name { … }` blocks (unit tests may use
    `testkit`, which sits above everything; they are not part of the layers)."""
    out, i = [], 0
    for m in re.finditer(r"#\[cfg\(test\)\]\s*(?:pub(?:\([a-z]+\))?\s+)?mod\s+" + ident + r"\s*\{", text):
        if m.start() < i:
            continue
        out.append(text[i : m.start()])
        depth, j = 1, m.end()
        while depth and j < len(text):
            depth += {"{": 1, "}": -1}.get(text[j], 0)
            j += 1
        i = j
    out.append(text[i:])
    return "".join(out)

edges = {m: set() for m in modules}
for mod, text in files.items():
    for r in references(mod, strip_test_modules(text)):
        edges[mod].add(r)

def cycles(graph):
    """Strongly connected components with more than one node (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]
    sys.setrecursionlimit(10000)
    def visit(v):
        index[v] = low[v] = counter[0]; counter[0] += 1
        stack.append(v); on.add(v)
        for w in sorted(graph.get(v, ())):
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
                out.append(sorted(comp))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out

def name(m):
    return "::".join(m) or "crate"

# A parent module (`mod.rs`) declares its children: that is not an import.
def is_child(a, b):
    return len(b) > len(a) and b[: len(a)] == a

file_graph = {a: {b for b in bs if not is_child(a, b) and not is_child(b, a)} for a, bs in edges.items()}
top_graph = {}
for a, bs in edges.items():
    for b in bs:
        if a[:1] != b[:1]:
            top_graph.setdefault(a[:1], set()).add(b[:1])

bad = False
for label, g in (("top-level modules", top_graph), ("file modules", file_graph)):
    cs = cycles(g)
    if cs:
        bad = True
        print(f"import circles among {label}:")
        for c in cs:
            print("  " + " <-> ".join(name(m) for m in c))
            for a in c:
                for b in sorted(g[a]):
                    if b in c:
                        print(f"      {name(a)} -> {name(b)}")
    else:
        print(f"no import circle among {len(g)} {label}")
sys.exit(1 if bad else 0)
