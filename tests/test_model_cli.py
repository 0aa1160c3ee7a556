"""``navcert sensitivity``: text and JSON output, unit conversion at the edge, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from estimate.model import (
    FREE_INERTIAL,
    Gains,
    LoopParams,
    check_gains,
    design_gains,
    schuler_rate,
    step_response,
)
from navbase.units import DEG_PER_H_TO_RAD_PER_S, RAD_TO_ARCSEC, UG_TO_MPS2
from navcert.cli import cli, main


def _run(*args: str) -> str:
    result = CliRunner().invoke(cli, ["sensitivity", *args])
    assert result.exit_code == 0, result.output
    return result.output


def _json(*args: str) -> dict:
    return json.loads(_run(*args, "--json"))


def test_text_output_has_every_part() -> None:
    out = _run()
    assert "Loop: free" in out
    assert "free inertial" in out  # gain-check warning
    assert "∂ΔS/∂ΔSc" in out and "3.07e-10" in out and "exactly 1" in out
    assert "1353 m" in out and "4654 m" in out  # 0.01 °/h, free inertial, 1 h and 4 h
    assert "Variance budget" in out
    assert "does NOT hold over the flight (RMS)" in out


def test_json_free_inertial_matches_model() -> None:
    rep = _json("--times", "1h,4h", "--gyro-drift", "0.01", "--accel-bias", "25")
    assert rep["times_s"] == [3600.0, 14400.0]
    assert rep["steady_state"] is None and "not asymptotically stable" in rep["steady_state_note"]
    r = step_response(np.array([3600.0, 14400.0]), "gyro_drift", FREE_INERTIAL, LoopParams())
    np.testing.assert_allclose(rep["sensitivity"]["gyro_drift"]["pos_per_unit"], r.pos_m)
    rank = rep["budget"]["pos"]["ranking"][1]
    assert rank[0]["source"] == "gyro_drift"
    assert rank[0]["value"] == pytest.approx(4654, rel=1e-3)
    assert rep["sigmas_si"]["gyro_drift"] == pytest.approx(0.01 * DEG_PER_H_TO_RAD_PER_S)
    assert rep["sigmas_si"]["accel_bias"] == pytest.approx(25 * UG_TO_MPS2)
    over = rep["verdict"]["over_flight"]
    assert over["dominant_pos"] == "gyro_drift" and over["dominant_tilt"] == "accel_bias"
    assert len(rep["paper_values"]) == 9


def test_poorer_gyro_makes_paper_conclusion_hold() -> None:
    rep = _json("--gyro-drift", "0.1")
    assert rep["verdict"]["over_flight"]["holds"] is True


def test_designed_and_paper_loops() -> None:
    rep = _json("--loop", "designed", "--omega0-fraction", "0.01")
    g = design_gains(0.01 * schuler_rate(), LoopParams())
    assert rep["loop"]["K2_per_m"] == pytest.approx(g.K2_per_m)
    assert rep["gain_check"]["stable"] is True
    assert rep["gain_check"]["radius_limit_m"] == pytest.approx(637.06, abs=0.1)
    assert rep["steady_state"]["tilt"]["accel_bias"] == pytest.approx(1 / 9.81)
    rep = _json("--loop", "paper-printed")
    assert rep["gain_check"]["stable"] is False
    assert rep["gain_check"]["period_s"] / 60 == pytest.approx(59.4, abs=0.05)
    assert any("unstable position channel" in w for w in rep["gain_check"]["warnings"])
    rep = _json("--loop", "paper-design")
    assert rep["loop"]["K3_per_s"] == pytest.approx(-6.2040e-10, rel=1e-4)


def test_explicit_gains_speed_and_extra_sigmas() -> None:
    rep = _json(
        "--gains", "1e-3,1e-7,5e-4", "--speed", "250", "--times", "90min",
        "--sigma", "radius_error=2000", "--sigma", "gnss_pos_error=0.5",
    )  # fmt: skip
    assert rep["loop"]["name"] == "gains" and rep["params"]["V_mps"] == 250.0
    poles = check_gains(Gains(1e-3, 1e-7, 5e-4), LoopParams(V_mps=250.0)).poles
    assert rep["gain_check"]["poles_per_s"] == [[p.real, p.imag] for p in poles]
    sources = {r["source"] for r in rep["budget"]["pos"]["ranking"][0]}
    assert sources == {"gyro_drift", "accel_bias", "radius_error", "gnss_pos_error"}
    assert rep["times_s"] == [5400.0]


def test_tilt_shown_in_arcsec() -> None:
    rep = _json("--times", "2h")
    tilt_acc = next(r for r in rep["budget"]["tilt"]["ranking"][0] if r["source"] == "accel_bias")
    text = _run("--times", "2h")
    assert f"accel_bias {tilt_acc['value'] * RAD_TO_ARCSEC:.4g}″" in text


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--times", "2hours"], "not a time"),
        (["--gains", "1,2"], "expected K1,K2,K3"),
        (["--sigma", "bogus=1"], "SOURCE=VALUE"),
        (["--loop", "gains"], "needs --gains"),
    ],
)
def test_bad_arguments_are_usage_errors(args: list[str], message: str) -> None:
    result = CliRunner().invoke(cli, ["sensitivity", *args])
    assert result.exit_code == 2
    assert message in result.output


def test_model_error_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["sensitivity", "--loop", "designed", "--omega0-fraction", "-1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "navcert: error: omega0 must be finite and > 0" in err
    assert "Traceback" not in err
