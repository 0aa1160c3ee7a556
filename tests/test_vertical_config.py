"""The INS's vertical channel from the configuration: ``[vertical]`` in the criteria file and
``--vertical`` / ``--vertical-gains`` on ``navcert process``, recorded in the report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from estimate.options import SmootherOptions
from navcert.cli.process_cmd import process
from navcert.pipeline import VERTICAL_MODELS, ProcessOptions, smoother_options
from report.criteria import VERTICAL_MODELS as CRITERIA_VERTICAL_MODELS
from report.criteria import default_criteria_path, load_criteria
from report.errors import ConfigError

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "an148_20min" / "flight.bin"


def _criteria_with(tmp_path: Path, vertical: str) -> Path:
    text = default_criteria_path().read_text(encoding="utf-8")
    head, _, _ = text.partition("\n[vertical]")
    p = tmp_path / "crit.toml"
    p.write_text(head + "\n[vertical]\n" + vertical, encoding="utf-8")
    return p


def test_the_command_line_and_the_file_name_the_same_models() -> None:
    from estimate.vertical import KINDS

    assert VERTICAL_MODELS == CRITERIA_VERTICAL_MODELS
    assert set(VERTICAL_MODELS) == set(KINDS)


def test_default_is_identification() -> None:
    c = load_criteria()
    assert c.vertical.model == "identify" and c.vertical.gains is None
    opts = smoother_options(c, ProcessOptions())
    assert opts.vertical == SmootherOptions().vertical == "identify"


def test_stated_gains_mean_a_stated_loop(tmp_path: Path) -> None:
    p = _criteria_with(tmp_path, "k1_per_s = 0.0283\nk2_per_s2 = 4e-4\nk3_per_s3 = 0.0\n")
    c = load_criteria(p)
    assert c.vertical.model == "loop" and c.vertical.gains == (0.0283, 4e-4, 0.0)
    opts = smoother_options(c, ProcessOptions())
    assert (opts.vertical, opts.vertical_gains) == ("loop", (0.0283, 4e-4, 0.0))
    # the command line wins over the file
    cli = smoother_options(c, ProcessOptions(vertical="gnss_height", vertical_gains=(1, 2, 3)))
    assert (cli.vertical, cli.vertical_gains) == ("gnss_height", (1.0, 2.0, 3.0))
    tau = load_criteria(_criteria_with(tmp_path, 'model = "loop"\nbaro_time_constant = "2 min"\n'))
    assert smoother_options(tau, ProcessOptions()).baro_time_constant_s == 120.0


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ('model = "second"\n', "vertical.model"),
        ("k1_per_s = 0.1\n", "need all of k1_per_s"),
        ('model = "free"\nk1_per_s = 0.1\nk2_per_s2 = 0.1\nk3_per_s3 = 0\n', "takes no loop gains"),
        ("k1_per_s = -0.1\nk2_per_s2 = 0.1\nk3_per_s3 = 0\n", "cannot be negative"),
        ("tau = 100\n", "tau"),
    ],
)
def test_mistakes_name_the_file_and_key(tmp_path: Path, text: str, why: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_criteria(_criteria_with(tmp_path, text))
    assert "crit.toml" in str(err.value) and why in str(err.value)


def test_gains_from_the_command_line_are_used_and_recorded(tmp_path: Path) -> None:
    out = tmp_path / "out"
    gains = "0.06,0.0012,8e-6"  # a third-order loop with τ = 50 s (3/τ, 3/τ², 1/τ³)
    res = CliRunner().invoke(
        process,
        ["--ins", str(SAMPLE), "--out", str(out), "--no-pdf", "-q", "--vertical-gains", gains],
    )
    assert res.exit_code in (0, 1, 2), res.output
    vm = json.loads((out / "report.json").read_text())["vertical_model"]
    assert vm["decided_by"] == "config" and vm["kind"] == "loop"
    assert (vm["k1_per_s"], vm["k2_per_s2"], vm["k3_per_s3"]) == (0.06, 0.0012, 8e-6)
    bad = CliRunner().invoke(
        process, ["--ins", str(SAMPLE), "--out", str(out), "--vertical-gains", "1,2"]
    )
    assert bad.exit_code == 2 and "K1,K2,K3" in bad.output


def test_batch_takes_the_vertical_from_flag_and_manifest(tmp_path: Path) -> None:
    """``navcert batch --vertical-gains`` for every flight, a manifest entry's ``vertical`` /
    ``vertical_gains`` win for its flight; both are in the job key (a change reprocesses) and
    mistakes in the manifest name the file and the entry."""
    import sim
    from navcert.batch.discover import ManifestError, discover
    from navcert.batch.runner import BatchOptions, job_key
    from navcert.cli.batch_cmd import batch

    archive = tmp_path / "archive"
    cfg = sim.SimConfig(profile="racetrack", duration_s=240.0, seed=3, imu_rate_hz=50.0,
                        ins_rate_hz=10.0, gnss_rate_hz=2.0)  # fmt: skip
    flight = sim.simulate(cfg)
    sim.write_flight(flight, archive, ["tlog"], stem="A", imu=False, truth=False)
    sim.write_flight(flight, archive, ["tlog"], stem="B", imu=False, truth=False)
    (archive / "flights.toml").write_text(
        '[[flight]]\nins = "A.tlog"\n'
        '[[flight]]\nins = "B.tlog"\nvertical = "loop"\nvertical_gains = [0.0283, 4e-4, 0]\n',
        encoding="utf-8",
    )
    jobs = {j.flight_id: j for j in discover(archive)}
    assert jobs["B"].vertical == "loop" and jobs["B"].vertical_gains == (0.0283, 4e-4, 0.0)
    assert jobs["A"].vertical is None and jobs["A"].vertical_gains is None
    plain = BatchOptions(workers=1)
    assert job_key(jobs["A"], BatchOptions(workers=1, vertical="free")) != job_key(jobs["A"], plain)
    res = CliRunner().invoke(
        batch,
        [str(archive), "--out", str(tmp_path / "res"), "--workers", "1", "--no-pdf", "--quiet",
         "--model", "3d", "--vertical-gains", "0.06,0.0012,8e-6"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    got = {}
    for fid in ("A", "B"):
        doc = json.loads((tmp_path / "res" / "flights" / fid / "report.json").read_text())
        vm = doc["vertical_model"]
        assert vm["decided_by"] == "config" and vm["kind"] == "loop", vm
        got[fid] = (vm["k1_per_s"], vm["k2_per_s2"], vm["k3_per_s3"])
    assert got == {"A": (0.06, 0.0012, 8e-6), "B": (0.0283, 4e-4, 0.0)}
    for bad, why in [
        ('vertical = "kalman"', "vertical 'kalman' is not one of identify"),
        ("vertical_gains = [1, 2]", r"entry 1: vertical_gains must be \[k1, k2, k3\]"),
        ("vertical_gains = [0.1, -1, 0]", "vertical_gains must be"),
    ]:
        (archive / "flights.toml").write_text(f'[[flight]]\nins = "A.tlog"\n{bad}\n')
        with pytest.raises(ManifestError, match=why):
            discover(archive)
