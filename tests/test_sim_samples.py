"""The committed sample_logs/ still decode to what the generator (sim.samples) produces now."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ingest import read_log
from sim.samples import SAMPLE_DIR, SAMPLES, Sample, flight
from sim.verify import compare_logs, mismatches
from sim.write import adapt, plan_files

MAX_FILE_BYTES = 3_000_000
MAX_FOLDER_BYTES = 20_000_000


def _size(p: Path) -> int:
    return (
        sum(f.stat().st_size for f in p.rglob("*") if f.is_file())
        if p.is_dir()
        else p.stat().st_size
    )


@pytest.mark.parametrize("sample", SAMPLES, ids=[s.name for s in SAMPLES])
def test_sample_files_decode_to_the_generator_output(sample: Sample) -> None:
    folder = SAMPLE_DIR / sample.name
    assert folder.is_dir(), f"{folder} missing: run .venv/bin/python -m sim.samples"
    f = flight(sample)
    jobs = plan_files(f, sample.formats, sample.split, imu=False, gnss_formats=sample.gnss_formats)
    assert jobs
    for fmt, name, log in jobs:
        path = folder / name
        assert _size(path) < MAX_FILE_BYTES, name
        expected, _ = adapt(log, fmt)
        bad = mismatches(compare_logs(expected, read_log(path), fmt), fmt)
        assert bad == {}, f"{name}: {bad}"
    doc = json.loads((folder / "truth.json").read_text())
    assert doc["config"] == json.loads(json.dumps(sample.config.to_dict()))
    assert doc["gyro_bias_b_radps"] == pytest.approx(f.truth.injected["gyro_bias_b_radps"])
    assert doc["clock"] == json.loads(json.dumps(f.truth.clock.to_dict()))
    assert set(doc["files"]) == {name for _, name, _ in jobs}
    errors = pd.read_parquet(folder / "truth_errors.parquet")
    assert list(errors.columns) == list(f.truth.errors.columns)
    assert np.array_equal(errors["t_gps_ns"].to_numpy(), f.truth.errors["t_gps_ns"].to_numpy())
    for col in errors.columns.drop(
        "t_gps_ns"
    ):  # relative to each column's scale: libm may differ by an ulp
        want = f.truth.errors[col].to_numpy(np.float64)
        scale = float(np.max(np.abs(want))) or 1.0
        got = errors[col].to_numpy(np.float64)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * scale, err_msg=col)


def test_sample_folder_is_small() -> None:
    assert _size(SAMPLE_DIR) < MAX_FOLDER_BYTES
