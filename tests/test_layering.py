"""The stages import only upstream: report → estimate → align → ingest, never back."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ORDER = ["ingest", "align", "estimate", "report"]
#: what each package may import from the project
ALLOWED = {
    "ingest": {"ingest"},
    "align": {"ingest", "align"},
    "estimate": {"ingest", "align", "estimate"},
    "report": {"ingest", "align", "estimate", "report"},
    "sim": {"ingest", "sim"},
    "fuzz": {"ingest", "sim", "fuzz"},
    # pre-flight planning: above the stages and the simulator, below the command line
    "plan": {"ingest", "align", "estimate", "report", "sim", "plan"},
}
PROJECT = {*ORDER, "sim", "plan", "navcert", "fuzz"}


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
