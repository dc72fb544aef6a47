"""The package's imports, read from the source: the one-way arrows between the packages, and no import circle.

The graph has an edge from a module to every module of the project it imports anywhere in its file: at module
level, inside a function (a lazy import) or for the type checker only (a circle there is still a circle of the
design). A package is the module of its ``__init__.py``.
"""

from __future__ import annotations

import ast
import importlib
from collections.abc import Iterator, Mapping
from pathlib import Path

import pytest

ROOT = "fatigue_auction"
# The architecture's folders; the build maps each onto a subpackage of ROOT, wherever the folder lies.
PACKAGES = ("fmus", "allocators", "oracle", "twin", "validation", "gym")
# Per package, the packages of this project it must not import (ARCHITECTURE.md: twin observes -> allocators decide ->
# oracle checks; allocators and oracle know nothing of the twin or fmpy; fmus knows nothing of the twin).
FORBIDDEN = {
    "fmus": {"twin", "allocators", "oracle", "validation"},
    "allocators": {"twin", "fmus", "oracle", "validation"},
    "oracle": {"twin", "fmus", "validation"},
    # The simulation does not know the environment that drives it.
    "twin": {"validation", "gym"},
    "validation": {"gym"},
}


def modules_in(package: str, folder: Path) -> dict[str, Path]:
    """Every module of ``package`` (its source in ``folder``) and of its subpackages, by dotted name."""
    out = {package: folder / "__init__.py"}
    for path in sorted(folder.glob("*.py")):
        if path.stem != "__init__":
            out[f"{package}.{path.stem}"] = path
    for sub in sorted(p for p in folder.iterdir() if (p / "__init__.py").is_file()):
        out.update(modules_in(f"{package}.{sub.name}", sub))
    return out


def project_modules() -> dict[str, Path]:
    """Every module of the installed package."""
    out = {}
    for package in (ROOT, *(f"{ROOT}.{p}" for p in PACKAGES)):
        out.update(modules_in(package, Path(importlib.import_module(package).__file__).parent))
    return out


def imports(module: str, path: Path, root: str) -> Iterator[tuple[str, tuple[str, ...]]]:
    """Every import of a module of ``root`` anywhere in ``module``'s source: ``from M import a, b`` as
    ``(M, ("a", "b"))`` (each a submodule of M or a name defined in it), ``import M`` as ``(M, ())``."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the module's package, one level up per dot after the first
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            if base == root or base.startswith(root + "."):
                yield base, tuple(a.name for a in node.names)
        elif isinstance(node, ast.Import):
            yield from ((a.name, ()) for a in node.names if a.name == root or a.name.startswith(root + "."))


def import_graph(modules: Mapping[str, Path], root: str = ROOT) -> dict[str, set[str]]:
    """Per module, the other modules of ``modules`` it imports. ``from P import x`` imports the module P.x if
    there is one, else (x is a name of P) P; the packages above an imported module, which Python loads first,
    are not edges (every module's own package would otherwise close a circle with an ``__init__`` that
    gathers its modules' names)."""
    graph = {}
    for m, path in modules.items():
        edges = set()
        for base, names in imports(m, path, root):
            if not names:  # import M
                edges.add(base)
            for x in names:
                edges.add(f"{base}.{x}" if f"{base}.{x}" in modules else base)
        graph[m] = (edges & modules.keys()) - {m}
    return graph


def circles(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """The import circles of ``graph``: each set of modules that import each other, directly or not (a strongly
    connected component of more than one module), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = [stack.pop()]
            while component[-1] != v:
                component.append(stack.pop())
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph(project_modules())


def test_the_graph_holds_every_module_the_source_imports(graph):
    modules = project_modules()
    assert {f"{ROOT}.twin.master", f"{ROOT}.twin.cell.core", f"{ROOT}.validation.cli.main"} <= set(modules)
    unknown = {(m, base) for m, path in modules.items() for base, _ in imports(m, path, ROOT) if base not in modules}
    assert not unknown, sorted(unknown)  # a folder the walk missed, or an import of nothing


def test_no_import_circle_anywhere_in_the_package(graph):
    assert circles(graph) == []


def test_the_check_finds_a_circle_through_a_lazy_or_a_type_only_import(tmp_path):
    demo = tmp_path / "demo"
    (demo / "sub").mkdir(parents=True)
    sources = {
        "__init__.py": "",
        "a.py": "from demo.b import g\n",
        "b.py": "def g():\n    from demo import a  # lazy: a circle all the same\n",
        "c.py": "import demo.a\n",  # reaches the circle, is not in it
        "sub/__init__.py": "",
        "sub/e.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .f import F\n",
        "sub/f.py": "from demo.sub.e import E\nclass F: ...\n",
    }
    for name, text in sources.items():
        (demo / name).write_text(text)
    graph = import_graph(modules_in("demo", demo), "demo")
    assert graph["demo.c"] == {"demo.a"} and graph["demo.sub.e"] == {"demo.sub.f"}
    assert circles(graph) == [["demo.a", "demo.b"], ["demo.sub.e", "demo.sub.f"]]


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_arrow_runs_back(graph, package):
    for module, names in graph.items():
        if module.startswith(f"{ROOT}.{package}.") or module == f"{ROOT}.{package}":
            wrong = sorted(n for n in names if n.split(".")[1] in FORBIDDEN[package])
            assert not wrong, f"{module} imports {wrong}"


def test_oracle_uses_no_private_name_of_the_allocators():
    for module, path in project_modules().items():
        if module.startswith(f"{ROOT}.oracle"):
            private = sorted(
                ".".join((base, *names))
                for base, names in imports(module, path, ROOT)
                if base.startswith(f"{ROOT}.allocators")
                and any(part.startswith("_") for part in (*base.split(".")[2:], *names))
            )
            assert not private, f"{module} imports {private}"


def test_the_graph_has_the_lazy_imports_too(graph):
    # The master imports the humans' FMU set-up inside the function that opens an episode.
    assert f"{ROOT}.twin.fatigue_setup" in graph[f"{ROOT}.twin.master"]
    assert f"{ROOT}.fmus.isolated" in graph[f"{ROOT}.fmus.runtime"]
