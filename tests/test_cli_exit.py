"""The console entry (``navcert.cli.run``): after ``process`` and ``inspect`` it leaves without
the interpreter's teardown, yet with the same exit status, everything printed, and the outputs
complete; every other command exits normally."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import NoReturn

import pytest

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "an148_20min" / "flight.bin"


def _navcert(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "navcert", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_process_leaves_fast_with_its_status_its_summary_and_its_outputs(tmp_path: Path) -> None:
    out = tmp_path / "report"
    done = _navcert("process", "--ins", str(SAMPLE), "--out", str(out), "--no-pdf", "-q")
    assert done.returncode == 0, done.stderr
    assert done.stdout.rstrip().splitlines()[-1] == f"outputs: {out}"  # the last line printed
    assert "overall: PASS" in done.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["overall"] == "pass"
    from estimate import kalman_kernels  # the kernel set this environment runs, recorded

    assert report["kalman_kernels"] == kalman_kernels()
    assert sorted(p.name for p in out.iterdir()) == [
        "estimate.parquet",
        "report.html",
        "report.json",
    ]


def test_errors_keep_their_status_and_message() -> None:
    done = _navcert("process", "--ins", "/nonexistent/flight.bin", "--out", "/tmp/x", "-q")
    assert done.returncode == 2
    gone = "/nonexistent/flight.bin"
    assert done.stderr.strip() == f"navcert: error: {gone}: no such file or directory"
    done = _navcert("inspect", str(SAMPLE))
    assert done.returncode == 0 and "warnings:" in done.stdout
    done = _navcert("--version")  # not a fast-exit command: the normal exit
    assert done.returncode == 0 and "navcert" in done.stdout
    done = _navcert("no-such-command")
    assert done.returncode == 2 and "No such command" in done.stderr


def test_the_process_command_keeps_freed_memory_and_takes_small_pages(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """From the console (``run``), ``process``, whose process exits after its one flight,
    pauses the collector, keeps freed memory and gives NumPy ordinary pages in its own
    process; other commands leave the process as it is."""
    import navcert.cli as cli
    from navbase import pages
    from navcert import stages

    calls: list[str] = []

    def leave(code: int) -> NoReturn:
        raise SystemExit(code)

    monkeypatch.setattr(pages, "keep_freed_memory", lambda *a, **k: calls.append("keep"))
    monkeypatch.setattr(pages, "small_pages", lambda: calls.append("small"))
    monkeypatch.setattr(stages, "pause_collection", lambda: calls.append("pause"))
    monkeypatch.setattr(cli, "main", lambda argv=None: calls.append("main"))
    monkeypatch.setattr(cli, "_leave", leave)
    for argv, want in (
        (["navcert", "process", "--ins", "f.bin"], ["pause", "keep", "small", "main"]),
        (["navcert", "inspect", "f.bin"], ["main"]),
        (["navcert", "simulate", "--out", "d"], ["main"]),
    ):
        calls.clear()
        monkeypatch.setattr(sys, "argv", argv)
        with pytest.raises(SystemExit) as done:
            cli.run()
        assert done.value.code == 0
        assert calls == want, argv
