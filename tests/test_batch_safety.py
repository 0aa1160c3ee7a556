"""Batch safety: folder names one-to-one, manifest paths confined, no file content in errors,
stale run rows closed, leftovers of killed writes removed."""

from __future__ import annotations

from pathlib import Path

import pytest

from navcert.batch.catalog import open_catalog
from navcert.batch.discover import FlightJob, ManifestError, discover
from navcert.batch.runner import (
    BatchError,
    BatchOptions,
    check_names,
    flight_id_of,
    run_batch,
    safe_name,
)
from report.atomic import atomic_write_dir, clean_leftovers

IDS = ["sub/F1", "sub_F1", "sub%2FF1", "..", ".hidden", "F 1", "Ü/ä", "", "a/../b"]


def test_folder_names_are_one_to_one_and_reversible() -> None:
    names = [safe_name(i) for i in IDS]
    assert len(set(names)) == len(IDS)
    assert all("/" not in n and not n.startswith(".") and n not in ("", ".", "..") for n in names)
    assert [flight_id_of(n) for n in names] == IDS


def test_two_flights_sharing_a_folder_fail_the_run() -> None:
    check_names([FlightJob("sub/F1", Path("a")), FlightJob("sub_F1", Path("b"))])
    with pytest.raises(BatchError, match="share the results folder"):
        check_names([FlightJob("F1", Path("a")), FlightJob("f1", Path("b"))])


def _manifest(archive: Path, text: str) -> None:
    archive.mkdir(exist_ok=True)
    (archive / "flights.toml").write_text(text, encoding="utf-8")


def test_manifest_path_outside_the_archive_is_refused(tmp_path: Path) -> None:
    secret = tmp_path / "secret.txt"
    secret.write_text("password=hunter2\n", encoding="utf-8")
    archive = tmp_path / "archive"
    _manifest(archive, '[[flight]]\nins = "../secret.txt"\n')
    with pytest.raises(ManifestError, match=r"outside the archive.*--allow-outside"):
        discover(archive)
    jobs = discover(archive, allow_outside=True)
    assert [j.ins for j in jobs] == [secret.resolve()]
    assert "/" not in safe_name(jobs[0].flight_id)


def test_no_file_content_lands_in_the_catalog(tmp_path: Path) -> None:
    secret = tmp_path / "secret.txt"
    secret.write_text("password=hunter2\n", encoding="utf-8")
    archive = tmp_path / "archive"
    _manifest(archive, '[[flight]]\nid = "S"\nins = "../secret.txt"\n')
    results = tmp_path / "results"
    opts = BatchOptions(workers=1, progress=False, pdf=False, allow_outside=True)
    summary = run_batch(archive, results, opts)
    assert summary.failed and "hunter2" not in summary.failed["S"]
    assert "70 61 73 73" not in summary.failed["S"]  # nor its bytes in hex
    assert b"hunter2" not in (results / "summary.json").read_bytes()
    with open_catalog(results, read_only=True) as con:
        rows = con.execute("SELECT error FROM flights").fetchall()
    assert rows and all("hunter2" not in str(r) for r in rows)


def test_stale_running_rows_are_closed_on_the_next_start(tmp_path: Path) -> None:
    archive = tmp_path / "archive"
    archive.mkdir()
    results = tmp_path / "results"
    results.mkdir()
    with open_catalog(results) as con:
        con.execute(
            "INSERT INTO runs (run_id, status) VALUES ('killed-1', 'running'), ('ok-1', 'complete')"
        )
    run_batch(archive, results, BatchOptions(workers=1, progress=False, pdf=False))
    with open_catalog(results, read_only=True) as con:
        rows = dict(con.execute("SELECT run_id, status FROM runs").fetchall())
    assert rows["killed-1"] == "interrupted" and rows["ok-1"] == "complete"
    assert list(rows.values()).count("running") == 0


def test_leftovers_of_a_killed_write_are_removed(tmp_path: Path) -> None:
    out = tmp_path / "OUT"
    atomic_write_dir(out, {"a.txt": b"1"}, allowed_existing={"a.txt"})
    stale = tmp_path / ".OUT.tmp-abcd1234"
    stale.mkdir()
    (stale / "report.html").write_bytes(b"half")
    atomic_write_dir(out, {"a.txt": b"2"}, allowed_existing={"a.txt"})
    assert not stale.exists() and (out / "a.txt").read_bytes() == b"2"
    # killed between the two renames: the previous outputs are put back
    out.replace(tmp_path / ".OUT.old-zz")
    assert clean_leftovers(out) and (out / "a.txt").read_bytes() == b"2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["OUT"]
