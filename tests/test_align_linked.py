"""One-recorder tlogs whose streams carry two absolute clocks that no link joins: INS on
``time_boot_ms`` with SYSTEM_TIME (1 Hz) linking it to the autopilot's UTC, GPS_RAW_INT in the
receiver's UTC (``sim.write`` layout ``tlog_clock="linked"``; ``align.nominal``).

Flights are simulated in the test (seeded; IMU 50 Hz, INS 10 Hz, reference 5 Hz) and short.
Truth: the simulator's true GPS time of every INS record (``truth.errors.t_gps_ns``) and of
every fix, its flight-mean drifts, and the autopilot's UTC error it was told
(``system_time_error_s``). Tolerances: 3σ of the stated σ, as everywhere; time errors within
1 ms of the truth relation (the SYSTEM_TIME link's 1 ms ``time_boot_ms`` resolution).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from align import AlignmentError, AlignOptions, align
from align.pair import AlignedPair, AlignWarningKind
from ingest import ClockKind, FlightLog, read_log
from navbase.units import NS_PER_S
from sim import SimConfig, SimFlight, simulate, write_flight

#: the autopilot's UTC is this far ahead of the receiver's (s): within the 50 ms allowance
UTC_ERROR_S = 0.02


def _flight(profile: str, seed: int, duration_s: float = 600.0) -> SimFlight:
    return simulate(
        SimConfig(
            profile=profile,
            duration_s=duration_s,
            seed=seed,
            imu_rate_hz=50,
            ins_rate_hz=10,
            gnss_rate_hz=5,
            start_heading_deg=0.0,
            clock_drift_ppm=20.0,  # the INS boot crystal runs 20 ppm fast
            leg_s=200.0,
        )
    )


def _write(f: SimFlight, d: Path, error_s: float = UTC_ERROR_S) -> Path:
    write_flight(f, d, ("tlog",), imu=False, tlog_clock="linked", system_time_error_s=error_s)
    return d / "flight.tlog"


@pytest.fixture(scope="module")
def straight(tmp_path_factory: pytest.TempPathFactory) -> tuple[SimFlight, Path]:
    """10-minute straight northbound leg at constant speed: no usable motion."""
    f = _flight("straight", 7)
    return f, _write(f, tmp_path_factory.mktemp("straight"))


def _time_error_s(f: SimFlight, pair: AlignedPair) -> np.ndarray:
    """INS time as aligned minus the truth [s], per INS record (none dropped here)."""
    t_true = f.truth.errors["t_gps_ns"].to_numpy(np.int64)
    t_pair = pair.ins_full["t_gps_ns"].to_numpy(np.int64)
    assert t_pair.shape == t_true.shape
    out: np.ndarray = (t_pair - t_true) / NS_PER_S
    return out


def test_the_linked_layout_reads_back_as_two_unlinked_absolute_clocks(
    straight: tuple[SimFlight, Path],
) -> None:
    f, path = straight
    log = read_log(path)
    assert log.ins is not None and log.gnss is not None
    assert log.ins.clock is ClockKind.BOOT and log.ins.clock_id == f"{path}:boot"
    assert log.gnss.clock is ClockKind.UTC and log.gnss.clock_id == f"{path}:gnss_utc"
    links = {(lk.from_id, lk.to_id): lk for lk in log.clock_links}
    st = links[(f"{path}:boot", f"{path}:utc")]
    assert st.source == "SYSTEM_TIME" and np.all(np.diff(st.t_from_ns) == NS_PER_S)
    # the GNSS records' own recorder stamps: the fix's arrival, on the INS recorder's clock
    arrive = links[(f"{path}:gnss_utc", f"{path}:recorder")]
    lag_s = (arrive.t_to_ns - arrive.t_from_ns) / NS_PER_S
    assert np.all(np.abs(lag_s - UTC_ERROR_S) < 2e-3), (lag_s.min(), lag_s.max())
    # receiver UTC is the fixes' true GPS time minus 18 leap seconds, to 1 µs
    fix_gps = f.gnss_log.gnss.t_ns  # type: ignore[union-attr]
    utc_gps = log.gnss.t_ns + (18 - 315_964_800) * NS_PER_S
    assert np.max(np.abs(utc_gps - fix_gps)) <= 1_000


def test_straight_linked_tlog_aligns_on_the_nominal_relation(
    straight: tuple[SimFlight, Path],
) -> None:
    f, path = straight
    pair = align(read_log(path))
    c = pair.clock
    assert c.method == "nominal_link" and c.uncertain
    assert c.offset_s == 0.0 and c.drift_ppm == 0.0
    # the SYSTEM_TIME fit (≈ 10 µs) and the 50 ms allowance; the drift from the fit
    assert 0.05 <= c.sigma_offset_s < 0.0501 and 0 < c.sigma_drift_ppm < 0.2
    assert "SYSTEM_TIME" in c.basis
    kinds = [w.kind for w in pair.warnings]
    assert kinds.count(AlignWarningKind.CLOCK_UNVERIFIED) == 1, pair.warnings
    unverified = next(w for w in pair.warnings if w.kind == AlignWarningKind.CLOCK_UNVERIFIED)
    assert "flat" in unverified.message and "--offset" in unverified.message
    # truth: the INS on GPS time through its boot clock's 20 ppm, UTC_ERROR_S ahead
    err = _time_error_s(f, pair)
    assert np.max(np.abs(err - UTC_ERROR_S)) < 1e-3, (err.min(), err.max())
    assert 3 * c.sigma_offset_s > UTC_ERROR_S
    assert pair.valid.all() and pair.sigma_time_s is not None
    assert pair.sigma_time_s.min() >= 0.05


def test_the_given_offset_still_wins(straight: tuple[SimFlight, Path]) -> None:
    _, path = straight
    pair = align(read_log(path), AlignOptions(given_offset_s=-UTC_ERROR_S))
    assert pair.clock.method == "given" and not pair.clock.uncertain


def _without(log: FlightLog, source: str) -> FlightLog:
    return replace(log, clock_links=tuple(lk for lk in log.clock_links if source not in lk.source))


def test_without_system_time_the_recorder_stamps_link_the_clocks(
    straight: tuple[SimFlight, Path],
) -> None:
    """INS boot → recorder (INS records) and recorder ← receiver UTC (GNSS records): the
    loop through the recorder's stamps, with the 250 ms latency allowance."""
    f, path = straight
    pair = align(_without(read_log(path), "SYSTEM_TIME"))
    c = pair.clock
    assert c.method == "nominal_link" and "recorder" in c.basis
    assert 0.25 <= c.sigma_offset_s < 0.26
    err = _time_error_s(f, pair)
    assert np.max(np.abs(err)) < 3e-3, (err.min(), err.max())  # recorder = arrival, no lag
    assert any(w.kind == AlignWarningKind.CLOCK_UNVERIFIED for w in pair.warnings)


