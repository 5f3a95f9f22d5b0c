#!/usr/bin/env python3
"""Import cycles between the modules of each workspace crate: sibling modules A and B (children
of one module) where A's files name a path in B (`crate::…`, `super::…`, `self::…`, groups
included) and B's name one in A, directly or through other siblings. A cycle means neither can be read, tested or moved without the other; the
layer that depends on the other should take its results instead.

    scripts/module-cycles.py [CRATE ...]

prints each cycle and exits 1 if there is any. Test modules (`#[cfg(test)]` blocks, `tests/`)
are not counted: a test may use anything.
"""

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
CRATES = ["rig", "gains", "plant-emulator", "dbc", "fmu", "fileio"]


def code_of(path):
    """The file's text without comments and without its `#[cfg(test)] mod … { … }` blocks."""
    text = re.sub(r"//[^\n]*", "", path.read_text())
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    out, i = [], 0
    for m in re.finditer(r"#\[cfg\(test\)\]\s*(?:pub\s+)?mod\s+\w+\s*\{", text):
        if m.start() < i:
            continue
        out.append(text[i:m.start()])
        depth, j = 1, m.end()
        while j < len(text) and depth:
            depth += {"{": 1, "}": -1}.get(text[j], 0)
            j += 1
        i = j
    out.append(text[i:])
    return "".join(out)


def module_path(src, path):
    """`a/b/c.rs` → ("a", "b", "c"); `a/mod.rs` → ("a",); `lib.rs`/`main.rs` → ()."""
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] in ("mod", "lib", "main"):
        parts.pop()
    return tuple(parts)


def modules(src):
    found = set()
    for path in src.rglob("*.rs"):
        m = module_path(src, path)
        for k in range(1, len(m) + 1):
            found.add(m[:k])
    return found


def resolve(here, is_dir_module, ref):
    """The absolute module path a `crate::…`, `super::…` or `self::…` reference names, from
    the module `here` (its file a folder's `mod.rs` if `is_dir_module`)."""
    words = ref.split("::")
    if words[0] == "crate":
        return tuple(words[1:])
    base = list(here)
    # In `a/b.rs`, `super` is `a`; in `a/b/mod.rs` it is `a` too (the module is `a::b`).
    while words and words[0] in ("super", "self"):
        if words[0] == "super":
            base = base[:-1]
        words = words[1:]
    return tuple(base + words)


REF = re.compile(r"\b((?:crate|super|self)(?:::\w+)+)")
GROUP = re.compile(r"\b((?:crate|super|self)(?:::\w+)*)::\{([^}]*)\}")


def graph(crate):
    """For every module with children: its children's use of each other (an edge a → b when a
    file in a's subtree names a path in b's)."""
    src = ROOT / crate / "src"
    mods = modules(src)
    edges = {}
    for path in src.rglob("*.rs"):
        rel = path.relative_to(src)
        if "bin" in rel.parts:
            continue
        here = module_path(src, path)
        code = code_of(path)
        refs = set(REF.findall(code))
        for prefix, group in GROUP.findall(code):
            for name in re.findall(r"(?:^|,)\s*(\w+)", group):
                refs.add(f"{prefix}::{name}")
        for ref in refs:
            target = resolve(here, path.name == "mod.rs", ref)
            # The longest module prefix of the target.
            while target and target not in mods:
                target = target[:-1]
            if not target:
                continue
            # The first point where the two paths part: siblings under their common parent.
            k = 0
            while k < min(len(here), len(target)) and here[k] == target[k]:
                k += 1
            if k >= len(here) or k >= len(target):
                continue  # a module using its own ancestor or descendant
            parent = here[:k]
            a, b = here[k], target[k]
            edges.setdefault(parent, {}).setdefault(a, set()).add(b)
            edges[parent].setdefault(b, set())
    return edges


def cycles(edges):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def main():
    crates = sys.argv[1:] or CRATES
    bad = 0
    for crate in crates:
        for parent, edges in sorted(graph(crate).items()):
            where = "::".join((crate.replace("-", "_"),) + parent)
            for comp in cycles(edges):
                inner = {a: sorted(edges[a] & set(comp)) for a in comp}
                print(f"{where}: cycle among {', '.join(comp)}: "
                      + "; ".join(f"{a} uses {', '.join(b)}" for a, b in inner.items()))
                bad += 1
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
