"""The run configuration: one TOML file, checked with units, resolved, recorded and hashed.

Unit tier: every section is shown, keys and units are checked (the error names the file and
the key), a criteria-only file means what it meant, the commented default file reads back to
the built-in configuration, flags and manifest entries override the file. End to end, on a
short simulated flight: a file changing the gyro bias prior or the lever arm changes
report.json's ``config``, its ``config_sha256`` and the estimate, and the same file given to
``batch`` gives the same report.json as ``process``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

import sim
from navcert.batch.discover import ManifestError, discover
from navcert.batch.runner import BatchOptions, flight_config, job_key, run_batch
from navcert.cli import cli
from navcert.config import flag_patch, load_run_config, resolve
from navcert.config.run import TOP_KEYS
from navcert.config.template import init_text, to_toml
from navcert.pipeline import ProcessOptions, process_flight, smoother_options
from report.criteria import load_criteria
from report.errors import ConfigError

DEG_PER_H = 3.141592653589793 / 180.0 / 3600.0


def _write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_config_show_json_lists_every_section() -> None:
    res = CliRunner().invoke(cli, ["config", "show", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    assert list(doc["config"]) == list(TOP_KEYS)
    for section in ("criteria", "ins_class", "loop", "estimator", "alignment", "roles"):
        assert doc["config"][section], section
    assert doc["config"]["estimator"]["gyro_bias_sigma0_deg_per_h"] == 0.02
    assert doc["config"]["vertical"]["model"] == "identify"
    assert doc["config"]["alignment"]["lever_arm_b_m"] == [0.0, 0.0, 0.0]
    assert "sigma_h_m" in doc["config"]["reference"]
    assert doc["config_sha256"] == load_run_config().sha256


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[estimator]\ngyro_bias_sigma0_rad_per_s = 1\n", "mean 'gyro_bias_sigma0_deg_per_h'"),
        ("[estimator]\ngyro_bias_sigma0_deg_per_h = \"0.1 deg/h\"\n", "expected a finite number"),
        ("[estimator]\ngyro_bias_sigma0_deg_per_h = -1.0\n", "must be positive"),
        ("[alignment]\nlever_arm_b_m = [1.0, 2.0]\n", "expected three numbers"),
        ("[estimator]\nkalman_engine = \"gpu\"\n", "is not one of compiled, numpy"),
        ("[estimatr]\ngate_sigma = 4\n", "key 'estimatr': unknown key"),
        ("[ins_class]\ngyro_drift = \"0.01 furlong/h\"\n", "unknown unit 'furlong/h'"),
        ("[reference]\nsigma_h_m = 0\n", "reference.sigma_h_m': must be positive"),
    ],
)  # fmt: skip
def test_unknown_key_unit_or_value_names_the_file_and_key(
    tmp_path: Path, text: str, message: str
) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError, match=message) as err:
        load_run_config(path)
    assert str(path) in str(err.value)


def test_criteria_only_file_keeps_its_meaning(tmp_path: Path) -> None:
    text = '[ins_class]\ngyro_drift = "0.1 deg/h"\n[criteria]\ntilt = "2 arcmin"\n'
    path = _write(tmp_path, text)
    cfg = load_run_config(path)
    old = load_criteria(path)
    assert cfg.criteria == old  # the same parse, the same file hash
    assert cfg.estimator == smoother_options(old, ProcessOptions())
    # a file without [ins_class] and [criteria] takes the packaged acceptance criteria
    only = load_run_config(_write(tmp_path, "[alignment]\nlever_arm_b_m = [1, 0, 0]\n", "a.toml"))
    assert only.criteria.criteria == load_criteria().criteria
    assert only.alignment.lever_arm_b_m == (1.0, 0.0, 0.0)


def test_init_file_and_show_output_read_back_to_the_same_configuration(tmp_path: Path) -> None:
    default = load_run_config()
    init = _write(tmp_path, init_text(), "init.toml")
    assert load_run_config(init).sha256 == default.sha256
    custom = load_run_config(
        _write(tmp_path, "[estimator]\ngyro_bias_sigma0_deg_per_h = 0.5\n", "g.toml")
    )
    assert custom.estimator.gyro_bias_sigma0_radps == pytest.approx(0.5 * DEG_PER_H)
    shown = _write(tmp_path, to_toml(custom.document), "shown.toml")
    again = load_run_config(shown)
    assert again.sha256 == custom.sha256 and again.estimator == custom.estimator
    assert resolve(json.loads(json.dumps(custom.document)), "json").sha256 == custom.sha256
    res = CliRunner().invoke(cli, ["config", "init", str(init)])
    assert res.exit_code != 0 and "already exists" in str(res.exception)


def test_flags_override_the_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "[alignment]\nlever_arm_b_m = [1, 2, 3]\ngiven_offset_s = 0.5\n")
    base = load_run_config(path)
    patched = load_run_config(
        path, patches=[("command line", flag_patch(lever_arm_b_m=(0, 0, -1), ins_kind="free"))]
    )
    assert base.alignment.lever_arm_b_m == (1.0, 2.0, 3.0)
    assert patched.alignment.lever_arm_b_m == (0.0, 0.0, -1.0)
    assert patched.alignment.given_offset_s == 0.5
    assert patched.criteria.solution.stated == "free"
    assert patched.criteria.solution.stated_by == "command line"
    assert patched.sha256 != base.sha256


def test_manifest_entry_sections_override_the_batch_file(tmp_path: Path) -> None:
    (tmp_path / "a.bin").write_bytes(b"x")
    (tmp_path / "b.bin").write_bytes(b"x")
    (tmp_path / "flights.toml").write_text(
        '[[flight]]\nid = "A"\nins = "a.bin"\n[flight.alignment]\nlever_arm_b_m = [0.5, 0, -1]\n'
        '[[flight]]\nid = "B"\nins = "b.bin"\n',
        encoding="utf-8",
    )
    jobs = {j.flight_id: j for j in discover(tmp_path)}
    cfg = _write(tmp_path, "[alignment]\nlever_arm_b_m = [2, 0, 0]\n", "arch.toml")
    opts = BatchOptions(workers=1, config_path=cfg)
    assert flight_config(jobs["A"], opts).alignment.lever_arm_b_m == (0.5, 0.0, -1.0)
    assert flight_config(jobs["B"], opts).alignment.lever_arm_b_m == (2.0, 0.0, 0.0)
    assert job_key(jobs["B"], opts) != job_key(jobs["B"], BatchOptions(workers=1))
    # the entry wins over the archive-wide file: A is the same under both
    assert job_key(jobs["A"], opts) == job_key(jobs["A"], BatchOptions(workers=1))
    (tmp_path / "flights.toml").write_text(
        '[[flight]]\nins = "a.bin"\n[flight.alignment]\nlever_arm_m = [0, 0, 0]\n',
        encoding="utf-8",
    )
    with pytest.raises(ConfigError, match=r"entry 1: key 'alignment.lever_arm_m'"):
        discover(tmp_path)
    (tmp_path / "flights.toml").write_text('[[flight]]\nins = "a.bin"\nlever = 1\n', "utf-8")
    with pytest.raises(ManifestError, match="unknown key 'lever'"):
        discover(tmp_path)


# --- end to end ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("runcfg")
    cfg = sim.SimConfig(
        profile="racetrack",
        duration_s=300.0,
        seed=5,
        imu_rate_hz=50.0,
        ins_rate_hz=10.0,
        gnss_rate_hz=2.0,
    )
    (path,) = sim.write_flight(sim.simulate(cfg), root, ["dataflash"], imu=False, truth=False)
    return path.resolve()


def _process(flight: Path, out: Path, config: Path | None) -> dict[str, Any]:
    opts = ProcessOptions(pdf=False, model="3d")
    return process_flight(flight, None, out, config_path=config, options=opts).report


def test_gyro_prior_and_lever_arm_reach_the_report_and_the_estimate(
    flight: Path, tmp_path: Path
) -> None:
    base = _process(flight, tmp_path / "base", None)
    gyro = _write(tmp_path, "[estimator]\ngyro_bias_sigma0_deg_per_h = 5.0\n", "gyro.toml")
    lever = _write(tmp_path, "[alignment]\nlever_arm_b_m = [3.0, 0.0, -2.0]\n", "lever.toml")
    with_gyro = _process(flight, tmp_path / "gyro", gyro)
    with_lever = _process(flight, tmp_path / "lever", lever)
    three_d = load_run_config(patches=[("command line", flag_patch(model="3d"))])
    assert base["config_sha256"] == three_d.sha256 != load_run_config().sha256
    assert base["config"]["resolved"] == json.loads(json.dumps(three_d.document))
    for rep, (section, key, value) in (
        (with_gyro, ("estimator", "gyro_bias_sigma0_deg_per_h", 5.0)),
        (with_lever, ("alignment", "lever_arm_b_m", [3.0, 0.0, -2.0])),
    ):
        assert rep["config"]["resolved"][section][key] == value
        assert base["config"]["resolved"][section][key] != value
        assert rep["config_sha256"] != base["config_sha256"]
        assert rep["config"]["path"] != base["config"]["path"]
        moved = [
            n
            for n, e in rep["estimates"].items()
            if e["value"] != base["estimates"][n]["value"]
            or e["sigma"] != base["estimates"][n]["sigma"]
        ]
        assert moved, f"{section}.{key} changed no estimate"
    gb = "gyro_bias_x"
    assert with_gyro["estimates"][gb]["sigma"] > base["estimates"][gb]["sigma"]


def _stable(rep: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in rep.items() if k != "created_utc"}


def test_batch_gives_the_same_report_as_process(flight: Path, tmp_path: Path) -> None:
    cfg = _write(
        tmp_path,
        '[ins_class]\ngyro_drift = "0.01 deg/h"\n[criteria]\ntilt = "1 arcmin"\n'
        "[estimator]\naccel_bias_sigma0_ug = 300\n[alignment]\nlever_arm_b_m = [1.0, 0.0, -0.5]\n",
    )
    direct = _process(flight, tmp_path / "direct", cfg)
    archive = tmp_path / "archive"
    archive.mkdir()
    (archive / "flights.toml").write_text(
        f'[[flight]]\nid = "F"\nins = "{flight}"\n', encoding="utf-8"
    )
    results = tmp_path / "results"
    opts = BatchOptions(
        workers=1, pdf=False, progress=False, model="3d", config_path=cfg, allow_outside=True
    )
    summary = run_batch(archive, results, opts)
    assert summary.processed == ["F"], summary.failed
    batch = json.loads((results / "flights" / "F" / "report.json").read_text(encoding="utf-8"))
    assert _stable(batch) == _stable(direct)
    outcome = json.loads((results / "flights" / "F" / "outcome.json").read_text("utf-8"))
    assert outcome["config_sha256"] == direct["config_sha256"]
    again = run_batch(archive, results, opts)
    assert again.skipped == ["F"]


def test_reference_accuracy_overrides_the_stated_one(flight: Path) -> None:
    import numpy as np

    from align import AlignOptions, align
    from ingest.registry import load_flight

    log = load_flight(flight)
    plain = align(log, AlignOptions())
    forced = align(
        log,
        AlignOptions(
            reference_sigma_h_m=4.0, reference_sigma_v_m=6.0, reference_sigma_replace=True
        ),
    )
    s_h, s_v = forced.sigma_pos_ned_m[:, 0], forced.sigma_pos_ned_m[:, 2]
    assert np.all((s_h >= 4.0) & (s_h < 4.01)) and np.all((s_v >= 6.0) & (s_v < 6.01))
    assert not np.allclose(plain.sigma_pos_ned_m[:, 0], s_h)
    # without replace_stated the stated accuracies stay where the log has them
    kept = align(log, AlignOptions(reference_sigma_h_m=4.0))
    np.testing.assert_array_equal(kept.sigma_pos_ned_m, plain.sigma_pos_ned_m)
