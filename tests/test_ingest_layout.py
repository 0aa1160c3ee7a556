"""ingest's layout: one subpackage per format family, readers and writers apart, no cycle.

* The static import graph of ingest's modules (every ``import``, also those inside functions
  and under ``TYPE_CHECKING``, and the registry's lazy imports of the modules its tables
  name) is acyclic; so is the import at run time, checked in a fresh interpreter that
  imports every module and watches for a module imported while it is still initialising.
* Writer code lives in the ``write`` subpackages; nothing else in ingest imports it (but the
  registry, on :func:`~ingest.write_log`), and importing every reader imports no writer.
* The registry's tables name modules that provide what :class:`ingest.registry.Reader` and
  :class:`~ingest.registry.Writer` promise.
* No module is longer than :data:`MAX_LINES`.
"""

from __future__ import annotations

import ast
import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from ingest import registry

REPO = Path(__file__).resolve().parents[1]
INGEST = REPO / "ingest"
MAX_LINES = 400


def _name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_name(p): p for p in sorted(INGEST.rglob("*.py"))}


def _is_writer(module: str) -> bool:
    return "write" in module.split(".")[1:]


def _imports(module: str, path: Path) -> set[str]:
    """The ingest modules ``module`` imports (a ``from pkg import name`` of a submodule counts
    as importing the submodule; the parent packages Python initialises first do not count)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                source = ".".join([*base, node.module] if node.module else base)
            else:
                source = node.module or ""
            subs = {f"{source}.{a.name}" for a in node.names} & MODULES.keys()
            out.update(subs or {source})
    return {m for m in out if m in MODULES and m != module}


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}
# the registry imports the readers and writers it names on first use: edges all the same
GRAPH["ingest.registry"] |= {*registry.READERS.values(), *registry.WRITERS.values()}


def test_the_modules_are_found() -> None:
    assert {"ingest", "ingest.registry", "ingest.roles", "ingest.ros.container"} <= set(GRAPH)
    assert GRAPH["ingest.ros.bag1"] >= {"ingest.roles", "ingest.ros.container"}


def test_static_import_graph_is_acyclic() -> None:
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for n in sorted(GRAPH[m]):
            if state.get(n) == 1:
                return [*path[path.index(n) :], n]
            if n not in state and (cycle := visit(n)):
                return cycle
        path.pop()
        state[m] = 2
        return None

    for m in sorted(GRAPH):
        if m not in state:
            cycle = visit(m)
            assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_readers_do_not_import_the_registry() -> None:
    importers = sorted(m for m, deps in GRAPH.items() if "ingest.registry" in deps)
    assert importers == ["ingest"]  # the face, for type checking only


def test_only_writers_import_writer_code() -> None:
    """(and the registry, which imports the writer of a format when asked to write it)"""
    bad = {
        m: sorted(d for d in deps if _is_writer(d))
        for m, deps in GRAPH.items()
        if not _is_writer(m) and m != "ingest.registry" and any(_is_writer(d) for d in deps)
    }
    assert not bad, f"reader-side modules importing writer code: {bad}"


def test_registry_tables_name_readers_and_writers() -> None:
    assert set(registry.READERS) == set(registry.WRITERS) | set(registry.READ_ONLY)
    assert not set(registry.WRITERS) & set(registry.READ_ONLY)
    for fmt, name in registry.READERS.items():
        assert not _is_writer(name), name
        mod = importlib.import_module(name)
        assert fmt == mod.FORMAT and callable(mod.sniff) and callable(mod.read), name
        assert not hasattr(mod, "write"), f"{name} (a reader) defines write()"
    for name in registry.WRITERS.values():
        assert _is_writer(name), name
        assert callable(importlib.import_module(name).write), name


_PROBE = """
import builtins, importlib, json, sys

cycles, errors = [], []
real_import = builtins.__import__


def initialising(name):
    mod = sys.modules.get(name)
    return mod is not None and getattr(mod.__spec__, "_initializing", False)


def watch(name, globals=None, locals=None, fromlist=(), level=0):
    importer = (globals or {}).get("__name__", "?")
    if level == 0 and name.startswith("ingest"):
        for target in (name, *(f"{name}.{f}" for f in fromlist or ())):
            if target != importer and initialising(target):
                cycles.append([importer, target])
    return real_import(name, globals, locals, fromlist, level)


def load(names):
    for m in names:
        try:
            importlib.import_module(m)
        except Exception as err:
            errors.append(f"{m}: {type(err).__name__}: {err}")


readers, modules, extra_path = json.loads(sys.argv[1])
sys.path[:0] = extra_path
builtins.__import__ = watch
load(readers)
writers = sorted(m for m in sys.modules if m.startswith("ingest.") and ".write" in m)
load(modules)
print(json.dumps({"cycles": cycles, "errors": errors, "writers_after_readers": writers}))
"""


def _probe(readers: list[str], modules: list[str], extra_path: list[str]) -> dict[str, list[str]]:
    """Import ``readers``, then ``modules``, in a fresh interpreter; what it saw."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps([readers, modules, extra_path])],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    )
    result: dict[str, list[str]] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


@pytest.fixture(scope="module")
def fresh_import() -> dict[str, list[str]]:
    """Every reader, then every ingest module, imported in a fresh interpreter."""
    return _probe(list(registry.READERS.values()), sorted(MODULES), [])


def test_every_module_imports_without_a_cycle(fresh_import: dict[str, list[str]]) -> None:
    assert fresh_import["errors"] == []
    assert fresh_import["cycles"] == []


def test_reading_imports_no_writer(fresh_import: dict[str, list[str]]) -> None:
    assert fresh_import["writers_after_readers"] == []


def test_the_probe_sees_a_cycle(tmp_path: Path) -> None:
    (tmp_path / "ingest_probe_a.py").write_text("import ingest_probe_b\nx = 1\n")
    (tmp_path / "ingest_probe_b.py").write_text("from ingest_probe_a import x\n")
    seen = _probe([], ["ingest_probe_a"], [str(tmp_path)])
    assert seen["cycles"] == [["ingest_probe_b", "ingest_probe_a"]]
    assert "partially initialized" in seen["errors"][0]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_is_too_long(module: str) -> None:
    lines = MODULES[module].read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_LINES, f"{module}: {lines} lines (split it)"
