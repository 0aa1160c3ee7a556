"""The stages import only upstream: report → estimate → align → ingest → navbase, never back.

``navbase`` (units, the error root, the Earth model, rotations, atomic files) is the ground
floor: every package may import it and it imports nothing of the project."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ORDER = ["navbase", "ingest", "align", "estimate", "report"]
#: what each package may import from the project
ALLOWED = {
    "navbase": {"navbase"},
    "ingest": {"navbase", "ingest"},
    "align": {"navbase", "ingest", "align"},
    "estimate": {"navbase", "ingest", "align", "estimate"},
    "report": {"navbase", "ingest", "align", "estimate", "report"},
    "sim": {"navbase", "ingest", "sim"},
    "fuzz": {"navbase", "ingest", "sim", "fuzz"},
    # pre-flight planning: above the stages and the simulator, below the command line
    "plan": {"navbase", "ingest", "align", "estimate", "report", "sim", "plan"},
}
PROJECT = {"navbase", *ORDER, "sim", "plan", "navcert", "fuzz"}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names & PROJECT


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_only_upstream(package: str) -> None:
    bad = {}
    for path in sorted((REPO / package).rglob("*.py")):
        extra = _imports(path) - ALLOWED[package]
        if extra:
            bad[str(path.relative_to(REPO))] = sorted(extra)
    assert not bad, f"{package} imports downstream/sideways stages: {bad}"


def test_navbase_is_the_ground_floor() -> None:
    """navbase imports nothing of the project, lazily or not (relative imports included)."""
    bad = {}
    for path in sorted((REPO / "navbase").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level > 0:
                bad[str(path.relative_to(REPO))] = ["relative import"]
        extra = _imports(path) - {"navbase"}
        if extra:
            bad[str(path.relative_to(REPO))] = sorted(extra)
    assert not bad, f"navbase must import nothing of the project: {bad}"
