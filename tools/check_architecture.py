#!/usr/bin/env python3
"""The shape rules of src/ (docs/architecture.md): no import cycle between
files, no function over 120 lines, no file over 800 lines. Prints each
breach and exits 1 if there is one.

    python3 tools/check_architecture.py

An import is a `crate::` or `super::` path outside comments and tests; a
module's own children (`mod.rs` naming its submodules) do not count as
imports of it, a child's use of its parent does."""
import os
import re
import sys

MAX_FN, MAX_FILE = 120, 800
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")


def modules():
    mods = {}
    for d, _, files in os.walk(ROOT):
        for f in files:
            if f.endswith(".rs"):
                path = os.path.join(d, f)
                parts = os.path.relpath(path, ROOT)[:-3].split(os.sep)
                if parts[-1] == "mod":
                    parts = parts[:-1]
                mods["::".join(parts)] = path
    return mods


def resolve(mods, current, path):
    segs = path.split("::")
    if segs[0] == "crate":
        base, segs = [], segs[1:]
    else:  # super
        base, segs = (current.split("::") if current else [])[:-1], segs[1:]
        while segs and segs[0] == "super":
            base, segs = base[:-1], segs[1:]
    best = None
    for i in range(len(segs) + 1):
        m = "::".join(base + segs[:i])
        if m in mods:
            best = m
    return best


def imports(mods, m, text):
    text = re.sub(r"#\[cfg\(test\)\]\s*mod tests \{.*", "", text, flags=re.S)
    text = re.sub(r"//[^\n]*", "", text)
    paths = re.findall(r"\b((?:crate|super)(?:::\w+)+)", text)
    for prefix, names in re.findall(r"use\s+((?:crate|super)(?:::\w+)*)::\{([^}]*)\}", text):
        for name in names.split(","):
            name = name.strip().split(" ")[0].split("::")[0]
            if name and name != "self":
                paths.append(prefix + "::" + name)
    deps = set()
    for p in paths:
        r = resolve(mods, m, p)
        if r and r != m and not r.startswith(m + "::"):
            deps.add(r)
    return deps


def cycles(edges):
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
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
                found.append(sorted(comp))

    for v in list(edges):
        if v not in index:
            visit(v)
    return found


def long_functions(path, lines):
    for i, line in enumerate(lines):
        m = re.match(r"^(\s*)(pub(\([a-z]+\))? )?(const )?fn (\w+)", line)
        if not m or line.rstrip().endswith(";"):
            continue
        indent = m.group(1)
        j = i + 1
        while j < len(lines) and not re.match(rf"^{indent}\}}\s*$", lines[j]):
            j += 1
        if j - i + 1 > MAX_FN:
            yield f"{path}:{i + 1}: fn {m.group(5)} has {j - i + 1} lines (at most {MAX_FN})"


def main():
    mods = modules()
    breaches = []
    edges = {}
    for m, path in mods.items():
        text = open(path).read()
        edges[m] = imports(mods, m, text)
        lines = text.split("\n")
        rel = os.path.relpath(path, os.path.join(ROOT, ".."))
        if len(lines) > MAX_FILE:
            breaches.append(f"{rel}: {len(lines)} lines (at most {MAX_FILE})")
        breaches.extend(long_functions(rel, lines))
    for comp in cycles(edges):
        breaches.append("import cycle: " + " -> ".join(comp))
    for b in breaches:
        print(b)
    if breaches:
        sys.exit(1)
    print(f"{len(mods)} files: no import cycle, no function over {MAX_FN} lines, no file over {MAX_FILE}")


if __name__ == "__main__":
    main()
