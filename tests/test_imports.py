"""No import circle in the package, and no import that runs back up: read every ncsdf module's imports with ast
(function-local, lazy ones too), and the graph of ncsdf.* modules, and that of its parts (subpackages and
top-level modules), have no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "ncsdf"

Graph = dict[str, dict[str, int]]  # module -> {imported module: line of the first such import}


def module_files(package: Path = PACKAGE) -> dict[str, Path]:
    """Dotted name -> file of every module of the package (a package is its __init__.py)."""
    found = {}
    for path in sorted(package.rglob("*.py")):
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


def imported_names(tree: ast.Module, module: str, is_package: bool) -> list[tuple[str, int]]:
    """(absolute dotted name, line) of everything `module` imports, wherever the import statement stands:
    `from a.b import c` names a.b.c (a submodule, or a name in a.b); relative imports are made absolute."""
    here = module if is_package else module.rpartition(".")[0]
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = here.split(".")[: len(here.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            names += [(f"{base}.{alias.name}", node.lineno) for alias in node.names]
    return names


def import_graph(package: Path = PACKAGE) -> Graph:
    """Edges between the package's modules: each import resolved to the deepest module it names."""
    files = module_files(package)

    def resolve(name: str) -> str | None:
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name or None

    graph: Graph = {}
    for module, path in files.items():
        edges = graph.setdefault(module, {})
        tree = ast.parse(path.read_text(), filename=str(path))
        for name, line in imported_names(tree, module, path.name == "__init__.py"):
            target = resolve(name)
            if target is not None and target != module:
                edges.setdefault(target, line)
    return graph


def part_of(module: str) -> str:
    """A module's part of the package: its subpackage (ncsdf.eval.score -> ncsdf.eval) or itself (ncsdf.loggers)."""
    return ".".join(module.split(".")[:2])


def parts_graph(graph: Graph) -> Graph:
    """The import graph between the package's parts; an edge keeps one module-level import that makes it."""
    parts: Graph = {}
    for module, edges in graph.items():
        mine = parts.setdefault(part_of(module), {})
        for target, line in edges.items():
            if part_of(target) != part_of(module):
                mine.setdefault(part_of(target), f"{module}:{line} imports {target}")
    return parts


def find_cycle(graph: dict[str, dict]) -> list[str] | None:
    """One cycle of `graph` as [a, b, ..., a], or None: depth-first search for an edge back onto the path."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in graph.get(node, {}):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)) is not None:
                return cycle
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := visit(start)) is not None:
            return cycle
    return None


def describe(cycle: list[str], graph: dict[str, dict]) -> str:
    return "\n".join(f"  {a} -> {b}  ({graph[a][b]})" for a, b in zip(cycle, cycle[1:]))


def test_the_graph_sees_lazy_relative_and_from_package_imports(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from pkg.sub.b import thing\n")
    (pkg / "sub" / "a.py").write_text("def f():\n    from . import b\n    from .. import top\n")
    (pkg / "sub" / "b.py").write_text("import pkg.top\nthing = 1\n")
    (pkg / "top.py").write_text("from pkg import sub\nfrom pkg.sub import thing\n")
    graph = import_graph(pkg)
    assert graph["pkg.sub.a"] == {"pkg.sub.b": 2, "pkg.top": 3}
    assert graph["pkg.sub.b"] == {"pkg.top": 1} and graph["pkg.top"] == {"pkg.sub": 1}
    assert find_cycle(graph) == ["pkg.sub", "pkg.sub.b", "pkg.top", "pkg.sub"]
    assert find_cycle({"a": {"b": 1}, "b": {}}) is None


def test_no_import_cycle_between_modules():
    graph = import_graph()
    assert "ncsdf.eval.score" in graph and "ncsdf.run_dir" in graph
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle between ncsdf modules:\n" + describe(cycle, graph)


def test_no_import_runs_back_up_into_a_part_of_the_package():
    """E.g. ncsdf.eval -> ncsdf.loggers -> ncsdf.eval: a part imports a module that imports the part back."""
    parts = parts_graph(import_graph())
    cycle = find_cycle(parts)
    assert cycle is None, "import cycle between parts of ncsdf:\n" + describe(cycle, parts)