def test_neither_a_link_nor_motion_is_refused_naming_offset(
    straight: tuple[SimFlight, Path],
) -> None:
    _, path = straight
    bare = replace(read_log(path), clock_links=())
    with pytest.raises(AlignmentError, match=r"flight\.tlog: .*flat.*--offset"):
        align(bare)


@pytest.fixture(scope="module")
def racetrack(tmp_path_factory: pytest.TempPathFactory) -> SimFlight:
    """10-minute racetrack (200 s legs, 1.5 °/s turns): the motion fixes the offset."""
    return _flight("racetrack", 3)


def test_with_motion_the_match_verifies_and_refines_the_nominal_relation(
    racetrack: SimFlight, tmp_path: Path
) -> None:
    pair = align(read_log(_write(racetrack, tmp_path)))
    c = pair.clock
    assert c.method == "nominal_link_verified", pair.warnings
    assert not any(w.kind == AlignWarningKind.CLOCK_UNVERIFIED for w in pair.warnings)
    assert c.sigma_offset_s < 0.01  # the motion's, not the 50 ms allowance
    # the refined offset lands on the truth (−UTC_ERROR_S) within its σ
    assert abs(c.offset_s + UTC_ERROR_S) < 3 * c.sigma_offset_s + 1e-3, c
    assert c.trial_cost.size > 0  # the match curve for the report


