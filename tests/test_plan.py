"""``navcert plan``: the plan file's errors, the issue's checks, the command and its outputs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from estimate.options import SmootherOptions
from navcert.cli import main
from plan.advice import shortest_addition
from plan.errors import PlanError
from plan.format import load_plan, parse_plan
from plan.prediction import predict
from plan.trajectory import duration_s, nominal_pair
from report.criteria import load_criteria

REPO = Path(__file__).resolve().parents[1]
PLANS = REPO / "sample_logs" / "plans"
OPTIONS = SmootherOptions(vertical="loop")


@pytest.mark.parametrize(
    ("doc", "key", "why"),
    [
        ({"leg": []}, "leg", "at least one"),
        ({"leg": [{"type": "loop"}]}, "leg[0].type", "expected one of"),
        ({"leg": [{"type": "straight"}]}, "leg[0].duration", "missing"),
        ({"leg": [{"type": "straight", "duration": 60}]}, "leg[0].duration", "unit is required"),
        ({"leg": [{"type": "straight", "duration": "60 m"}]}, "leg[0].duration", "expected time"),
        (
            {"leg": [{"type": "turn", "angle": "90 deg", "rate": "1 deg/s", "bank": "20 deg"}]},
            "leg[0].bank",
            "not both",
        ),
        ({"start": {"altitude": "1 km", "sped": "1 m/s"}, "leg": []}, "start.sped", "unknown key"),
        ({"reference": {"rate_hz": 0}, "leg": []}, "reference.rate_hz", "(0, 100]"),
        ({"leg": [{"type": "racetrack", "laps": 0, "leg": "1 min"}]}, "leg[0].laps", "≥ 1"),
    ],
)
def test_plan_errors_name_file_and_key(doc: dict[str, object], key: str, why: str) -> None:
    with pytest.raises(PlanError) as err:
        parse_plan(doc, "p.toml")
    assert f"p.toml: key '{key}'" in str(err.value)
    assert why in str(err.value)


def test_shorthands_expand_and_keep_heading() -> None:
    fp = parse_plan(
        {
            "leg": [
                {"type": "racetrack", "laps": 2, "leg": "2 min"},
                {"type": "s_turns", "count": 3, "angle": "90 deg", "leg": "1 min"},
                {"type": "straight", "heading": "90 deg", "duration": "1 min"},
            ]
        },
    )
    turns = [s.turn_deg for s in fp.segments if s.kind == "turn"]
    assert turns[:4] == [180.0] * 4  # two laps: two 180° turns each
    assert sum(turns[4:-1]) % 360.0 == pytest.approx(0.0)  # S-turns end on the entry heading
    assert turns[-1] == pytest.approx(90.0)
    assert duration_s(fp) > 4 * 120.0 + 4 * 120.0 + 5 * 60.0


def test_straight_north_drift_not_decidable_and_advice_decides_it() -> None:
    fp = load_plan(PLANS / "straight_north.toml")
    crit = load_criteria(None)
    cls = dict(crit.ins_sigmas_si)
    p = predict(nominal_pair(fp), OPTIONS, crit, cls, 0.9)
    drift = [c for c in p.criteria if c.key == "gyro_drift"]
    assert len(drift) == 2
    assert all(c.sigma >= 0.008 and not c.decidable for c in drift)
    assert {(c.a, c.b) for c in p.confounds} >= {
        ("gyro_drift_e", "heading"),
        ("tilt_n", "accel_bias_e"),
    }
    add = shortest_addition(fp, OPTIONS, crit, cls, 0.9)
    assert add is not None and add.prediction.all_decidable
    assert all(c.decidable for c in add.prediction.criteria if c.key == "gyro_drift")


def test_racetrack_tilt_and_all_default_criteria_decidable() -> None:
    fp = load_plan(PLANS / "racetrack_90min.toml")
    crit = load_criteria(None)
    p = predict(nominal_pair(fp), OPTIONS, crit, dict(crit.ins_sigmas_si), 0.9)
    assert 85 * 60 < p.duration_s < 95 * 60
    assert p.estimates["tilt_n_final"].sigma < 1.5 and p.estimates["tilt_e_final"].sigma < 1.5
    assert p.all_decidable, [(c.criterion, c.decidable_probability) for c in p.criteria]


def test_cli_writes_plan_json_and_html(tmp_path: Path) -> None:
    src = tmp_path / "p.toml"
    src.write_text(
        '[reference]\nrate_hz = 1\n[[leg]]\ntype = "straight"\nduration = "10 min"\n',
        encoding="utf-8",
    )
    with pytest.raises(SystemExit) as ex:
        main(["plan", str(src), "--out", str(tmp_path / "out"), "--quiet"])
    doc = json.loads((tmp_path / "out" / "plan.json").read_text(encoding="utf-8"))
    assert doc["schema"] == "navcert.plan/1"
    assert ex.value.code == (0 if doc["all_decidable"] else 1)
    c = doc["criteria"][0]
    assert set(c) >= {"criterion", "sigma", "limit", "unit", "decidable_probability", "decidable"}
    assert doc["estimates"]["gyro_drift_n"]["unit"] == "deg/h"
    assert {a["name"] for a in doc["alternatives"]} >= {"racetrack", "add_180_turns"}
    html = (tmp_path / "out" / "plan.html").read_text(encoding="utf-8")
    assert "data:image/png;base64," in html and "<script" not in html and "http" not in html
