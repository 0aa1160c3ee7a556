"""The stages import only upstream: report → estimate → align → ingest → navbase, never back;
and each through the other's face.

``navbase`` (units, the error root, the Earth model, rotations, atomic files, the lazy faces) is
the ground floor: every package may import it (module by module: it is a library) and it
imports nothing of the project. Every other package is imported through its ``__init__``
(``from estimate import SourceEstimate``), which exports a small, named API."""

from __future__ import annotations

import ast
import importlib
import pkgutil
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


# --- faces: other packages import a package through its __init__ ------------------------------

#: packages whose ``__init__`` is their public face (a lazy one: ``navbase.lazy``)
FACED = ("ingest", "align", "estimate", "report", "sim", "plan", "navcert")
#: every folder whose modules are held to the faces (tests may reach internals: they test them)
IMPORTERS = ("navbase", "ingest", "align", "estimate", "report", "sim", "plan", "navcert", "fuzz")
IMPORTERS += ("benchmarks",)
#: sim, fuzz and the benchmarks work at the byte level of ingest's formats (sim writes logs,
#: fuzz mutates them, the benchmarks time the readers): they may import ingest's modules
BYTE_LEVEL = {"sim", "fuzz", "benchmarks"}
#: benchmarks that time or fit a stage's internals on purpose (file -> the modules measured)
MEASURED_INTERNALS = {
    "benchmarks/align.py": {"align.geodesy"},  # the flight's truth from align's own WGS-84
    "benchmarks/channel_mismatch.py": {"estimate.channel_model"},  # the channel model's F, Φ
    "benchmarks/estimate.py": {"estimate.ins3d"},  # the model build timed apart from the engine
}


def _face_names(package: str) -> set[str]:
    return set(importlib.import_module(package).__all__)


def _allowed_deep(importer: str, rel: str, module: str) -> bool:
    target = module.split(".")[0]
    if target == "navbase":  # the ground floor is a library of modules
        return True
    if target == "ingest" and importer in BYTE_LEVEL:
        return True
    return module in MEASURED_INTERNALS.get(rel, set())


def _past_faces(path: Path) -> list[str]:
    """Every import in ``path`` (module level or inside functions) of another project package
    that does not go through its face, as ``file:line: the import``."""
    rel = str(path.relative_to(REPO))
    importer = rel.split("/")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    bad: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                top = alias.name.split(".")[0]
                deep = top in PROJECT and top != importer and "." in alias.name
                if deep and not _allowed_deep(importer, rel, alias.name):
                    bad.append(f"{rel}:{node.lineno}: import {alias.name}")
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            top = node.module.split(".")[0]
            if top not in PROJECT or top == importer:
                continue
            names = ", ".join(a.name for a in node.names)
            if "." in node.module:
                if not _allowed_deep(importer, rel, node.module):
                    bad.append(f"{rel}:{node.lineno}: from {node.module} import {names}")
            elif not _allowed_deep(importer, rel, top):  # from a face: only what it exports
                extra = {a.name for a in node.names} - _face_names(top)
                if extra:
                    bad.append(
                        f"{rel}:{node.lineno}: from {top} import {names} "
                        f"({', '.join(sorted(extra))} not in {top}.__all__)"
                    )
    return bad


def test_packages_import_each_other_through_their_faces() -> None:
    """``from estimate import SourceEstimate``, not ``from estimate.result import …``: every
    import of another project package goes through that package's ``__init__`` and names only
    what its ``__all__`` exports. Exceptions: ``navbase`` (imported by module), ingest's modules
    from sim/fuzz/benchmarks (BYTE_LEVEL), the internals a benchmark measures; imports inside a
    package are free."""
    bad = [
        line for d in IMPORTERS for p in sorted((REPO / d).rglob("*.py")) for line in _past_faces(p)
    ]
    assert not bad, "imports past a package's face:\n" + "\n".join(bad)


def _type_checking_imports(tree: ast.Module) -> dict[str, str]:
    """name -> module of the ``if TYPE_CHECKING:`` imports of a face."""
    out: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING":
            for imp in ast.walk(node):
                if isinstance(imp, ast.ImportFrom) and imp.module:
                    out.update({a.asname or a.name: imp.module for a in imp.names})
    return out


@pytest.mark.parametrize("package", [*FACED, "navbase", "fuzz"])
def test_every_face_name_resolves(package: str) -> None:
    """Each name in ``__all__`` resolves; a lazy face's ``_WHERE`` lists only exported names,
    each defined (or re-exported) by the module it names, and its ``TYPE_CHECKING`` imports
    (what mypy sees) say the same."""
    mod = importlib.import_module(package)
    names = list(mod.__all__)
    assert len(names) == len(set(names)), f"{package}.__all__ repeats a name"
    for name in names:
        assert getattr(mod, name, None) is not None, f"{package}.{name} does not resolve"
    where: dict[str, str] | None = getattr(mod, "_WHERE", None)
    if where is None:
        return
    assert set(where) <= set(names), f"{package}._WHERE not in __all__: {set(where) - set(names)}"
    init = ast.parse((REPO / package / "__init__.py").read_text(encoding="utf-8"))
    for name in set(names) - set(where):  # a name outside _WHERE is defined in the face itself
        assert name in vars(mod), f"{package}.{name}: in __all__ but neither in _WHERE nor eager"
    for name, module in where.items():
        assert getattr(importlib.import_module(module), name) is getattr(mod, name), (
            f"{package}._WHERE[{name!r}] = {module!r}, which does not define it"
        )
    assert _type_checking_imports(init) == where, f"{package}: TYPE_CHECKING imports ≠ _WHERE"


@pytest.mark.parametrize("package", FACED)
def test_no_face_name_is_a_submodule(package: str) -> None:
    """A public name that is also a submodule's (``plan.predict`` the function and the module)
    would turn into the module as soon as anything imports that module: the import system sets
    the package's attribute, and the lazy face is never asked."""
    mod = importlib.import_module(package)
    subs = {m.name for m in pkgutil.iter_modules(mod.__path__)}
    assert not set(mod.__all__) & subs, f"{package}: names that are submodules too"
