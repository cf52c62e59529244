#!/usr/bin/env python3
"""No module circle in any crate: for every crate of the workspaces (a `src/lib.rs` or
`src/main.rs`), the module files and the modules each one names through `crate::` or `super::`
(in `use` items and in paths) must form no cycle. Prints every cycle found, exits 1 if any.

    tools/house/module_circles.py [ROOT]

A reference resolves to the deepest module file of its path (`crate::env::fetch::X` is
`env/fetch.rs`); `super::X` to the parent module, or to its child `X` where one exists. Test
modules (`#[cfg(test)] mod tests { … }` blocks) are not read: a test may name anything."""
import os
import re
import sys

ROOT = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", ".."))
SKIP = {"target", ".git", ".venv", ".mujoco", ".firmware", "node_modules"}


def crates(root):
    for d, dirs, files in os.walk(root):
        dirs[:] = [x for x in dirs if x not in SKIP and not x.startswith(".")]
        if os.path.basename(d) == "src" and ("lib.rs" in files or "main.rs" in files):
            yield d


def modules(src):
    """{module path tuple: file}"""
    out = {}
    for d, _, files in os.walk(src):
        for f in files:
            if not f.endswith(".rs"):
                continue
            rel = os.path.relpath(os.path.join(d, f), src)[:-3].split(os.sep)
            if rel[0] == "bin":
                continue
            if rel[-1] in ("mod", "lib", "main"):
                rel = rel[:-1]
            out[tuple(rel)] = os.path.join(d, f)
    return out


def strip_tests(text):
    """The text without `#[cfg(test)]` items (a module block or one item), comments and strings."""
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    out, i = [], 0
    for m in re.finditer(r"#\[cfg\(test\)\]", text):
        if m.start() < i:
            continue
        out.append(text[i : m.start()])
        j = text.find("{", m.end())
        semi = text.find(";", m.end())
        if j < 0 or (0 <= semi < j):
            i = semi + 1
            continue
        depth = 0
        for k in range(j, len(text)):
            depth += {"{": 1, "}": -1}.get(text[k], 0)
            if depth == 0:
                i = k + 1
                break
        else:
            i = len(text)
    out.append(text[i:])
    return "".join(out)


def paths(text, prefix):
    """Every path after `prefix::`, brace groups expanded one level (`crate::{a, b::c}`)."""
    for m in re.finditer(prefix + r"::((?:[A-Za-z_][A-Za-z0-9_]*::)*)(\{|[A-Za-z_][A-Za-z0-9_]*)", text):
        head = [s for s in m.group(1).split("::") if s]
        if m.group(2) == "{":
            depth, k = 0, m.end(2) - 1
            start = k + 1
            for k in range(m.end(2) - 1, len(text)):
                depth += {"{": 1, "}": -1}.get(text[k], 0)
                if depth == 0:
                    break
            inner, depth, part, parts = text[start:k], 0, "", []
            for ch in inner:
                depth += {"{": 1, "}": -1}.get(ch, 0)
                if ch == "," and depth == 0:
                    parts.append(part)
                    part = ""
                else:
                    part += ch
            parts.append(part)
            for p in parts:
                p = p.strip()
                if p and p != "self":
                    yield head + [s for s in re.split(r"::|\{", p)[0:1] if s]
                elif p == "self":
                    yield head
        else:
            yield head + [m.group(2)]


def resolve(path, mods):
    for n in range(len(path), 0, -1):
        if tuple(path[:n]) in mods:
            return tuple(path[:n])
    return None


def cycles(src):
    mods = modules(src)
    edges = {m: set() for m in mods}
    for m, f in mods.items():
        text = strip_tests(open(f, encoding="utf-8").read())
        for p in paths(text, r"\bcrate"):
            t = resolve(p, mods)
            if t is not None and t != m and t != ():
                edges[m].add(t)
        parent = m[:-1]
        for p in paths(text, r"(?<![A-Za-z0-9_:])super"):
            child = resolve(list(parent) + p, mods)
            t = child if child is not None and len(child) > len(parent) else parent
            if t != m and t != () and t in mods:
                edges[m].add(t)
    # Tarjan's strongly connected components.
    index, low, stack, on, out, n = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = n[0]
        n[0] += 1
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
                out.append(sorted("::".join(c) for c in comp))

    sys.setrecursionlimit(10000)
    for v in sorted(mods):
        if v not in index:
            visit(v)
    return out


found = 0
for src in sorted(crates(ROOT)):
    for c in cycles(src):
        found += 1
        print(f"module circle in {os.path.relpath(src, ROOT)}: {' <-> '.join(c)}")
checked = sum(1 for _ in crates(ROOT))
print(f"{checked} crates, {found} module circle(s)")
sys.exit(1 if found else 0)
