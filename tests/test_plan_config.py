"""``navcert plan --config`` takes a run configuration (its ``[estimator]`` priors and criteria),
and a criteria-only file as before."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from navcert.cli import cli

PLANS = Path(__file__).resolve().parents[1] / "sample_logs" / "plans"


def _drift_sigma(tmp_path: Path, name: str, config: Path | None) -> float:
    out = tmp_path / name
    args = ["plan", str(PLANS / "straight_north.toml"), "--out", str(out), "--no-advice"]
    res = CliRunner().invoke(cli, args + (["--config", str(config)] if config else []))
    assert res.exit_code in (0, 1), res.output
    doc = json.loads((out / "plan.json").read_text())
    row = next(c for c in doc["criteria"] if c["criterion"] == "gyro_drift_n")
    return float(row["sigma"])


def test_the_estimator_priors_of_a_run_configuration_reach_the_prediction(tmp_path: Path) -> None:
    default = _drift_sigma(tmp_path, "default", None)
    cfg = tmp_path / "run.toml"
    cfg.write_text("[estimator]\ngyro_bias_sigma0_deg_per_h = 0.001\n", encoding="utf-8")
    tight = _drift_sigma(tmp_path, "tight", cfg)
    assert default > 0.008  # the straight leg: drift confounded with heading
    assert tight < 0.0015 < default, (tight, default)
