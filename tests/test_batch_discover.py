"""Archive discovery: manifest entries and the naming rule."""

from __future__ import annotations

from pathlib import Path

import pytest

from navcert.batch.discover import ManifestError, discover

DATAFLASH_HEAD = b"\xa3\x95\x80" + b"\x00" * 86


def _touch(path: Path, data: bytes = DATAFLASH_HEAD) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def test_naming_rule_pairs_ins_and_reference(tmp_path: Path) -> None:
    a = tmp_path / "archive"
    _touch(a / "day1" / "F01_ins.bin")
    _touch(a / "day1" / "F01_gnss.tlog")
    _touch(a / "day1" / "F02.bin")
    _touch(a / "day2" / "F03-ins.mcap")
    _touch(a / "day2" / "F03-ref.bag")
    (a / "day2" / "bag").mkdir()
    (a / "day2" / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    _touch(a / "day2" / "bag" / "bag_0.db3")  # inside the bag folder: not a flight of its own
    (a / "day1" / "truth.json").write_text("{}")  # not a log
    _touch(a / ".hidden" / "x.bin")
    jobs = {j.flight_id: j for j in discover(a)}
    assert sorted(jobs) == ["day1/F01", "day1/F02", "day2/F03", "day2/bag"]
    assert jobs["day1/F01"].ins.name == "F01_ins.bin"
    assert jobs["day1/F01"].gnss is not None and jobs["day1/F01"].gnss.name == "F01_gnss.tlog"
    assert jobs["day1/F02"].gnss is None
    assert jobs["day2/F03"].gnss is not None and jobs["day2/F03"].gnss.name == "F03-ref.bag"
    assert jobs["day2/bag"].ins.is_dir()


def test_half_pair_becomes_single_flight(tmp_path: Path) -> None:
    _touch(tmp_path / "F9_ins.bin")
    jobs = discover(tmp_path)
    assert [j.flight_id for j in jobs] == ["F9_ins"]
    assert jobs[0].gnss is None


def test_results_folder_inside_archive_is_excluded(tmp_path: Path) -> None:
    _touch(tmp_path / "F1.bin")
    _touch(tmp_path / "results" / "flights" / "F1" / "copy.bin")
    jobs = discover(tmp_path, exclude=(tmp_path / "results",))
    assert [j.flight_id for j in jobs] == ["F1"]


def test_manifest(tmp_path: Path) -> None:
    _touch(tmp_path / "a.bin")
    _touch(tmp_path / "b.tlog")
    (tmp_path / "flights.toml").write_text(
        '[[flight]]\nid = "X1"\nins = "a.bin"\ngnss = "b.tlog"\ngnss_topic = ["/gnss/fix"]\n'
        '[[flight]]\nins = "b.tlog"\n'
    )
    jobs = discover(tmp_path)
    assert [j.flight_id for j in jobs] == ["X1", "b"]
    assert jobs[0].gnss_topics == ("/gnss/fix",)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[flight]]\ngnss = 'b.tlog'\n", "entry 1: needs an 'ins' path"),
        ("[[flight]]\nins = 'a'\nid='A'\n[[flight]]\nins = 'b'\nid='A'\n", "duplicate flight id"),
        ("not toml ===", "cannot read manifest"),
        ("title = 'x'\n", "no [[flight]] entries"),
    ],
)
def test_bad_manifest_names_file_and_entry(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "flights.toml").write_text(text)
    with pytest.raises(ManifestError, match=r"flights\.toml") as err:
        discover(tmp_path)
    assert message in str(err.value)
