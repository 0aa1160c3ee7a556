"""End to end: simulated flights in every input format (one file; and INS + reference in two
files of different formats) through ``process_flight`` and ``navcert process``.

One 20-minute racetrack flight (seeded; IMU 50 Hz, INS 10 Hz, reference 5 Hz) is simulated
in the test; the per-format runs use the 3-D model only, the DataFlash run ``auto`` (both
models) with the PDF. The JSON estimates must agree with the simulator's truth within 3σ
(the estimate stage's tolerance), the verdicts must follow from the criteria, and the exit
codes must be the documented ones.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from navbase.units import MPS2_TO_UG, RAD_PER_S_TO_DEG_PER_H, RAD_TO_ARCSEC
from navcert.cli.process_cmd import process
from navcert.pipeline import ProcessOptions, process_flight
from report.jsonout import REQUIRED_KEYS

pytestmark = pytest.mark.slow

SINGLE = ("flight.bin", "flight.tlog", "flight.mcap", "flight.bag", "flight_ros2")
SPLIT = (
    ("split/flight_ins.bin", "split/flight_gnss.mcap"),
    ("split/flight_ins.bag", "split/flight_gnss.tlog"),
)


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, float]]:
    from sim import SimConfig, simulate, write_flight

    f = simulate(
        SimConfig(
            profile="racetrack",
            duration_s=1200,
            seed=11,
            imu_rate_hz=50,
            ins_rate_hz=10,
            gnss_rate_hz=5,
        )
    )
    d = tmp_path_factory.mktemp("flight")
    write_flight(f, d, imu=False)
    write_flight(
        f,
        d / "split",
        formats=("dataflash", "ros1"),
        split=True,
        gnss_formats=("mcap", "tlog"),
        imu=False,
        truth=False,
    )
    e = f.truth.errors
    truth = {
        "gyro_drift_n": float(e["gyro_drift_n_radps"].mean()) * RAD_PER_S_TO_DEG_PER_H,
        "gyro_drift_e": float(e["gyro_drift_e_radps"].mean()) * RAD_PER_S_TO_DEG_PER_H,
        "accel_bias_n": float(e["accel_bias_n_mps2"].mean()) * MPS2_TO_UG,
        "accel_bias_e": float(e["accel_bias_e_mps2"].mean()) * MPS2_TO_UG,
        "tilt_n_final": float(e["tilt_n_rad"].iloc[-1]) * RAD_TO_ARCSEC,
        "tilt_e_final": float(e["tilt_e_rad"].iloc[-1]) * RAD_TO_ARCSEC,
    }
    for ax in "xyz":
        truth[f"gyro_bias_{ax}"] = float(e[f"gyro_bias_{ax}_radps"].mean()) * RAD_PER_S_TO_DEG_PER_H
        truth[f"accel_bias_{ax}"] = float(e[f"accel_bias_{ax}_mps2"].mean()) * MPS2_TO_UG
    return d, truth


def _check_against_truth(report: dict[str, Any], truth: dict[str, float]) -> None:
    est = report["estimates"]
    bad = {}
    for name in (
        "gyro_drift_n",
        "gyro_drift_e",
        "accel_bias_n",
        "accel_bias_e",
        "tilt_n_final",
        "tilt_e_final",
    ):
        e = est[name]
        if abs(e["value"] - truth[name]) > 3.0 * e["sigma"]:
            bad[name] = (e["value"], e["sigma"], truth[name])
    if report["model"] == "3d":
        for name in (
            "gyro_bias_x",
            "gyro_bias_y",
            "gyro_bias_z",
            "accel_bias_x",
            "accel_bias_y",
            "accel_bias_z",
        ):
            e = est[name]
            assert e["unit"] == ("deg/h" if name.startswith("gyro") else "ug")
            if abs(e["value"] - truth[name]) > 3.0 * e["sigma"]:
                bad[name] = (e["value"], e["sigma"], truth[name])
    a = report["alignment"]
    clock = (
        f"clock {a['method']}: offset {a['ins_to_reference_offset_s']:.5f} ± {a['sigma_s']:.5f} s, "
        f"drift {a['drift_ppm']:.2f} ± {a['sigma_drift_ppm']:.2f} ppm (truth 3.25 s, 5 ppm)"
    )
    assert not bad, f"estimate (value, sigma, truth) beyond 3σ: {bad}; {clock}"


@pytest.mark.parametrize("ins", SINGLE)
def test_single_file_every_format(
    flight: tuple[Path, dict[str, float]], ins: str, tmp_path: Path
) -> None:
    d, truth = flight
    out = tmp_path / "out"
    full = ins == "flight.bin"
    options = ProcessOptions(pdf=full, model="auto" if full else "3d")
    outcome = process_flight(d / ins, None, out, options=options)
    rep = outcome.report
    assert set(REQUIRED_KEYS) <= rep.keys()
    assert rep["model"] == "3d"
    assert ("channel_model" in rep) == full
    _check_against_truth(rep, truth)
    assert rep == json.loads((out / "report.json").read_text())
    expected = {"report.json", "report.html", "estimate.parquet"} | (
        {"report.pdf"} if ins == "flight.bin" else set()
    )
    assert {p.name for p in out.iterdir()} == expected
    assert rep["inputs"][0]["role"] == "ins+gnss" and len(rep["inputs"][0]["sha256"]) == 64
    assert rep["flight"]["duration_s"] == pytest.approx(1200, abs=5)
    # the default criteria: a navigation-grade INS that meets them
    assert outcome.overall == "pass" and outcome.exit_code == 0
    assert set(outcome.timings_s) == {"ingest", "align", "estimate", "report"}


@pytest.mark.parametrize(("ins", "gnss"), SPLIT)
def test_two_files_of_different_formats(
    flight: tuple[Path, dict[str, float]], ins: str, gnss: str, tmp_path: Path
) -> None:
    d, truth = flight
    outcome = process_flight(
        d / ins, d / gnss, tmp_path / "out", options=ProcessOptions(pdf=False, model="3d")
    )
    rep = outcome.report
    roles = {Path(i["path"]).name: i["role"] for i in rep["inputs"]}
    assert roles == {Path(ins).name: "ins", Path(gnss).name: "gnss"}
    assert rep["alignment"]["method"] == "estimated"
    # the simulator's recorder clocks: INS on UTC with an offset of 3.25 s and 5 ppm drift
    assert rep["alignment"]["ins_to_reference_offset_s"] == pytest.approx(3.25, abs=0.01)
    a = rep["alignment"]
    ends_s = rep["flight"]["duration_s"] / 2
    sigma_t = (a["sigma_s"] ** 2 + (a["sigma_drift_ppm"] * 1e-6 * ends_s) ** 2) ** 0.5
    warned = any(w["kind"] == "clock_uncertainty" for w in rep["warnings"])
    # the 3-D model estimates the residual clock error itself; otherwise the report warns
    # when the clock's σ × speed exceeds the reference accuracy (σ 0.5 m)
    modelled = "clock_offset_residual" in rep["estimates"]
    assert warned == (not modelled and sigma_t * rep["flight"]["mean_ground_speed_mps"] > 0.5)
    if modelled:
        assert rep["estimates"]["clock_drift_residual"]["unit"] == "ppm"
    _check_against_truth(rep, truth)
    assert outcome.exit_code == 0


def _criteria(tmp_path: Path, **limits: str) -> Path:
    lines = ["[ins_class]", 'gyro_drift = "0.01 deg/h"', 'accel_bias = "50 ug"', "[criteria]"]
    lines += [f'{k} = "{v}"' for k, v in limits.items()]
    p = tmp_path / "crit.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_cli_exit_codes_follow_the_verdicts(
    flight: tuple[Path, dict[str, float]], tmp_path: Path
) -> None:
    d, _ = flight
    ins = str(d / "flight.bin")
    runner = CliRunner()
    res = runner.invoke(
        process, ["--ins", ins, "--out", str(tmp_path / "a"), "--no-pdf", "-q", "--model", "3d"]
    )
    assert res.exit_code == 0, res.output
    assert "overall: PASS" in res.stdout and "gyro_drift_n" in res.stdout
    rep = json.loads((tmp_path / "a" / "report.json").read_text())
    tilt = rep["estimates"]["tilt_e_final"]

    # a limit far below the estimate: fail (exit 1)
    res = runner.invoke(
        process,
        [
            "--ins",
            ins,
            "--out",
            str(tmp_path / "b"),
            "--no-pdf",
            "-q",
            "--model",
            "3d",
            "--config",
            str(_criteria(tmp_path, tilt="0.01 arcsec")),
        ],
    )
    assert res.exit_code == 1, res.output
    assert "overall: FAIL" in res.stdout
    # a limit equal to |estimate|: the uncertainty straddles it, inconclusive (exit 2)
    res = runner.invoke(
        process,
        [
            "--ins",
            ins,
            "--out",
            str(tmp_path / "c"),
            "--no-pdf",
            "-q",
            "--model",
            "3d",
            "--config",
            str(_criteria(tmp_path, tilt=f"{abs(tilt['value']):.6f} arcsec")),
        ],
    )
    assert res.exit_code == 2, res.output
    assert "overall: INCONCLUSIVE" in res.stdout
    c = json.loads((tmp_path / "c" / "report.json").read_text())
    res_c = {v["criterion"]: v["result"] for v in c["verdicts"]}
    assert res_c["tilt_e_final"] == "inconclusive"
    assert "fail" not in res_c.values()
    assert c["config_sha256"] != rep["config_sha256"]


def test_errors_are_one_line_exit_2_and_write_nothing(tmp_path: Path) -> None:
    from navcert.cli import main

    bad = tmp_path / "crit.toml"
    bad.write_text('[ins_class]\ngyro_drift = "1 furlong"\n')
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    for args in (
        ["--ins", str(tmp_path / "absent.bin")],
        ["--ins", str(empty)],
        ["--ins", str(empty), "--config", str(bad)],
    ):
        out = tmp_path / "out"
        with pytest.raises(SystemExit) as info:
            main(["process", *args, "--out", str(out), "-q"])
        assert info.value.code == 2
        assert not out.exists()
        assert not any(p.name.startswith(".out") for p in tmp_path.iterdir())


def test_error_message_is_one_line(tmp_path: Path) -> None:
    import subprocess
    import sys

    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "navcert",
            "process",
            "--ins",
            str(tmp_path / "nope.tlog"),
            "--out",
            str(tmp_path / "o"),
            "-q",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("navcert: error:") and "nope.tlog" in lines[0]
    assert "Traceback" not in proc.stderr
    assert np.isfinite(1.0)


def test_cli_given_offset_lever_arm_and_topics(
    flight: tuple[Path, dict[str, float]], tmp_path: Path
) -> None:
    d, _ = flight
    ins, gnss = str(d / "split/flight_ins.bin"), str(d / "split/flight_gnss.mcap")
    runner = CliRunner()
    out = tmp_path / "given"
    res = runner.invoke(
        process,
        [
            "--ins",
            ins,
            "--gnss",
            gnss,
            "--out",
            str(out),
            "--offset",
            "3.25",
            "--lever-arm",
            "0,0,0",
            "--model",
            "3d",
            "--no-pdf",
            "-q",
        ],
    )
    assert res.exit_code == 0, res.output
    rep = json.loads((out / "report.json").read_text())
    assert rep["alignment"]["method"] == "given"
    assert rep["alignment"]["ins_to_reference_offset_s"] == pytest.approx(3.25)
    # a malformed lever arm and an unknown topic are refused before anything is written
    res = runner.invoke(process, ["--ins", ins, "--out", str(tmp_path / "x"), "--lever-arm", "1,2"])
    assert res.exit_code == 2 and "X,Y,Z" in res.output
    from navcert.cli import main

    with pytest.raises(SystemExit) as info:
        main(
            [
                "process",
                "--ins",
                ins,
                "--gnss",
                gnss,
                "--ins-topic",
                "NOPE1",
                "--out",
                str(tmp_path / "y"),
                "-q",
            ]
        )
    assert info.value.code == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_channel_model_leaves_body_axis_criteria_inconclusive(
    flight: tuple[Path, dict[str, float]], tmp_path: Path
) -> None:
    d, _ = flight
    crit = tmp_path / "crit.toml"
    crit.write_text(
        '[ins_class]\ngyro_drift = "0.01 deg/h"\n[criteria]\ngyro_drift = "0.05 deg/h"\n'
        'gyro_bias_body = "0.05 deg/h"\n'
    )
    outcome = process_flight(
        d / "flight.bin",
        None,
        tmp_path / "out",
        config_path=crit,
        options=ProcessOptions(model="channel", pdf=False),
    )
    rep = outcome.report
    assert rep["model"] == "channel" and "gyro_bias_x" not in rep["estimates"]
    res = {v["criterion"]: v for v in rep["verdicts"]}
    assert res["gyro_bias_x"]["result"] == "inconclusive"
    assert "not estimated by the channel model" in res["gyro_bias_x"]["reason"]
    assert res["gyro_drift_n"]["result"] in ("pass", "inconclusive", "fail")
    assert outcome.overall != "pass" and outcome.exit_code in (1, 2)
