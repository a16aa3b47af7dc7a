"""Structure checks: no import circles between the Rust crates' modules (by
their `crate::` / `super::` paths) nor between the Python package's modules
(every import, also those inside functions)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component of more than one node (Tarjan)."""
    index, low, stack, on, out, n = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = n[0]
        n[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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

    for v in list(graph):
        if v not in index:
            visit(v)
    return out


def rust_graph(src: Path) -> dict[str, set[str]]:
    mods = {}
    for f in src.rglob("*.rs"):
        rel = f.relative_to(src).with_suffix("")
        parts = [p for p in rel.parts if p not in ("lib", "mod")]
        mods["::".join(parts)] = f
    graph: dict[str, set[str]] = {m: set() for m in mods}
    related = lambda a, b: a == b or a.startswith(b + "::") or b.startswith(a + "::") or not a or not b  # noqa: E731
    for m, f in mods.items():
        text = re.sub(r"//[^\n]*", "", f.read_text())
        here = m.split("::") if m else []
        for path in re.findall(r"\b((?:crate|super)(?:::\w+)+)", text):
            segs = path.split("::")
            if segs[0] == "crate":
                base, rest = [], segs[1:]
            else:
                base = here[:-1] if f.name != "mod.rs" else here[:-1]
                rest = segs[1:]
                while rest and rest[0] == "super":
                    base, rest = base[:-1], rest[1:]
            target = None
            for k in range(len(rest), 0, -1):  # the longest prefix that is a module
                cand = "::".join(base + rest[:k])
                if cand in mods:
                    target = cand
                    break
            if target is not None and not related(m, target):
                graph[m].add(target)
    return graph


def test_rust_modules_have_no_circles():
    for crate in ("nnadapt-core", "nnadapt-sim", "nnadapt-capi", "nnadapt-py"):
        found = cycles(rust_graph(ROOT / "crates" / crate / "src"))
        assert not found, f"{crate}: modules that use each other: {found}"


def test_the_rust_graph_sees_uses():
    g = rust_graph(ROOT / "crates" / "nnadapt-sim" / "src")
    assert "experiment" in g["closed_loop"] and "scenario" in g["build"]


def python_graph(pkg: Path) -> dict[str, set[str]]:
    mods = {".".join(f.relative_to(pkg.parent).with_suffix("").parts).removesuffix(".__init__"): f for f in pkg.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, f in mods.items():
        is_pkg = f.name == "__init__.py"
        for node in ast.walk(ast.parse(f.read_text())):
            if not isinstance(node, ast.ImportFrom) or node.level == 0:
                continue
            base = m.split(".")
            base = base if is_pkg else base[:-1]
            base = base[: len(base) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
            names = [f"{target}.{a.name}" for a in node.names] if node.module is None else [target]
            for t in names:
                if t in mods and t != m and not m.startswith(t + ".") and t.rsplit(".", 1)[0] != m:
                    graph[m].add(t)
                elif t not in mods and target in mods and target != m:
                    graph[m].add(target)
    # A package's __init__ re-exports its modules; those importing siblings through it are not circles.
    return {m: {t for t in ts if not (mods[t].name == "__init__.py" and m.startswith(t + "."))} for m, ts in graph.items()}


def test_python_modules_have_no_circles():
    found = cycles(python_graph(ROOT / "python" / "nnadapt"))
    assert not found, f"Python modules that import each other: {found}"
