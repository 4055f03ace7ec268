"""The import contract of docs/ARCHITECTURE.md, checked on the source (no import is run).

Rules:

1. ``gis`` and ``simcore`` are libraries: neither imports the other, ``app`` or ``research``;
   both may import ``phev_errors`` (their shared error base) and ``phev_numba`` (their kernel
   cache upkeep), which import none of ours.
2. One direction between the app and the reproduce study: ``app`` calls ``research``
   (``phev-planner reproduce``, ``sweep``, batch points); ``research`` never imports ``app``
   (what it needs from the app, e.g. running a plan, is passed in).
3. No import cycle between modules, lazy (an import inside a function) or not. An import
   under ``if TYPE_CHECKING:`` is for annotations only and does not count.

``python -m tests.import_contract`` prints the violations (exit 1 if any); ``scripts/check``
runs it, and tests/test_import_contract.py asserts it finds none.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("app", "gis", "simcore", "research", "phev_errors", "phev_numba")
#: package -> the packages it may import (besides itself and third-party ones)
ALLOWED = {
    "phev_errors": set(),
    "phev_numba": set(),
    "gis": {"phev_errors", "phev_numba"},
    "simcore": {"phev_errors", "phev_numba"},
    "research": {"gis", "simcore", "phev_errors"},
    "app": {"gis", "simcore", "research", "phev_errors"},
}


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules(root: Path = ROOT) -> dict[str, Path]:
    return {module_name(p, root): p for pkg in PACKAGES for p in sorted((root / pkg).rglob("*.py"))}


def _type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


class _Imports(ast.NodeVisitor):
    """Collects the project modules a module imports, skipping ``if TYPE_CHECKING`` bodies."""

    def __init__(self, mod: str, is_pkg: bool, known: dict[str, Path]):
        self.mod, self.is_pkg, self.known = mod, is_pkg, known
        self.found: dict[str, int] = {}

    def add(self, name: str, line: int) -> None:
        if name.split(".")[0] in PACKAGES and name in self.known:
            self.found.setdefault(name, line)

    def visit_If(self, node: ast.If) -> None:  # noqa: N802 -- ast.NodeVisitor's naming
        if not _type_checking(node):
            self.generic_visit(node)
            return
        for other in node.orelse:
            self.visit(other)

    def visit_Import(self, node: ast.Import) -> None:  # noqa: N802
        for a in node.names:
            self.add(a.name, node.lineno)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:  # noqa: N802
        if node.level:
            base = self.mod.split(".") if self.is_pkg else self.mod.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            src = ".".join(base + ([node.module] if node.module else []))
        else:
            src = node.module or ""
        for a in node.names:
            full = f"{src}.{a.name}"
            self.add(full if full in self.known else src, node.lineno)


def imported(mod: str, path: Path, known: dict[str, Path]) -> dict[str, int]:
    """The project modules ``mod`` imports anywhere but under ``if TYPE_CHECKING`` -> line.

    ``from a.b import c`` counts as an import of ``a.b.c`` when that is a module, else of
    ``a.b``; the parent packages an import loads implicitly are not counted.
    """
    v = _Imports(mod, path.name == "__init__.py", known)
    v.visit(ast.parse(path.read_text(encoding="utf-8"), str(path)))
    return v.found


def graph(root: Path = ROOT) -> dict[str, dict[str, int]]:
    known = modules(root)
    return {
        m: {d: ln for d, ln in imported(m, p, known).items() if d != m} for m, p in known.items()
    }


def cycles(g: dict[str, dict[str, int]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for start in g:
        if start in index:
            continue
        work = [(start, iter(sorted(g[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(g[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        found.append(sorted(comp))
    return found


def violations(root: Path = ROOT) -> list[str]:
    g = graph(root)
    out = []
    for mod, deps in sorted(g.items()):
        top = mod.split(".")[0]
        for dep, line in sorted(deps.items()):
            other = dep.split(".")[0]
            if other != top and other not in ALLOWED[top]:
                out.append(f"{mod} (line {line}) imports {dep}: {top} may not import {other}")
    for comp in cycles(g):
        edges = [f"{a} -> {b}" for a in comp for b in sorted(g[a]) if b in comp]
        out.append(f"import cycle: {', '.join(edges)}")
    return out


def main() -> int:
    found = violations()
    for v in found:
        print(v)
    if not found:
        print(f"import contract: {len(modules())} modules, no violation")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
