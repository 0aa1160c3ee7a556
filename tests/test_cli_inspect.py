"""``navcert inspect`` and ``navcert export``: JSON keys, exit codes, one-line errors."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from ingest import read_log
from navcert.cli import cli, main

VTOL = "mavlink_tlog/uavlogviewer_vtol_sitl.tlog"
FSBATT = "mavlink_tlog/dronekit_la_fs-batt.tlog"


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cli, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result.exit_code, result.stdout, result.stderr


def test_inspect_json_on_real_tlogs(real_logs: Path) -> None:
    code, out, err = run("inspect", "--json", str(real_logs / VTOL), str(real_logs / FSBATT))
    assert code == 0, err
    files = json.loads(out)["files"]
    assert [f["path"] for f in files] == [str(real_logs / VTOL), str(real_logs / FSBATT)]
    vtol, fsb = files
    assert vtol["format"] == fsb["format"] == "tlog"
    assert vtol["duration_s"] == pytest.approx(207.6, abs=0.05)
    assert fsb["duration_s"] == pytest.approx(20.2, abs=0.05)
    assert vtol["messages"]["GPS_RAW_INT"] == 799 and fsb["messages"]["HEARTBEAT"] == 44
    for role in ("ins", "gnss", "imu"):
        s = vtol["streams"][role]
        assert s["count"] > 790 and s["rate_hz"] == pytest.approx(3.8, abs=0.1)
    assert fsb["streams"]["gnss"] == {
        "present": False,
        "count": 0,
        "rate_hz": 0.0,
        "duration_s": 0.0,
    }
    assert fsb["roles"]["gnss"] == "GPS_RAW_INT"
    assert "no_fix" in [w["kind"] for w in fsb["warnings"]]
    assert all(isinstance(w["message"], str) for w in vtol["warnings"])
    assert "RAW_IMU" in vtol["ignored"]


def test_inspect_text_shows_no_fix(real_logs: Path) -> None:
    code, out, _ = run("inspect", str(real_logs / FSBATT))
    assert code == 0
    assert "format tlog" in out
    assert "gnss" in out and "GPS_RAW_INT present but no usable samples" in out
    assert "[no_fix]" in out and "never got a fix" in out
    assert re.search(r"imu\s+27 samples", out)


def test_inspect_bad_files_one_line_each_others_shown(real_logs: Path, tmp_path: Path) -> None:
    junk = tmp_path / "junk.tlog"
    junk.write_bytes(np.random.default_rng(1).integers(0, 256, 3000, dtype=np.uint8).tobytes())
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    missing = tmp_path / "missing.tlog"
    args = ["inspect", "--json", str(junk), str(real_logs / FSBATT), str(empty), str(missing)]
    code, out, err = run(*args)
    assert code == 2
    assert "Traceback" not in err and "Traceback" not in out
    lines = err.strip().splitlines()
    assert len(lines) == 3
    for line, bad in zip(lines, (junk, empty, missing), strict=True):
        assert line.startswith("navcert: error: ") and str(bad) in line
    files = json.loads(out)["files"]
    assert [f.get("format") for f in files] == [None, "tlog", None, None]
    assert str(junk) in files[0]["error"]


def test_inspect_through_main_exit_status(real_logs: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "bad.tlog"
    bad.write_bytes(b"\x00" * 100)
    with pytest.raises(SystemExit) as exc:
        main(["inspect", str(bad), str(real_logs / FSBATT)])
    assert exc.value.code == 2
    captured = capsys.readouterr()
    assert str(bad) in captured.err and "Traceback" not in captured.err
    assert str(real_logs / FSBATT) in captured.out


def test_inspect_role_override_errors(real_logs: Path) -> None:
    code, out, err = run("inspect", "--imu-topic", "RAW_IMU", str(real_logs / VTOL))
    assert code == 2
    assert "RAW_IMU cannot be the imu source" in err and str(real_logs / VTOL) in err
    code, out, err = run("inspect", "--json", "--imu-topic", "SCALED_IMU2", str(real_logs / VTOL))
    assert code == 0
    assert json.loads(out)["files"][0]["roles"]["imu"] == "SCALED_IMU2"


def test_export_parquet_csv_and_source(real_logs: Path, tmp_path: Path) -> None:
    out_dir = tmp_path / "out"
    code, _, err = run("export", str(real_logs / VTOL), "--out", str(out_dir), "--csv")
    assert code == 0, err
    names = sorted(p.name for p in out_dir.iterdir())
    assert names == [
        "clock_links.parquet",
        "gnss.csv",
        "gnss.parquet",
        "imu.csv",
        "imu.parquet",
        "ins.csv",
        "ins.parquet",
        "source.json",
    ]  # and no temporary files left behind
    log = read_log(real_logs / VTOL)
    for role in ("ins", "gnss", "imu"):
        s = getattr(log, role)
        pq = pd.read_parquet(out_dir / f"{role}.parquet")
        pd.testing.assert_frame_equal(pq, s.data)
        csv = pd.read_csv(out_dir / f"{role}.csv")
        np.testing.assert_array_equal(csv["t_ns"].to_numpy(), s.t_ns)
    src = json.loads((out_dir / "source.json").read_text())
    assert src["format"] == "tlog" and src["messages"]["ATTITUDE"] == 888
    assert src["streams"]["ins"]["clock"] == "boot"
    links = pd.read_parquet(out_dir / "clock_links.parquet")
    assert sorted(links["link"].unique()) == [lk["link"] for lk in src["clock_links"]]
    assert len(links) == sum(lk["pairs"] for lk in src["clock_links"])


def test_export_skips_absent_streams_and_fails_cleanly(real_logs: Path, tmp_path: Path) -> None:
    code, _, err = run("export", str(real_logs / FSBATT), "--out", str(tmp_path / "fs"))
    assert code == 0, err
    assert not (tmp_path / "fs" / "gnss.parquet").exists()
    assert (tmp_path / "fs" / "ins.parquet").exists()
    src = json.loads((tmp_path / "fs" / "source.json").read_text())
    assert "no_fix" in [w["kind"] for w in src["warnings"]]
    bad = tmp_path / "bad.tlog"
    bad.write_bytes(b"not a log at all" * 10)
    with pytest.raises(SystemExit) as exc:
        main(["export", str(bad), "--out", str(tmp_path / "bad_out")])
    assert exc.value.code == 2
    assert not (tmp_path / "bad_out").exists()


@pytest.mark.parametrize(
    ("name", "fmt"),
    [
        ("ardupilot_bin/dronekit_la_log171.bin", "dataflash"),
        ("ros1_bag/robot_localization_test1.bag", "ros1"),
        ("ros2_conformance_synthetic/talker_mcap/talker.mcap", "mcap"),
    ],
)
def test_inspect_other_formats(real_logs: Path, name: str, fmt: str) -> None:
    code, out, err = run("inspect", "--json", str(real_logs / name))
    assert "Traceback" not in err
    entry = json.loads(out)["files"][0]
    if code == 0:
        assert entry["format"] == fmt and entry["duration_s"] > 0
        assert set(entry["streams"]) == {"ins", "gnss", "imu"}
    else:  # e.g. a log with no navigation content: one clear line naming the file
        assert code == 2 and str(real_logs / name) in err and len(err.strip().splitlines()) == 1


def test_export_to_unwritable_place(real_logs: Path, tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    code, _, err = run("export", str(real_logs / FSBATT), "--out", str(blocker / "sub"))
    assert code == 2 and "cannot write the export" in err and "Traceback" not in err
