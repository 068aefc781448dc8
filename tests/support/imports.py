"""The import graph of the two packages, read from their source (every import statement,
inside functions too), for the layering tests."""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
#: Installed package name -> its folder in the repository.
PACKAGES = {"orbit_dataset": REPO / "orbit_dataset", "orbit_builder": REPO / "builder"}


@dataclass(frozen=True)
class ImportEdge:
    importer: str   # module name, e.g. "orbit_dataset.dataset.loading"
    target: str     # the imported module (or the package whose __init__ defines the name)
    lineno: int
    in_function: bool
    path: Path


def modules() -> dict[str, Path]:
    """Module name -> file, for every .py file of both packages."""
    out = {}
    for pkg, root in PACKAGES.items():
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([pkg, *parts])] = path
    return out


def _absolute(importer: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    parts = importer.split(".")
    keep = len(parts) - node.level + (1 if is_package else 0)
    return ".".join(parts[:keep] + ([node.module] if node.module else []))


def edges() -> list[ImportEdge]:
    """Every import of any module (internal or not) by a module of the two packages."""
    mods = modules()
    out = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        funcs = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                 for n in ast.walk(f)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _absolute(name, path.name == "__init__.py", node)
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            else:
                continue
            out += [ImportEdge(name, t, node.lineno, id(node) in funcs, path) for t in targets]
    return out


def internal_graph() -> dict[str, set[str]]:
    """Module -> the internal modules its import statements run: the imported module and
    every package above it that is not also above the importer (Python runs a package's
    ``__init__`` before any of its modules)."""
    mods = modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for e in edges():
        if e.target.split(".")[0] not in PACKAGES:
            continue
        parts = e.target.split(".")
        for k in range(1, len(parts) + 1):
            t = ".".join(parts[:k])
            if t in mods and t != e.importer and not e.importer.startswith(t + "."):
                graph[e.importer].add(t)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out
