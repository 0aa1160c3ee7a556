"""Criteria files: units parsed into SI; every mistake a ConfigError naming file and key."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from navbase.units import ARCMIN_TO_RAD, DEG_PER_H_TO_RAD_PER_S, NMI_TO_M, UG_TO_MPS2
from report.criteria import default_criteria_path, load_criteria
from report.errors import ConfigError
from report.quantity import UnitError, parse_quantity

GOOD = """
name = "test INS"
[decision]
confidence = 0.99
[ins_class]
gyro_drift = "0.1 deg/h"
accel_bias = "1 mg"
[loop]
kind = "designed"
omega0_fraction = 0.02
[criteria]
gyro_drift = "0.05 deg/h"
accel_bias = { limit = "200 ug" }
tilt = "2 arcmin"
radial_error_rate = { limit = "5 nmi/h", percentile = 50, min_time = "5 min" }
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "crit.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_default_file_parses_with_documented_limits() -> None:
    c = load_criteria()
    assert c.path == str(default_criteria_path())
    assert len(c.sha256) == 64
    limits = {x.key: x.limit_si for x in c.criteria}
    assert limits["gyro_drift"] == pytest.approx(0.01 * DEG_PER_H_TO_RAD_PER_S)
    assert limits["accel_bias"] == pytest.approx(100 * UG_TO_MPS2)
    assert limits["tilt"] == pytest.approx(1 * ARCMIN_TO_RAD)
    assert limits["radial_error_rate"] == pytest.approx(2 * NMI_TO_M / 3600)
    assert c.k == pytest.approx(1.6448536, rel=1e-6)
    assert c.ins_sigmas_si["gyro_drift"] == pytest.approx(0.01 * DEG_PER_H_TO_RAD_PER_S)
    assert c.loop.kind == "free"


def test_custom_file_units_tables_and_loop(tmp_path: Path) -> None:
    c = load_criteria(_write(tmp_path, GOOD))
    by = {x.key: x for x in c.criteria}
    assert c.name == "test INS"
    assert c.k == pytest.approx(2.3263479, rel=1e-6)
    assert c.ins_sigmas_si["accel_bias"] == pytest.approx(1000 * UG_TO_MPS2)
    assert by["accel_bias"].limit_si == pytest.approx(200 * UG_TO_MPS2)
    assert by["tilt"].limit_si == pytest.approx(2 * ARCMIN_TO_RAD)
    assert by["radial_error_rate"].percentile == 50
    assert by["radial_error_rate"].min_time_s == 300
    assert c.loop.kind == "designed" and c.loop.omega0_fraction == 0.02
    assert by["gyro_drift"].spec.estimates == ("gyro_drift_n", "gyro_drift_e")


@pytest.mark.parametrize(
    ("text", "key", "why"),
    [
        ('[criteria]\ngyro_drift = "0.01 deg/hr"', "criteria.gyro_drift", "unknown unit 'deg/hr'"),
        ("[criteria]\ngyro_drift = 0.01", "criteria.gyro_drift", "the unit is required"),
        ('[criteria]\ngyro_drift = "0.01 ug"', "criteria.gyro_drift", "has dimension acceleration"),
        ('[criteria]\ngyro_drfit = "0.01 deg/h"', "criteria.gyro_drfit", "unknown key"),
        (
            '[criteria]\ntilt = { limit = "1 arcmin", percentile = 9 }',
            "criteria.tilt.percentile",
            "unknown key",
        ),
        ('[criteria]\ntilt = { value = "1 arcmin" }', "criteria.tilt.value", "unknown key"),
        ('[criteria]\ntilt = "-1 arcmin"', "criteria.tilt", "must be positive"),
        ("[decision]\nconfidence = 1.5", "decision.confidence", "must be in"),
        ("[decision]\nconfidnce = 0.9", "decision.confidnce", "unknown key"),
        ('[ins_class]\ngyro = "0.01 deg/h"', "ins_class.gyro", "unknown key"),
        ('[loop]\nkind = "closed"', "loop.kind", "is not one of"),
        ('[loop]\nkind = "gains"\nK1_per_s = 1e-5', "loop", "needs K1_per_s"),
        ("[extra]\na = 1", "extra", "unknown key"),
    ],
)
def test_errors_name_file_and_key(tmp_path: Path, text: str, key: str, why: str) -> None:
    if "[ins_class]" not in text:
        text = '[ins_class]\ngyro_drift = "0.01 deg/h"\n' + text
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_criteria(p)
    msg = str(info.value)
    assert str(p) in msg
    assert f"key '{key}'" in msg
    assert why in msg


def test_unreadable_and_invalid_toml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_criteria(tmp_path / "absent.toml")
    p = _write(tmp_path, "[criteria\n")
    with pytest.raises(ConfigError, match=r"crit\.toml: not valid TOML"):
        load_criteria(p)


def test_ins_class_required(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="ins_class"):
        load_criteria(_write(tmp_path, '[criteria]\ntilt = "1 arcmin"\n'))


def test_sha256_is_of_the_file_bytes(tmp_path: Path) -> None:
    import hashlib

    p = _write(tmp_path, GOOD)
    assert load_criteria(p).sha256 == hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.mark.parametrize(
    ("text", "si"),
    [
        ("1 arcsec", math.pi / 180 / 3600),
        ("0.5 deg/h", 0.5 * math.pi / 180 / 3600),
        ("25 ug", 25e-6 * 9.80665),
        ("2 nmi/h", 2 * 1852 / 3600),
        ("1e-3 rad", 1e-3),
        ("+3 km", 3000.0),
    ],
)
def test_parse_quantity(text: str, si: float) -> None:
    assert parse_quantity(text).si == pytest.approx(si, rel=1e-12)


@pytest.mark.parametrize("text", ["", "deg/h", "1", "1 furlong", "nan deg", "1 2 m"])
def test_parse_quantity_rejects(text: str) -> None:
    with pytest.raises(UnitError):
        parse_quantity(text)
