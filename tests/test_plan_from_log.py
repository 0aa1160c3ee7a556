"""``navcert plan --from-log``: a recorded trajectory judged as a pattern, end to end.

A planned flight is simulated and written as a DataFlash log, then ``navcert plan --from-log``
reads it: its σ agree with the plan's own prediction and with what processing the same log
reports, and the comparison lists the straight leg equivalent to the log (whose σ are the
log's own, as the log *is* a straight leg) and the standard alternatives of the same duration,
which decide what the straight leg cannot. On a real log (``real_logs``): the command runs and
its σ agree with processing the log, except accel_bias_z, whose identified vertical loop the
prediction does not model (docs/plan.md).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from estimate.options import SmootherOptions
from navcert.cli import main
from navcert.pipeline import ProcessOptions, process_flight
from plan.format import parse_plan
from plan.prediction import predict
from plan.trajectory import nominal_pair, sim_config
from report.criteria import load_criteria
from sim import simulate, write_flight

pytestmark = pytest.mark.slow

PLAN = {
    "start": {"latitude": "50 deg", "longitude": "30 deg", "heading": "0 deg", "speed": "230 m/s"},
    "reference": {"rate_hz": 1},
    "leg": [{"type": "straight", "duration": "20 min"}],
}


def _plan_cli(args: list[str]) -> tuple[int, dict[str, Any]]:
    with pytest.raises(SystemExit) as ex:
        main(["plan", *args, "--quiet"])
    out = Path(args[args.index("--out") + 1])
    code = ex.value.code
    assert isinstance(code, int)
    return code, json.loads((out / "plan.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    fp = parse_plan(PLAN, "<test plan>")
    flight = simulate(sim_config(fp, seed=5, imu_rate_hz=20.0, ins_rate_hz=10.0))
    out = tmp_path_factory.mktemp("from_log")
    (path,) = write_flight(flight, out, ["dataflash"], truth=False)
    return path


def test_simulated_log_predicts_the_plan_and_the_processing(sim_log: Path, tmp_path: Path) -> None:
    code, doc = _plan_cli(["--from-log", str(sim_log), "--out", str(tmp_path / "plan")])
    assert doc["plan"]["source"] == "log" and doc["plan"]["path"] == str(sim_log)
    assert abs(doc["plan"]["duration_s"] - 1200.0) < 2.0
    assert doc["plan"]["reference_rate_hz"] == pytest.approx(1.0)
    assert code == (0 if doc["all_decidable"] else 1)
    # the same trajectory as the plan: the plan's own prediction
    fp = parse_plan(PLAN, "<test plan>")
    crit = load_criteria(None)
    opts = SmootherOptions(vertical="loop")
    pred = predict(nominal_pair(fp), opts, crit, dict(crit.ins_sigmas_si), 0.9)
    # and what processing the log reports
    process_flight(sim_log, None, tmp_path / "proc", options=ProcessOptions(pdf=False))
    rep = json.loads((tmp_path / "proc" / "report.json").read_text(encoding="utf-8"))
    assert [c["criterion"] for c in doc["criteria"]] == [v["criterion"] for v in rep["verdicts"]]
    bad = {}
    for name, e in doc["estimates"].items():
        if name == "accel_bias_z":  # the vertical loop: identified by processing, not predicted
            continue
        for what, ref in (("plan", pred.estimates[name].sigma), ("report", None)):
            ref = rep["estimates"][name]["sigma"] if ref is None else ref
            if not 0.9 <= e["sigma"] / ref <= 1.1:
                bad[f"{name} vs {what}"] = round(e["sigma"] / ref, 3)
    assert not bad, f"--from-log σ / reference σ outside [0.9, 1.1]: {bad}"
    # a 20-min straight leg north cannot decide the drifts
    drifts = {"gyro_drift_n", "gyro_drift_e"}
    assert drifts <= {c["criterion"] for c in doc["criteria"] if not c["decidable"]}
    # the comparison: the equivalent straight leg first, then the alternatives, same duration
    alts = {a["name"]: a for a in doc["alternatives"]}
    assert next(iter(alts)) == "straight_equivalent"
    assert {"racetrack", "add_180_turns", "heading_change_90", "s_turns"} <= alts.keys()
    for a in alts.values():
        assert abs(a["duration_s"] - doc["plan"]["duration_s"]) < 2.0, a["name"]
        assert list(a["criteria"]) == [c["criterion"] for c in doc["criteria"]]
    eq = alts["straight_equivalent"]["criteria"]
    for c in doc["criteria"]:
        if c["sigma"] is not None and c["criterion"] != "radial_error_rate":
            assert eq[c["criterion"]]["sigma"] == pytest.approx(c["sigma"], rel=0.05)
    assert drifts & set(alts["straight_equivalent"]["not_decidable"]) == drifts
    assert set(alts["racetrack"]["decidable"]) > set(alts["straight_equivalent"]["decidable"])
    assert doc["shortest_addition"] is None  # not searched after a recorded trajectory
    html = (tmp_path / "plan" / "plan.html").read_text(encoding="utf-8")
    assert "straight_equivalent" in html and "racetrack" in html


def test_real_log(real_logs: Path, tmp_path: Path) -> None:
    log = real_logs / "ardupilot_bin" / "dronekit_la_log171.bin"
    if not log.exists():
        pytest.skip(f"{log} is absent")
    code, doc = _plan_cli(["--from-log", str(log), "--out", str(tmp_path / "plan")])
    assert code == 1 and not doc["all_decidable"]  # 3 min of a hovering copter decides little
    assert doc["plan"]["source"] == "log" and 150.0 < doc["plan"]["duration_s"] < 250.0
    assert doc["plan"]["reference_rate_hz"] == pytest.approx(5.0, rel=0.01)
    assert any("median ground speed" in n for n in doc["notes"])
    assert doc["alternatives"] and doc["alternatives"][0]["name"] == "straight_equivalent"
    process_flight(log, None, tmp_path / "proc", options=ProcessOptions(pdf=False))
    rep = json.loads((tmp_path / "proc" / "report.json").read_text(encoding="utf-8"))
    assert [c["criterion"] for c in doc["criteria"]] == [v["criterion"] for v in rep["verdicts"]]
    ratios = {
        n: rep["estimates"][n]["sigma"] / e["sigma"]
        for n, e in doc["estimates"].items()
        if n != "accel_bias_z"
    }
    bad = {n: round(r, 3) for n, r in ratios.items() if not 0.9 <= r <= 1.1}
    assert not bad, f"processed σ / --from-log σ outside [0.9, 1.1]: {bad}"
