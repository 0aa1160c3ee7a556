"""Start-up: the command line imports the heavy libraries only where they are used.

``navcert --help`` lists the commands without importing them; importing the command line,
the run configuration or the ``process`` command imports neither matplotlib nor reportlab
(nor scipy, duckdb, numba, dask); the batch's fork server still preloads what workers need.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from click.testing import CliRunner

from navcert.cli import COMMANDS, SUMMARIES, LazyGroup, cli

PLOTTING = ("matplotlib", "reportlab")
HEAVY = (*PLOTTING, "scipy", "duckdb", "numba", "dask", "distributed", "jinja2")


def _imported(code: str, names: tuple[str, ...]) -> list[str]:
    probe = f"{code}\nimport sys\nprint('MODULES:', *(n for n in {names!r} if n in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1].split()[1:]


@pytest.mark.parametrize(
    ("code", "forbidden"),
    [
        ("import navcert.cli", (*HEAVY, "pandas")),
        ("from navcert.cli import main; import sys; sys.argv = ['navcert', '--help']\n"
         "try:\n    main()\nexcept SystemExit:\n    pass", (*HEAVY, "pandas")),
        ("import navcert.config; navcert.config.load_run_config()", (*HEAVY, "pandas")),
        ("import navcert.cli.process_cmd", HEAVY),
        ("import navcert.cli.inspect_cmd", HEAVY),
        ("import navcert.cli.batch_cmd", (*PLOTTING, "scipy", "dask", "distributed")),
        ("import ingest, align, estimate, report", (*HEAVY, "pandas")),
    ],
)  # fmt: skip
def test_heavy_libraries_are_not_imported_at_start_up(
    code: str, forbidden: tuple[str, ...]
) -> None:
    assert _imported(code, forbidden) == []


def test_the_probe_can_fail() -> None:
    assert _imported("import report.plots", PLOTTING) == ["matplotlib"]


def test_help_summaries_match_the_commands() -> None:
    assert set(SUMMARIES) == set(COMMANDS)
    res = CliRunner().invoke(cli, ["--help"])
    assert res.exit_code == 0
    for name in COMMANDS:
        cmd = LazyGroup._load(name)
        assert cmd is not None and name in res.output
        own = (cmd.help or "").split(".")[0].split("\n")[0].strip().rstrip(":")
        assert SUMMARIES[name].startswith(own[:20]), (name, own)


def test_fork_server_preloads_what_workers_need() -> None:
    from navcert.batch.executors import WORKER_PRELOAD

    assert {"navcert.pipeline", "report.build", "estimate.smoother"} <= set(WORKER_PRELOAD)
    loaded = _imported(
        "import importlib; [importlib.import_module(m) for m in "
        f"{WORKER_PRELOAD!r}]; import report.outputs",
        ("scipy", "pandas", "matplotlib"),
    )
    assert "pandas" in loaded and "scipy" in loaded
