"""Parquet + JSON export of an AlignedPair, and the ``navcert align`` command end to end."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from test_align_synth import Scenario, make_flight

from align import align
from align.export import export_parquet, write_alignment
from ingest import write_log
from navcert.cli import cli, main

SC = Scenario(duration_s=300.0, outage=(100.0, 110.0), offset_s=3.217, drift_ppm=0.0)


def test_parquet_columns_units_and_values(tmp_path: Path) -> None:
    pair = align(make_flight(SC).log)
    path = export_parquet(pair, tmp_path / "d.parquet")
    df = pd.read_parquet(path)
    assert len(df) == len(pair)
    assert df["t_gps_ns"].dtype == np.int64 and df["valid"].dtype == bool
    for c in (
        "dpos_n_m",
        "dpos_e_m",
        "dpos_d_m",
        "dvel_n_mps",
        "sigma_pos_d_m",
        "sigma_vel_e_mps",
        "ins_lat_deg",
        "ref_alt_m",
        "t_gps_s",
        "t_s",
        "sigma_time_s",
    ):
        assert c in df.columns, c
    assert np.array_equal(df["dpos_e_m"].to_numpy(), pair.dpos_ned_m[:, 1])
    assert np.allclose(df["t_gps_s"], pair.t_gps_ns / 1e9)
    assert not list(tmp_path.glob(".*tmp"))  # written under a temporary name, renamed


def test_alignment_json_is_strict_and_complete(tmp_path: Path) -> None:
    pair = align(make_flight(SC).log)
    _, js = write_alignment(pair, tmp_path / "out")
    doc = json.loads(js.read_text(encoding="utf-8"))
    c = doc["clock"]
    assert c["method"] == "estimated" and abs(c["offset_s"] - pair.clock.offset_s) < 1e-12
    assert len(c["trial_offsets_s"]) == len(c["trial_cost"]) > 100
    assert doc["epochs"] == {"total": len(pair), "valid": int(pair.valid.sum())}
    assert [g["reason"] for g in doc["gaps"]] == ["reference outage"]
    assert any(w["kind"] == "outage" for w in doc["warnings"])
    assert doc["start_utc"].startswith("2024-05-17T09:30:")


@pytest.fixture(scope="module")
def two_files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The INS in a DataFlash log, the reference in an MCAP file (two recorders)."""
    d = tmp_path_factory.mktemp("two")
    log = make_flight(SC).log
    write_log(replace(log, gnss=None), d / "ins.bin", "dataflash")
    write_log(replace(log, ins=None), d / "ref.mcap", "mcap")
    return d / "ins.bin", d / "ref.mcap"


def test_cli_aligns_two_files(two_files: tuple[Path, Path], tmp_path: Path) -> None:
    ins, ref = two_files
    out = tmp_path / "al"
    res = CliRunner().invoke(
        cli, ["align", "--ins", str(ins), "--gnss", str(ref), "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "clock: offset +3.21" in res.output and "(estimated" in res.output
    assert "warning: [outage]" in res.output
    doc = json.loads((out / "alignment.json").read_text(encoding="utf-8"))
    assert abs(doc["clock"]["offset_s"] - 3.217) < 2e-3
    assert len(pd.read_parquet(out / "differences.parquet")) == doc["epochs"]["total"]


def test_cli_given_offset_and_lever_arm(two_files: tuple[Path, Path], tmp_path: Path) -> None:
    ins, ref = two_files
    args = [
        "align",
        "--ins",
        str(ins),
        "--gnss",
        str(ref),
        "--offset",
        "3.217",
        "--lever-arm",
        "0.5,0,-1",
        "--out",
        str(tmp_path),
    ]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "alignment.json").read_text(encoding="utf-8"))
    assert doc["clock"]["method"] == "given" and doc["lever_arm_b_m"] == [0.5, 0.0, -1.0]
    bad = CliRunner().invoke(cli, [*args[:7], "--lever-arm", "1,2", "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "three numbers" in bad.output


def test_cli_error_is_one_line_exit_2(
    two_files: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ins, _ = two_files
    with pytest.raises(SystemExit) as ex:
        main(["align", "--ins", str(ins), "--out", str(tmp_path)])
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert "navcert: error:" in err and "no GNSS reference stream" in err
    assert "Traceback" not in err
