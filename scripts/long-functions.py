#!/usr/bin/env python3
"""Functions longer than a limit (default 100 lines, signature to closing brace) in the
workspace's Rust sources: a function a reader cannot hold at once should be split where it
would want a name. Tests, benches, examples and generated code are not counted.

    scripts/long-functions.py [--limit N] [CRATE ...]

prints one line per long function (path:line: name, N lines) and exits 1 if there is any.
"""

import argparse
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
CRATES = ["rig", "gains", "plant-emulator", "dbc"]
FN = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:const\s+)?(?:async\s+)?(?:unsafe\s+)?(?:extern\s+\"C\"\s+)?fn\s+(\w+)")


def strip(line, state):
    """The line without comments, strings and char literals (braces in them do not count);
    `state` carries an open block comment or string across lines."""
    out, i, n = [], 0, len(line)
    while i < n:
        if state["block"]:
            j = line.find("*/", i)
            if j < 0:
                return "".join(out)
            state["block"], i = False, j + 2
            continue
        if state["raw"] is not None:
            end = '"' + "#" * state["raw"]
            j = line.find(end, i)
            if j < 0:
                return "".join(out)
            state["raw"], i = None, j + len(end)
            continue
        if state["str"]:
            j = i
            while j < n and line[j] != '"':
                j += 2 if line[j] == "\\" else 1
            if j >= n:
                return "".join(out)
            state["str"], i = False, j + 1
            continue
        c = line[i]
        if line.startswith("//", i):
            break
        if line.startswith("/*", i):
            state["block"], i = True, i + 2
            continue
        m = re.match(r'b?r(#*)"', line[i:])
        if m and (i == 0 or not (line[i - 1].isalnum() or line[i - 1] == "_")):
            state["raw"], i = len(m.group(1)), i + len(m.group(0))
            continue
        if c == '"':
            state["str"], i = True, i + 1
            continue
        if c == "'":
            m = re.match(r"'(\\.|[^\\'])'|'\\u\{[0-9a-fA-F]+\}'", line[i:])
            if m:
                i += len(m.group(0))
                continue
        out.append(c)
        i += 1
    return "".join(out)


def long_functions(path, limit):
    lines = path.read_text().splitlines()
    state = {"block": False, "raw": None, "str": False}
    clean = [strip(l, state) for l in lines]
    found, skip_test_mod = [], None
    i = 0
    while i < len(clean):
        line = clean[i]
        if re.match(r"^\s*#\[cfg\(test\)\]", line):
            # The test module that follows is test code.
            depth, j, opened = 0, i + 1, False
            while j < len(clean):
                depth += clean[j].count("{") - clean[j].count("}")
                opened = opened or "{" in clean[j]
                if opened and depth <= 0:
                    break
                j += 1
            i = j + 1
            continue
        m = FN.match(line)
        if m:
            depth, j, opened = 0, i, False
            while j < len(clean):
                depth += clean[j].count("{") - clean[j].count("}")
                if "{" in clean[j]:
                    opened = True
                if not opened and clean[j].rstrip().endswith(";"):
                    break  # a declaration without a body
                if opened and depth <= 0:
                    break
                j += 1
            length = j - i + 1
            if opened and length > limit:
                found.append((i + 1, m.group(1), length))
            i += 1
            continue
        i += 1
    return found


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--limit", type=int, default=100)
    p.add_argument("crates", nargs="*", default=CRATES)
    a = p.parse_args()
    bad = 0
    for crate in a.crates:
        for path in sorted((ROOT / crate / "src").rglob("*.rs")):
            for line, name, length in long_functions(path, a.limit):
                print(f"{path.relative_to(ROOT)}:{line}: {name}, {length} lines")
                bad += 1
    if bad:
        print(f"{bad} functions over {a.limit} lines", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
