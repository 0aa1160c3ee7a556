"""Clock links (robust fit, jumps, outliers, chains to GPS) and the motion match of two clocks."""

from __future__ import annotations

import numpy as np
import pandas as pd
from test_align_synth import Track

from align.clock import link_path, nominal_gps_ns
from align.linkfit import fit_link
from align.match import ambiguity_of, match_clocks, wide_search
from align.pair import AlignWarningKind
from align.timesys import gps_ns_from_utc_ns
from ingest import ClockKind, ClockLink, Role, Stream

S = 1_000_000_000
GPS0 = 1_400_000_000 * S


def _link(
    n: int = 600, seed: int = 0, jump_at: int | None = None
) -> tuple[ClockLink, dict[str, np.ndarray]]:
    """boot → GPS pairs at 5 Hz with 2 ms jitter, 40 ppm drift, a few outliers, maybe a jump."""
    rng = np.random.default_rng(seed)
    t_boot = (30 * S + np.arange(n) * 200_000_000).astype(np.int64)
    drift = 40e-6
    mid = int(t_boot[n // 2])
    true = GPS0 + t_boot + np.round(drift * (t_boot - mid)).astype(np.int64)
    if jump_at is not None:
        true[jump_at:] += 800_000_000  # GPS time re-synchronised by 0.8 s
    obs = true + np.round(rng.normal(0, 2e6, n)).astype(np.int64)
    out = rng.choice(n, 6, replace=False)
    obs[out] += 500_000_000
    obs[3] = 0  # an unset GPS time
    lk = ClockLink("f:boot", ClockKind.BOOT, "gps", ClockKind.GPS, t_boot, obs, "GPS TimeUS")
    return lk, {"true": true, "t_boot": t_boot, "outliers": out}


def test_link_fit_rejects_outliers_and_reports_sigma() -> None:
    lk, tr = _link()
    fit = fit_link(lk)
    assert len(fit.segments) == 1
    seg = fit.segments[0]
    assert abs(seg.drift_ppm - 40.0) < 3 * seg.sigma_drift_ppm + 1.0
    assert seg.n_outliers >= 6
    err_ms = (fit.map(tr["t_boot"]) - tr["true"]) / 1e6
    assert np.max(np.abs(err_ms)) < 1.0  # a 2 ms jitter averaged over 600 pairs
    assert 0 < seg.sigma_offset_s < 2e-4
    msgs = " ".join(w.message for w in fit.warnings)
    assert "unset" in msgs and "off the fitted line" in msgs


def test_link_fit_splits_at_a_clock_jump_and_warns() -> None:
    lk, tr = _link(jump_at=350, seed=1)
    fit = fit_link(lk)
    assert len(fit.segments) == 2
    jumps = [w for w in fit.warnings if w.kind == AlignWarningKind.CLOCK_JUMP]
    assert len(jumps) == 1 and "steps by +0.80" in jumps[0].message
    err_ms = (fit.map(tr["t_boot"]) - tr["true"]) / 1e6
    assert np.max(np.abs(err_ms)) < 1.5
    back = fit.inverse(fit.map(tr["t_boot"]))
    assert np.max(np.abs(back - tr["t_boot"])) <= 1


def test_jittery_link_is_one_clock_not_many_jumps() -> None:
    rng = np.random.default_rng(2)
    t = np.arange(0, 400 * S, 250_000_000, dtype=np.int64)
    lat = rng.choice([0, 0, 0, 1.0, 0.25], t.shape[0]) * 1e9  # telemetry bursts
    lk = ClockLink(
        "f:boot",
        ClockKind.BOOT,
        "rec",
        ClockKind.RECORDER,
        t,
        t + 1_500_000_000 * S + lat.astype(np.int64),
        "time_boot_ms vs record",
    )
    fit = fit_link(lk)
    assert len(fit.segments) == 1
    assert not any(w.kind == AlignWarningKind.CLOCK_JUMP for w in fit.warnings)
    # the fit follows the bulk of the pairs (latency 0), the bursts are outliers
    assert abs(fit.segments[0].offset_s) < 0.01 and fit.segments[0].n_outliers > 50


def _boot_stream(t_boot: np.ndarray) -> Stream:
    df = pd.DataFrame({"t_ns": t_boot, "lat_deg": 0.0, "lon_deg": 0.0, "alt_m": 0.0})
    return Stream(Role.INS, df, ClockKind.BOOT, "f:boot", "X")


def test_boot_clock_goes_to_gps_through_the_best_link_chain() -> None:
    t_boot = np.arange(0, 100 * S, S // 10, dtype=np.int64)
    unix0 = 1_700_000_000 * S
    rec = ClockLink(
        "f:boot",
        ClockKind.BOOT,
        "f:rec",
        ClockKind.RECORDER,
        t_boot,
        t_boot + unix0 + 300_000_000,
        "record stamps",
    )
    sys_time = ClockLink(
        "utc", ClockKind.UTC, "f:boot", ClockKind.BOOT, t_boot + unix0, t_boot, "SYSTEM_TIME"
    )  # stated the other way round
    links = (rec, sys_time)
    path = link_path("f:boot", links)
    assert path == [(1, False)]  # UTC preferred over the recorder's wall clock
    conv = nominal_gps_ns(_boot_stream(t_boot), links)
    assert conv.t_gps_ns is not None and conv.method == "link:SYSTEM_TIME"
    expect = gps_ns_from_utc_ns(t_boot + unix0)  # leap seconds applied (18 s in 2023)
    assert np.max(np.abs(conv.t_gps_ns - expect)) <= 1
    assert nominal_gps_ns(_boot_stream(t_boot), ()).t_gps_ns is None


def _velocities(tr: Track, t: np.ndarray) -> np.ndarray:
    v: np.ndarray = tr.at(t)["vel_n"]
    return v


def test_match_recovers_offset_and_drift_with_sub_sample_precision() -> None:
    tr = Track()
    rng = np.random.default_rng(3)
    t_ins = np.arange(0.0, 1200.0, 0.02)
    off, drift_ppm, t_mid = -7.3217, 15.0, 600.0
    t_ref = np.arange(15.0, 1180.0, 0.1)
    t_of_ins = t_ins + off + drift_ppm * 1e-6 * (t_ins - t_mid)  # truth time of INS samples
    v_ins = _velocities(tr, t_of_ins + 20.0) + np.array([0.1, -0.05, 0.02])  # a velocity bias
    v_ref = _velocities(tr, t_ref + 20.0) + rng.normal(0, 0.05, (t_ref.shape[0], 3))
    m = match_clocks(
        t_ins, v_ins, t_ref, v_ref, np.full(t_ref.shape[0], 0.05), t_mid, window_s=10.0, wide=False
    )
    assert abs(m.offset_s - off) < 2e-3 and abs(m.offset_s - off) < 5 * m.sigma_offset_s
    assert abs(m.drift_ppm - drift_ppm) < 5.0
    assert m.ambiguity < 0.5
    assert m.trial_offsets_s.shape == m.trial_cost.shape and m.trial_cost.shape[0] > 300


def test_wide_search_finds_a_record_with_no_absolute_time() -> None:
    tr = Track()
    t_ref = np.arange(0.0, 1500.0, 0.1)
    t_ins = np.arange(0.0, 900.0, 0.02)  # INS on a boot clock; its 0 is at reference 412.6 s
    v_ins = _velocities(tr, t_ins + 412.6)
    v_ref = _velocities(tr, t_ref)
    lag, peak = wide_search(t_ins, v_ins, t_ref, v_ref)
    assert abs(lag - 412.6) < 0.15 and peak > 0.9


def test_ambiguity_ratio_of_periodic_cost() -> None:
    x = np.linspace(-10, 10, 401)
    one = 1.0 - np.exp(-(x**2))
    _, amb1 = ambiguity_of(one + 0.01)
    # a noise floor of 0.05 (m/s)² under a motion that repeats every 4 s
    periodic = 1.05 - np.cos(2 * np.pi * x / 4.0) + 0.01 * (x - 0.1) ** 2 / 100
    _, amb2 = ambiguity_of(periodic)
    assert amb1 == 0.0 and amb2 > 0.5
