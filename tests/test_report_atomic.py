"""Atomic outputs: a crash mid-write leaves no partial file and no partial directory."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import navbase.files
import report.atomic as atomic
from report.atomic import atomic_write_bytes, atomic_write_dir
from report.errors import ReportError

REPO = Path(__file__).resolve().parents[1]


def test_file_replaced_whole(tmp_path: Path) -> None:
    p = tmp_path / "a.json"
    atomic_write_bytes(p, b"old")
    atomic_write_bytes(p, b"new content")
    assert p.read_bytes() == b"new content"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.json"]


def test_exception_mid_write_leaves_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    p = tmp_path / "a.json"
    atomic_write_bytes(p, b"old")

    def boom(path: Path, data: bytes) -> None:
        path.write_bytes(data[:3])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(navbase.files, "write_synced", boom)
    with pytest.raises(OSError):
        atomic_write_bytes(p, b"new content")
    assert p.read_bytes() == b"old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.json"]


def test_dir_all_or_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    calls = []
    real = atomic.write_synced

    def third_fails(path: Path, data: bytes) -> None:
        calls.append(path.name)
        if len(calls) == 3:
            path.write_bytes(data[:10])
            raise OSError(28, "No space left on device")
        real(path, data)

    monkeypatch.setattr(atomic, "write_synced", third_fails)
    files = {"report.json": b"{}", "estimate.parquet": b"PAR1", "report.html": b"<html>" * 100}
    with pytest.raises(ReportError, match="writing the outputs failed"):
        atomic_write_dir(out, files)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary left behind


def test_dir_replaces_previous_outputs_but_not_foreign_files(tmp_path: Path) -> None:
    out = tmp_path / "out"
    atomic_write_dir(out, {"report.json": b"1", "report.pdf": b"pdf"})
    atomic_write_dir(out, {"report.json": b"2"})
    assert sorted(x.name for x in out.iterdir()) == ["report.json"]
    assert (out / "report.json").read_bytes() == b"2"
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ReportError, match=r"notes\.txt"):
        atomic_write_dir(out, {"report.json": b"3"})
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "report.json").read_bytes() == b"2"
    with pytest.raises(ReportError, match="refusing output name"):
        atomic_write_dir(tmp_path / "x", {"../evil": b""})


def test_killed_process_leaves_no_output_dir(tmp_path: Path) -> None:
    """A real crash: the writer process dies (os._exit) half way through the second file."""
    out = tmp_path / "out"
    script = textwrap.dedent(
        f"""
        import os
        import report.atomic as atomic
        real = atomic.write_synced
        n = []
        def dying(path, data):
            n.append(path)
            if len(n) == 2:
                with path.open("wb") as fh:
                    fh.write(data[: len(data) // 2])
                os._exit(9)
            real(path, data)
        atomic.write_synced = dying
        files = {{"report.json": b"{{}}", "report.html": b"x" * 100000}}
        atomic.atomic_write_dir({str(out)!r}, files)
        """
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-c", script], env=env, cwd=REPO, check=False)
    assert proc.returncode == 9
    assert not out.exists()
    leftovers = [p.name for p in tmp_path.iterdir()]
    assert all(name.startswith(".out.tmp-") for name in leftovers)  # hidden, never mistaken
