"""``align`` on the real third-party logs (read in place through the ``real_logs`` fixture)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from align import AlignmentError, AlignOptions, AlignWarningKind, align
from align.clock import nominal_gps_ns
from ingest import ClockKind, read_log


def test_dataflash_log171_known_clock_with_gps_latency(real_logs: Path) -> None:
    log = read_log(real_logs / "ardupilot_bin" / "dronekit_la_log171.bin")
    pair = align(log)
    c = pair.clock
    assert c.method == "link" and abs(c.offset_s) < 1e-3  # one recorder: boot ↔ GPS link
    # valid: 3D fix, and the EKF has a position (it has none for the first ~50 s)
    assert 1100 < len(pair) < 1200 and 900 < int(pair.valid.sum()) < 1100
    assert pair.rejected == {"fix type": 161}  # Status < 3 before the receiver's 3D fix
    msgs = [w.message for w in pair.warnings]
    # ArduPilot stamps GPS records on arrival: the motion sees the GNSS latency
    latency = [m for m in msgs if "motion says" in m]
    assert latency, msgs
    assert any(w.kind == AlignWarningKind.CLOCK_JUMP for w in pair.warnings)
    v = pair.valid
    rms = np.sqrt(np.nanmean(pair.dpos_ned_m[v] ** 2, axis=0))
    assert np.all(rms < [2.0, 2.0, 5.0])  # EKF vs GPS: metres, both heights above MSL
    assert not any("datums" in m for m in msgs)


def test_dataflash_spark404_short_log(real_logs: Path) -> None:
    pair = align(read_log(real_logs / "ardupilot_bin" / "spark404_dataflashlog_log.bin"))
    assert pair.clock.method == "link" and len(pair) == 254 and pair.valid.all()
    assert pair.sigma_pos_ned_m[0, 0] > 0  # GPA accuracies used
    assert any(w.kind == AlignWarningKind.SHORT_OVERLAP for w in pair.warnings)


def test_tlog_sitl_shared_clock_and_estimated_offset_of_a_split_reference(
    real_logs: Path,
) -> None:
    log = read_log(real_logs / "mavlink_tlog" / "uavlogviewer_vtol_sitl.tlog")
    pair = align(log)
    assert pair.clock.method == "shared_clock"
    assert 780 < int(pair.valid.sum()) <= len(pair)
    assert any(w.kind == AlignWarningKind.OUTAGE for w in pair.warnings)
    assert np.isnan(pair.dvel_ned_mps[:, 2]).all()  # GPS_RAW_INT has no vertical velocity
    check = next(w.message for w in pair.warnings if "motion says" in w.message)
    motion_s = float(check.split("motion says ")[1].split(" ")[0])
    assert 0.1 < motion_s < 0.3  # SITL's simulated GPS delay
    # The same reference as if from a separate GPS-time recorder 4.321 s off: estimated.
    gnss = log.gnss
    assert gnss is not None
    conv = nominal_gps_ns(gnss, log.clock_links)
    assert conv.t_gps_ns is not None
    shifted = gnss.data.assign(t_ns=conv.t_gps_ns + 4_321_000_000)
    split = replace(log, gnss=replace(gnss, data=shifted, clock=ClockKind.GPS, clock_id="ref:gps"))
    est = align(split)
    assert est.clock.method == "estimated"
    assert abs(est.clock.offset_s - (4.321 + motion_s)) < 0.02
    assert est.clock.ambiguity < 0.5


def test_tlog_gps_never_fixed_is_a_clear_error(real_logs: Path) -> None:
    log = read_log(real_logs / "mavlink_tlog" / "dronekit_la_fs-batt.tlog")
    with pytest.raises(AlignmentError, match=r"dronekit_la_fs-batt.tlog.*no GNSS.*never"):
        align(log)


def test_ros1_bag_without_ins_position(real_logs: Path) -> None:
    log = read_log(real_logs / "ros1_bag" / "robot_localization_test1.bag")
    assert log.ins is not None and log.gnss is not None
    with pytest.raises(AlignmentError, match="has no position"):
        align(log)


def test_truncated_log_has_too_few_epochs(real_logs: Path) -> None:
    log = read_log(real_logs / "bad_input" / "ardupilot_bin_truncated" / "amc_backend_log_80k.bin")
    with pytest.raises(AlignmentError, match=r"amc_backend_log_80k.bin: only 1 usable"):
        align(log, AlignOptions())