def test_a_motion_that_contradicts_the_clocks_wins_with_a_warning(
    racetrack: SimFlight, tmp_path: Path
) -> None:
    """The autopilot's UTC 0.6 s off (12 allowances): the motion's offset is used."""
    pair = align(read_log(_write(racetrack, tmp_path, error_s=0.6)))
    c = pair.clock
    assert c.method == "estimated"
    assert abs(c.offset_s + 0.6) < 3 * c.sigma_offset_s + 1e-3, c
    (w,) = [w for w in pair.warnings if w.kind == AlignWarningKind.CLOCK_DISAGREEMENT]
    assert "+0.000 ± 0.050 s" in w.message and "--offset" in w.message


def test_navcert_simulate_writes_the_linked_layout(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from navcert.cli import cli

    args = ["simulate", "--profile", "straight", "--duration", "2m", "--formats", "tlog"]
    args += ["--imu-rate", "20", "--ins-rate", "10", "--no-imu", "--tlog-clock", "linked"]
    res = CliRunner().invoke(cli, [*args, "--system-time-error", "0.01", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    log = read_log(tmp_path / "flight.tlog")
    assert log.gnss is not None and log.gnss.clock_id.endswith(":gnss_utc")
    pair = align(log)
    assert pair.clock.method == "nominal_link"
    err = _time_error_s(simulate(_cli_config()), pair)
    assert np.max(np.abs(err - 0.01)) < 1e-3


def _cli_config() -> SimConfig:
    """The configuration ``navcert simulate`` used above (its defaults, and the options)."""
    return SimConfig(profile="straight", duration_s=120.0, imu_rate_hz=20, ins_rate_hz=10, seed=0)


def test_a_boot_clock_set_back_anywhere_reads_and_aligns(tmp_path: Path) -> None:
    """``sim.damage.boot_clock_jump`` at 12 places of a 3-minute linked tlog: each copy reads
    (the samples that repeat earlier boot times are dropped, whichever message the cut falls
    in), the SYSTEM_TIME link splits at the step, and every INS record kept lands on its true
    time. Truth per record: northbound, its latitude is unique, so it names its truth epoch
    (the clean file's records are the truth's INS epochs, one to one)."""
    from sim.damage import boot_clock_jump

    f = _flight("straight", 4, duration_s=180.0)
    path = _write(f, tmp_path)
    data = path.read_bytes()
    clean = read_log(path).ins
    assert clean is not None
    lat = clean.data["lat_deg"].to_numpy()
    assert np.all(np.diff(lat) > 0)
    t_true = f.truth.errors["t_gps_ns"].to_numpy(np.int64)
    dropped = 0
    for at in np.linspace(0.3, 0.7, 12):
        cut = tmp_path / f"jump_{at:.3f}.tlog"
        cut.write_bytes(boot_clock_jump(data, float(at), -30.0))
        log = read_log(cut)
        assert log.ins is not None and np.all(np.diff(log.ins.t_ns) > 0)
        pair = align(log)
        jumps = [w for w in pair.warnings if w.kind == AlignWarningKind.CLOCK_JUMP]
        assert any("+30.000 s" in w.message for w in jumps), pair.warnings
        dropped += sum(w.count for w in jumps if "either side" in w.message)
        k = np.searchsorted(lat, pair.ins_full["lat_deg"].to_numpy())
        assert np.array_equal(lat[k], pair.ins_full["lat_deg"].to_numpy())
        t = pair.ins_full["t_gps_ns"].to_numpy(np.int64)
        err_s = (t - t_true[k]) / NS_PER_S - UTC_ERROR_S
        assert np.max(np.abs(err_s)) < 1e-3, (at, err_s.min(), err_s.max())
    assert dropped > 0  # some cuts fall after the last SYSTEM_TIME before the step
