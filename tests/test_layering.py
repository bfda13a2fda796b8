"""The house's floors, read from the import statements: a study imports the kit and below, never another study;
the kit imports no study; nothing below the studies imports one (the registry imports them only when one runs)."""

from __future__ import annotations

import ast
from pathlib import Path

import esdrl

PACKAGE = Path(esdrl.__file__).parent


def imported_modules(path: Path) -> set[str]:
    """Every ``esdrl`` module ``path`` imports (``from esdrl.x import y`` counts as ``esdrl.x`` and ``esdrl.x.y``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return {m for m in found if m == "esdrl" or m.startswith("esdrl.")}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules(sub: str = "") -> dict[str, set[str]]:
    return {module_name(p): imported_modules(p) for p in sorted((PACKAGE / sub).rglob("*.py"))}


def studies_imported(imports: set[str]) -> set[str]:
    return {m for m in imports if m.startswith("esdrl.experiments.") or m == "esdrl.experiments"}


def test_no_study_imports_another_study():
    for name, imports in modules("experiments").items():
        assert not studies_imported(imports), f"{name} imports {sorted(studies_imported(imports))}"


def test_nothing_outside_the_studies_imports_a_study():
    for name, imports in modules().items():
        if not name.startswith("esdrl.experiments"):
            assert not studies_imported(imports), f"{name} imports {sorted(studies_imported(imports))}"


def test_the_layering_test_sees_an_import_of_a_study(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from esdrl.experiments.scalar_tv import run\nimport esdrl.experiments.lebt_kv\n")
    assert studies_imported(imported_modules(bad)) == {
        "esdrl.experiments.scalar_tv",
        "esdrl.experiments.scalar_tv.run",
        "esdrl.experiments.lebt_kv",
    }
