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
        here = m.split(".") if f.name == "__init__.py" else m.split(".")[:-1]
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = here[: len(here) - (node.level - 1)] if node.level else []
                target = ".".join(base + ([node.module] if node.module else []))
                candidates = [f"{target}.{a.name}" for a in node.names] + [target]
            elif isinstance(node, ast.Import):
                candidates = [a.name for a in node.names]
            else:
                continue
            for t in candidates:
                # The deepest module named; a package's __init__ only for a name it defines itself.
                while t and t not in mods:
                    t = t.rpartition(".")[0]
                if t and t != m and not (mods[t].name == "__init__.py" and m.startswith(t + ".")):
                    graph[m].add(t)
    return graph


def test_the_python_graph_sees_imports():
    g = python_graph(ROOT / "python" / "nnadapt")
    assert "nnadapt.scenario" in g["nnadapt.api"] and "nnadapt.studies.dask_runner" in g["nnadapt.studies.study"]


def test_python_modules_have_no_circles():
    found = cycles(python_graph(ROOT / "python" / "nnadapt"))
    assert not found, f"Python modules that import each other: {found}"
