"""The one-way arrows between the packages hold in the source: what each package may import of the others."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = "fatigue_auction"
# Per package, the packages of this project it must not import (ARCHITECTURE.md: twin observes -> allocators decide ->
# oracle checks; allocators and oracle know nothing of the twin or fmpy; fmus knows nothing of the twin).
FORBIDDEN = {
    "fmus": {"twin", "allocators", "oracle", "validation"},
    "allocators": {"twin", "fmus", "oracle", "validation"},
    "oracle": {"twin", "fmus", "validation"},
}


def _imports(package: str) -> dict[str, set[str]]:
    """Per module of ``package`` (dotted name), the project modules it imports (anywhere in the file)."""
    folder = Path(importlib.import_module(f"{ROOT}.{package}").__file__).parent
    out = {}
    for path in sorted(folder.glob("*.py")):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(ROOT + "."):
                names.add(node.module)
                names.update(f"{node.module}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import):
                names.update(a.name for a in node.names if a.name.startswith(ROOT + "."))
        out[f"{ROOT}.{package}.{path.stem}"] = names
    return out


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_arrow_runs_back(package):
    for module, names in _imports(package).items():
        wrong = sorted(n for n in names if n.split(".")[1] in FORBIDDEN[package])
        assert not wrong, f"{module} imports {wrong}"


def test_oracle_uses_no_private_name_of_the_allocators():
    for module, names in _imports("oracle").items():
        private = sorted(
            n
            for n in names
            if n.startswith(f"{ROOT}.allocators.") and any(part.startswith("_") for part in n.split(".")[2:])
        )
        assert not private, f"{module} imports {private}"


def test_fmu_runtime_has_no_import_cycle():
    graph = {m: {n for n in names if n in _imports("fmus")} for m, names in _imports("fmus").items()}

    def reaches(start: str, goal: str, seen: set[str]) -> bool:
        return any(n == goal or (n not in seen and reaches(n, goal, seen | {n})) for n in graph[start])

    assert f"{ROOT}.fmus.isolated" in graph[f"{ROOT}.fmus.runtime"]
    assert [m for m in graph if reaches(m, m, {m})] == []
