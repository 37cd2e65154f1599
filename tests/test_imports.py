"""The package imports only downward: no import cycle among its modules, counting
the imports inside functions too (an AST walk of every module)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ((ROOT / "tgear", "tgear"), (ROOT / "kernels", "tgear.kernels"))


def module_graph(packages) -> dict:
    """{module: set of the package's modules it imports}, from every import statement."""
    files = {}
    for base, name in packages:
        for path in base.rglob("*.py"):
            parts = [p for p in path.relative_to(base).with_suffix("").parts if p != "__init__"]
            files[".".join([name] + parts)] = path
    graph = {}
    for mod, path in files.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            deps.update(t for t in targets if t in files and t != mod)
        graph[mod] = deps
    return graph


def cycles(graph) -> list:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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
    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_package_has_no_import_cycle():
    graph = module_graph(PACKAGES)
    assert len(graph) > 40 and "tgear.kernels.mesh" in graph
    assert cycles(graph) == []


def test_a_cycle_is_found(tmp_path):
    """The walk sees a cycle made by a function-level import, and relative imports."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import f\n")
    (pkg / "b.py").write_text("def f():\n    from . import a\n    return a\n")
    (pkg / "c.py").write_text("import pkg.a\n")
    found = cycles(module_graph([(pkg, "pkg")]))
    assert found == [["pkg.a", "pkg.b"]]


#: the layers, lowest first; a module imports only from its own layer or lower ones.
#: The kernels and their NumPy twins sit with the elements whose laws they evaluate.
LAYERS = (("tgear.version", "tgear.blas"), ("tgear.config",),
          ("tgear.elements", "tgear.kernels", "tgear.reference"), ("tgear.model",),
          ("tgear.analysis",), ("tgear.dynamics",), ("tgear.io",), ("tgear.runs",),
          ("tgear.viz",), ("tgear.bench",), ("tgear.studies",), ("tgear.app",))


def layer_of(module: str) -> int | None:
    """The rank of ``module``'s layer (None: the package's top, ``tgear``)."""
    for rank, names in enumerate(LAYERS):
        if any(module == n or module.startswith(n + ".") for n in names):
            return rank
    return None


def upward_imports(graph) -> list:
    """The imports from a lower layer to a higher one."""
    return sorted((a, b) for a, deps in graph.items() for b in deps
                  if layer_of(a) is not None and layer_of(b) is not None
                  and layer_of(b) > layer_of(a))


def test_every_module_is_in_a_layer_and_imports_only_downward():
    graph = module_graph(PACKAGES)
    assert [m for m in graph if layer_of(m) is None] == ["tgear"]
    assert upward_imports(graph) == []


def test_an_upward_import_is_found():
    graph = {"tgear.elements.mesh": {"tgear.runs.sweep"}, "tgear.runs.sweep": set()}
    assert upward_imports(graph) == [("tgear.elements.mesh", "tgear.runs.sweep")]
