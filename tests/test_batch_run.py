"""Batch runs on an archive of simulated flights: outputs, catalog, skip, rerun, kill -9, Dask.

The archive: 8 short simulated flights in a mix of formats (single-file and INS/reference
pairs) plus one corrupted file. Flights are short (a few minutes, low rates) to keep CI fast.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import sim
from navcert.batch.campaign import write_campaign
from navcert.batch.catalog import query
from navcert.batch.runner import BatchOptions, run_batch, safe_name
from navcert.cli import cli as cli_group

FORMATS_SINGLE = ["dataflash", "tlog", "mcap", "ros1", "ros2"]


def _flight(seed: int) -> object:
    cfg = sim.SimConfig(
        profile="racetrack",
        duration_s=240.0,
        seed=seed,
        imu_rate_hz=50.0,
        ins_rate_hz=10.0,
        gnss_rate_hz=2.0,
        clock_offset_s=1.5 + 0.1 * seed,
    )
    return sim.simulate(cfg)


@pytest.fixture(scope="module")
def archive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("archive")
    for i, fmt in enumerate(FORMATS_SINGLE):  # 5 flights, one file each
        sim.write_flight(
            _flight(10 + i), root / "single", [fmt], stem=f"F{i:02d}", imu=False, truth=False
        )
    pairs = [("dataflash", "tlog"), ("tlog", "ros1"), ("mcap", "dataflash")]
    for j, (fi, fg) in enumerate(pairs):  # 3 flights, INS and reference in two formats
        sim.write_flight(
            _flight(20 + j),
            root / "pairs",
            [fi],
            split=True,
            gnss_formats=[fg],
            stem=f"P{j}",
            imu=False,
            truth=False,
        )
    (root / "bad").mkdir()
    good = (root / "single" / "F00.bin").read_bytes()
    noise = np.random.default_rng(7).integers(0, 256, 200_000, dtype=np.uint8).tobytes()
    (root / "bad" / "corrupt.bin").write_bytes(good[:300] + noise)
    return root


def _flights(results: Path) -> dict[str, tuple[str, str | None, str | None]]:
    _, rows = query(results, "SELECT flight_id, status, overall, last_action FROM flights")
    return {r[0]: (r[1], r[2], r[3]) for r in rows}


def test_batch_processes_skips_and_reruns(archive: Path, tmp_path: Path) -> None:
    results = tmp_path / "results"
    opts = BatchOptions(workers=2, pdf=False)
    s1 = run_batch(archive, results, opts)
    assert s1.found == 9
    assert sorted(s1.failed) == ["bad/corrupt"], s1.failed
    assert "bad/corrupt" in s1.failed and "corrupt.bin" in s1.failed["bad/corrupt"]
    assert len(s1.processed) == 8 and s1.exit_code == 1
    rows = _flights(results)
    assert len(rows) == 9
    assert rows["bad/corrupt"][0] == "failed"
    for fid in s1.processed:
        assert rows[fid][0] == "ok" and rows[fid][1] in {"pass", "fail", "inconclusive"}
        out = results / "flights" / safe_name(fid)
        report = json.loads((out / "report.json").read_text())
        assert (out / "outcome.json").is_file() and (out / "estimate.parquet").is_file()
        assert report["schema"] == "navcert.report/1"
    _, shas = query(results, "SELECT DISTINCT config_sha256 FROM flights WHERE status = 'ok'")
    assert shas == [(report["config_sha256"],)]  # the batch's key hashes what the report names
    _, est = query(results, "SELECT count(DISTINCT flight_id) FROM estimates")
    assert est == [(8,)]

    page = write_campaign(results).read_text()  # the campaign view over the catalog
    assert page.count("<svg") >= 4 and "gyro_drift_n" in page and "accel_bias_e" in page
    assert "bad/corrupt" in page and "processing failed" in page
    cli = CliRunner().invoke(
        cli_group, ["catalog", str(results), "SELECT count(*) AS n FROM flights", "--csv"]
    )
    assert cli.exit_code == 0 and cli.output.splitlines() == ["n", "9"]

    s2 = run_batch(archive, results, opts)  # nothing changed: everything good is skipped
    assert sorted(s2.skipped) == sorted(s1.processed) and not s2.processed
    assert all(v[2] in {"skipped", "failed"} for v in _flights(results).values())

    # a comment is no assumption: the resolved configuration, its hash and the key stay
    default = Path(__import__("report").__file__).parent / "default_criteria.toml"
    same = tmp_path / "same.toml"
    same.write_text(default.read_text() + "\n# changed\n")
    s_same = run_batch(archive, results, BatchOptions(workers=2, pdf=False, config_path=same))
    assert sorted(s_same.skipped) == sorted(s1.processed) and not s_same.processed

    cfg = tmp_path / "strict.toml"  # changed criteria: every flight's verdicts are redone
    cfg.write_text(default.read_text().replace("confidence = 0.95", "confidence = 0.9"))
    s3 = run_batch(archive, results, BatchOptions(workers=2, pdf=False, config_path=cfg))
    assert sorted(s3.processed) == sorted(s1.processed)
    _, n = query(results, "SELECT count(*), count(DISTINCT flight_id) FROM flights")
    assert n == [(9, 9)]


def test_killed_run_resumes_without_loss(archive: Path, tmp_path: Path) -> None:
    results = tmp_path / "results"
    cmd = [
        sys.executable,
        "-m",
        "navcert",
        "batch",
        str(archive),
        "--out",
        str(results),
        "--workers",
        "1",
        "--no-pdf",
        "--quiet",
    ]
    proc = subprocess.Popen(cmd, start_new_session=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        done = list((results / "flights").glob("*/outcome.json")) if results.exists() else []
        if len(done) >= 2:
            break
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    first = {
        p.parent.name: json.loads(p.read_text())["processed_utc"]
        for p in (results / "flights").glob("*/outcome.json")
    }
    assert len(first) >= 2
    rerun = subprocess.run([*cmd], capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 1, rerun.stderr  # the corrupt file fails, the rest succeed
    rows = _flights(results)
    assert len(rows) == 9
    _, dup = query(results, "SELECT count(*) - count(DISTINCT flight_id) FROM flights")
    assert dup == [(0,)]
    for name, stamp in first.items():  # completed before the kill: not redone
        if name != safe_name("bad/corrupt"):  # (failed flights are retried)
            assert (
                json.loads((results / "flights" / name / "outcome.json").read_text())[
                    "processed_utc"
                ]
                == stamp
            )
    assert not list((results / ".staging").glob("*")) if (results / ".staging").exists() else True


def test_dask_cluster_survives_a_killed_worker(archive: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    results = tmp_path / "results"
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            worker_class=distributed.Nanny,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        pids = list(client.run(os.getpid).values())
        import threading

        def kill_one() -> None:  # once the first flight is done, kill a worker mid-batch
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                if list((results / "flights").glob("*/outcome.json")) if results.exists() else []:
                    os.kill(pids[0], signal.SIGKILL)
                    return
                time.sleep(0.1)

        t = threading.Thread(target=kill_one)
        t.start()
        summary = run_batch(
            archive, results, BatchOptions(scheduler=cluster.scheduler_address, pdf=False)
        )
        t.join()
    assert summary.found == 9
    assert sorted(summary.failed) == ["bad/corrupt"]
    assert len(summary.processed) == 8
    assert len(_flights(results)) == 9
