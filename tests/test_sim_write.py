"""Writing simulated flights through ingest.write_log and reading them back; the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np
import pytest
from click.testing import CliRunner

from ingest import ClockKind, read_log
from navcert.cli import cli, main
from navcert.cli.simulate_cmd import parse_duration
from sim import SimConfig, SimError, SimFlight, simulate, write_flight
from sim.verify import compare_logs, mismatches
from sim.write import FLIGHT_FORMATS as FORMATS
from sim.write import adapt, file_name

SUFFIX_FMT = {".bin": "dataflash", ".tlog": "tlog", ".bag": "ros1", ".mcap": "mcap"}


@pytest.fixture(scope="module")
def flight() -> SimFlight:
    cfg = SimConfig(profile="racetrack", duration_s=240, imu_rate_hz=20, ins_rate_hz=10, seed=5)
    return simulate(cfg)


def _fmt(path: Path) -> str:
    return SUFFIX_FMT.get(path.suffix, "ros2")


def test_every_format_decodes_to_the_simulated_streams(flight: SimFlight, tmp_path: Path) -> None:
    paths = write_flight(flight, tmp_path, truth=False)
    assert sorted(p.name for p in paths) == sorted(file_name(f, "flight") for f in FORMATS)
    for p in paths:
        fmt = _fmt(p)
        expected, _ = adapt(flight.combined_log, fmt)
        diffs = compare_logs(expected, read_log(p), fmt)
        assert {k.split(".")[0] for k in diffs} == {"ins", "gnss", "imu"}
        assert mismatches(diffs, fmt) == {}, p.name


def test_split_pair_in_two_formats_keeps_each_recorders_clock(
    flight: SimFlight, tmp_path: Path
) -> None:
    paths = write_flight(
        flight, tmp_path, ("dataflash", "tlog"), split=True, gnss_formats=("mcap", "tlog")
    )
    names = [p.name for p in paths]
    assert names[:4] == [
        "flight_ins.bin",
        "flight_gnss.mcap",
        "flight_ins.tlog",
        "flight_gnss.tlog",
    ]
    ins = read_log(tmp_path / "flight_ins.bin")
    gnss = read_log(tmp_path / "flight_gnss.mcap")
    assert ins.gnss is None and ins.ins is not None and ins.ins.clock is ClockKind.UTC
    assert gnss.ins is None and gnss.gnss is not None and gnss.gnss.clock is ClockKind.GPS
    assert mismatches(compare_logs(flight.gnss_log, gnss, "mcap"), "mcap") == {}
    g_tlog = read_log(tmp_path / "flight_gnss.tlog")
    assert g_tlog.gnss is not None and g_tlog.gnss.clock is ClockKind.UTC
    ref = flight.gnss_log.gnss
    assert ref is not None
    # the GNSS tlog holds receiver UTC: GPS time − 18 leap seconds
    utc_gps = ref.t_ns + (315_964_800 - 18) * 1_000_000_000
    assert np.max(np.abs(g_tlog.gnss.t_ns - utc_gps)) <= 1_000
    doc = json.loads((tmp_path / "truth.json").read_text())
    boot = doc["files"]["flight_ins.tlog"]["boot_epoch_utc_ns"]
    t_ins = read_log(tmp_path / "flight_ins.tlog").ins
    assert t_ins is not None and flight.ins_log.ins is not None
    assert np.max(np.abs(t_ins.t_ns + boot - flight.ins_log.ins.t_ns)) <= 500_000  # 1 ms storage


def test_without_imu_and_bad_format(flight: SimFlight, tmp_path: Path) -> None:
    (p,) = write_flight(flight, tmp_path, ("dataflash",), imu=False, truth=False)
    assert read_log(p).imu is None
    with pytest.raises(SimError, match="unknown format"):
        write_flight(flight, tmp_path, ("csv",))


def test_parse_duration() -> None:
    assert parse_duration("90s") == 90.0
    assert parse_duration("20m") == 1200.0
    assert parse_duration("1.5h") == 5400.0
    assert parse_duration("5400") == 5400.0
    for bad in ("", "-3m", "2d", "m", "0"):
        with pytest.raises(click.BadParameter):
            parse_duration(bad)


def test_cli_writes_the_files_deterministically(tmp_path: Path) -> None:
    args = [
        "simulate", "--profile", "racetrack", "--duration", "2m", "--seed", "3",
        "--formats", "dataflash,mcap", "--imu-rate", "20", "--ins-rate", "10",
        "--clock-offset", "-7.5", "--gyro-bias", "0.01,-0.02,0.005",
    ]  # fmt: skip
    runner = CliRunner()
    outs = []
    for name in ("a", "b"):
        res = runner.invoke(cli, [*args, "--out", str(tmp_path / name)])
        assert res.exit_code == 0, res.output
        assert "flight.bin" in res.output and "truth.json" in res.output
        outs.append(json.loads((tmp_path / name / "truth.json").read_text()))
    assert outs[0]["gyro_bias_b_deg_per_h"] == pytest.approx([0.01, -0.02, 0.005])
    assert outs[0]["clock"]["offset_s"] == -7.5
    assert outs[0]["accel_bias_b_ug"] == outs[1]["accel_bias_b_ug"]
    a = read_log(tmp_path / "a" / "flight.bin")
    b = read_log(tmp_path / "b" / "flight.bin")
    assert a.ins is not None and b.ins is not None and a.ins.data.equals(b.ins.data)


def test_cli_rejects_bad_options_with_one_line(tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(
        cli, ["simulate", "--duration", "2d", "--out", str(tmp_path)], standalone_mode=True
    )
    assert res.exit_code == 2 and "duration" in res.output
    res = runner.invoke(cli, ["simulate", "--formats", "csv", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "unknown format" in res.output


def test_cli_inconsistent_settings_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--ins-rate", "30", "--duration", "1m", "--out", str(tmp_path)])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ins_rate_hz" in err[0] and "Traceback" not in err[0]
