"""End-to-end ``align()`` on synthetic flights: clocks, differences, gaps, rejections, errors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from test_align_synth import Scenario, Track, make_flight

from align import AlignmentError, AlignOptions, AlignWarningKind, align
from align.timesys import gps_ns_from_utc_ns
from ingest import ClockKind, ClockLink, FlightLog, IngestWarning, Stream, WarningKind


def _time_error_ms(flight, pair) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Recovered minus true reference time of every INS sample (ms)."""
    ins = flight.log.ins
    nominal = gps_ns_from_utc_ns(ins.t_ns) if ins.clock == ClockKind.UTC else ins.t_ns
    if ins.clock == ClockKind.BOOT:
        nominal = ins.t_ns - 7_000_000_000 + flight.gnss_t_gps_ns[0] - 500_000_000
    out: np.ndarray = (pair.ins_full["t_gps_ns"].to_numpy() - flight.true_t_ref_ns(nominal)) / 1e6
    return out


@pytest.mark.parametrize(
    ("offset_s", "drift_ppm"), [(-9.95, -20.0), (-3.3, 5.0), (0.0, 0.0), (4.4, 30.0), (10.0, -8.0)]
)
def test_clock_offset_and_drift_recovered(offset_s: float, drift_ppm: float) -> None:
    flight = make_flight(Scenario(offset_s=offset_s, drift_ppm=drift_ppm, seed=7))
    pair = align(flight.log)
    c = pair.clock
    assert c.method == "estimated"
    assert np.max(np.abs(_time_error_ms(flight, pair))) < 2.0  # every INS sample within 2 ms
    # offset at the flight's middle and drift, against the injected relation
    t_mid_truth = flight.true_t_ref_ns(np.array([c.t_mid_gps_ns]))[0]
    assert abs((c.t_mid_gps_ns + c.offset_s * 1e9 - t_mid_truth) / 1e6) < 2.0
    assert abs(c.drift_ppm - drift_ppm) < 5.0
    assert 0 < c.sigma_offset_s < 2e-3 and 0 < c.sigma_drift_ppm < 5.0
    assert c.ambiguity < 0.5
    assert c.trial_offsets_s.min() <= offset_s <= c.trial_offsets_s.max()
    # the per-epoch timing 1σ: smallest mid-flight, growing with the drift's σ to the ends
    st = pair.sigma_time_s
    assert st is not None and st.shape == (len(pair),)
    assert st.min() >= c.sigma_offset_s - 1e-12 and st[0] > st.min() and st[-1] > st.min()


def test_differences_equal_injected_errors_within_reference_noise() -> None:
    sc = Scenario(seed=11)
    flight = make_flight(sc)
    pair = align(flight.log)
    v = pair.valid
    dpos, dvel = flight.truth_at(pair.t_gps_ns)
    ep = pair.dpos_ned_m[v] - dpos[v]
    ev = pair.dvel_ned_mps[v] - dvel[v]
    n = int(v.sum())
    sig_p = np.array([sc.sigma_h_m, sc.sigma_h_m, sc.sigma_v_m])
    # residual = reference noise: zero mean (4σ/√n) and the stated spread (±5 %)
    assert np.all(np.abs(ep.mean(axis=0)) < 4 * sig_p / np.sqrt(n) + 0.005)
    assert np.allclose(ep.std(axis=0), sig_p, rtol=0.05)
    assert np.all(np.abs(ev.mean(axis=0)) < 4 * sc.sigma_vel_mps / np.sqrt(n) + 5e-4)
    assert np.allclose(ev.std(axis=0), sc.sigma_vel_mps, rtol=0.05)
    assert np.allclose(pair.sigma_pos_ned_m[v], sig_p)
    assert np.allclose(pair.sigma_vel_ned_mps[v], sc.sigma_vel_mps)
    assert pair.C_nb is not None and pair.C_nb.shape == (len(pair), 3, 3)
    assert pair.rate_b_radps is not None and pair.fsp_b_mps2 is None


def test_exact_reference_gives_millimetre_differences() -> None:
    flight = make_flight(Scenario(noise=False, seed=2))
    pair = align(flight.log)
    dpos, dvel = flight.truth_at(pair.t_gps_ns)
    v = pair.valid
    assert np.max(np.abs(pair.dpos_ned_m[v] - dpos[v])) < 1e-3
    ev = np.max(np.abs(pair.dvel_ned_mps[v] - dvel[v]), axis=1)
    # linear velocity interpolation is exact but where the synthetic path's acceleration
    # steps (turn entry/exit: error up to Δt·Δa/4 = 0.02 s · 6 m/s² / 4 = 0.03 m/s)
    assert np.mean(ev < 1e-3) > 0.99 and ev.max() < 0.035


def test_outage_is_a_gap_and_a_warning() -> None:
    flight = make_flight(Scenario(outage=(300.0, 330.0)))
    pair = align(flight.log)
    outage = [g for g in pair.gaps if g.reason == "reference outage"]
    assert len(outage) == 1
    assert abs((outage[0].t_end_gps_ns - outage[0].t_start_gps_ns) / 1e9 - 30.1) < 0.05
    assert any(w.kind == AlignWarningKind.OUTAGE for w in pair.warnings)
    assert pair.valid.all()


def test_rejected_epochs_and_ins_gap_are_marked_not_bridged() -> None:
    sc = Scenario(outage=None, bad_fix_every=9, ins_gap=(400.0, 410.0))
    flight = make_flight(sc)
    g = flight.log.gnss
    assert g is not None
    df = g.data.copy()
    df.loc[1000:1049, "sigma_h_m"] = 80.0  # 5 s of poor stated accuracy
    log = replace(flight.log, gnss=replace(g, data=df))
    pair = align(log, AlignOptions(max_sigma_h_m=20.0))
    assert pair.rejected["fix type"] == int(np.ceil(len(df) / 9))
    assert pair.rejected["stated accuracy"] == 50 - len(range(1008, 1050, 9)) + 1 - 1
    reasons = {gp.reason for gp in pair.gaps}
    assert {"INS gap", "rejected: stated accuracy"} <= reasons
    ins_gap = next(gp for gp in pair.gaps if gp.reason == "INS gap")
    assert 9.5 < (ins_gap.t_end_gps_ns - ins_gap.t_start_gps_ns) / 1e9 < 10.5
    t = (pair.t_gps_ns - flight.gnss_t_gps_ns[0]) / 1e9 + 0.5
    inside = (t > 400.5) & (t < 409.5)
    assert not pair.valid[inside].any()
    assert np.isfinite(pair.dpos_ned_m[~inside & pair.valid]).all()
    kinds = {w.kind for w in pair.warnings}
    assert {AlignWarningKind.GAP, AlignWarningKind.REJECTED} <= kinds


def test_lever_arm_applied_to_position_and_velocity() -> None:
    lever = (3.0, -1.0, -2.5)
    flight = make_flight(Scenario(lever_arm_b_m=lever, noise=False, seed=3))
    pair = align(flight.log, AlignOptions(lever_arm_b_m=lever))
    dpos, dvel = flight.truth_at(pair.t_gps_ns)
    v = pair.valid
    ep = np.max(np.abs(pair.dpos_ned_m[v] - dpos[v]), axis=1)
    ev = np.max(np.abs(pair.dvel_ned_mps[v] - dvel[v]), axis=1)
    # exact but at the synthetic roll ramps' corners, where SLERP between 50 Hz samples is off
    # by ≈ Δt·Δω/4 = 0.02 s · 0.27 rad/s / 4 ≈ 1.3 mrad, i.e. 5 mm on a 4 m lever arm
    assert np.mean(ep < 1e-3) > 0.99 and ep.max() < 6e-3
    # the synthetic turn rate steps at turn entry/exit: within one INS step of a step the
    # interpolated rate is off by up to |Δω|·|l| = 0.07 rad/s · 4 m
    assert np.mean(ev < 1e-3) > 0.995 and ev.max() < 0.3
    bare = align(
        flight.log,
        AlignOptions(given_offset_s=pair.clock.offset_s, given_drift_ppm=pair.clock.drift_ppm),
    )
    miss = np.linalg.norm(bare.dpos_ned_m[v] - dpos[v], axis=1)
    assert np.allclose(miss, np.linalg.norm(lever), atol=2e-3)  # the whole lever arm


def test_boot_clock_without_link_is_found_by_wide_search() -> None:
    flight = make_flight(Scenario(ins_clock=ClockKind.BOOT, offset_s=0.0, drift_ppm=3.0))
    pair = align(flight.log)
    assert pair.clock.method == "estimated"
    assert np.max(np.abs(_time_error_ms(flight, pair))) < 2.0
    assert any("no absolute time" in w.message for w in pair.warnings)


def test_given_offset_is_used_as_is() -> None:
    flight = make_flight(Scenario(offset_s=2.0, drift_ppm=0.0, duration_s=200.0, outage=None))
    pair = align(flight.log, AlignOptions(given_offset_s=2.0))
    assert pair.clock.method == "given" and pair.clock.offset_s == 2.0
    assert np.max(np.abs(_time_error_ms(flight, pair))) < 1e-5


def test_shared_clock_needs_no_estimation() -> None:
    flight = make_flight(Scenario(ins_clock=ClockKind.GPS, offset_s=0.0, drift_ppm=0.0))
    g = flight.log.gnss
    assert g is not None and flight.log.ins is not None
    log = replace(flight.log, gnss=replace(g, clock_id=flight.log.ins.clock_id))
    pair = align(log)
    assert pair.clock.method == "shared_clock" and pair.clock.offset_s == 0.0
    assert pair.sigma_time_s is not None and not pair.sigma_time_s.any()
    assert pair.clock.trial_cost.shape[0] > 0  # the motion check ran and agreed (no warning)
    assert not any("motion says" in w.message for w in pair.warnings)


def test_latency_on_a_shared_clock_is_detected() -> None:
    flight = make_flight(Scenario(ins_clock=ClockKind.GPS, offset_s=0.2, drift_ppm=0.0))
    g, ins = flight.log.gnss, flight.log.ins
    assert g is not None and ins is not None
    log = replace(flight.log, gnss=replace(g, clock_id=ins.clock_id))
    pair = align(log)
    assert any("motion says +0.200" in w.message for w in pair.warnings)
    est = align(log, AlignOptions(estimate_shared_latency=True))
    assert abs(est.clock.offset_s - 0.2) < 2e-3 and est.clock.method == "estimated"


def _same(x: object, y: object) -> bool:
    """Equal, field by field, arrays and frames included (NaN equal to NaN)."""
    from dataclasses import fields, is_dataclass

    if isinstance(x, np.ndarray):
        return isinstance(y, np.ndarray) and np.array_equal(x, y, equal_nan=True)
    if isinstance(x, pd.DataFrame):
        return isinstance(y, pd.DataFrame) and x.equals(y)
    if is_dataclass(x) and not isinstance(x, type):
        return all(_same(getattr(x, f.name), getattr(y, f.name)) for f in fields(x))
    if isinstance(x, (tuple, list)):
        return isinstance(y, (tuple, list)) and len(x) == len(y) and all(map(_same, x, y))
    if isinstance(x, dict):
        return isinstance(y, dict) and x.keys() == y.keys() and all(_same(x[k], y[k]) for k in x)
    return bool(x == y) or (x != x and y != y)


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs POSIX fork")
def test_the_known_clocks_check_runs_beside_the_rest_with_the_same_result(
    allow_cores,
    monkeypatch: pytest.MonkeyPatch,  # type: ignore[no-untyped-def]
) -> None:
    import os
    import signal

    from align import known

    flight = make_flight(Scenario(ins_clock=ClockKind.GPS, offset_s=0.2, drift_ppm=0.0))
    g, ins = flight.log.gnss, flight.log.ins
    assert g is not None and ins is not None
    log = replace(flight.log, gnss=replace(g, clock_id=ins.clock_id))
    allow_cores(1)
    here = align(log)
    forks = []
    real = known.Forked

    def spy(fn):  # type: ignore[no-untyped-def]
        forks.append(fn)
        return real(fn)

    monkeypatch.setattr(known, "Forked", spy)
    allow_cores(2)
    beside = align(log)
    assert len(forks) == 1  # the check ran in a child
    assert _same(here, beside)
    monkeypatch.setattr(known, "BESIDE_MAX_SAMPLES", len(ins) - 1)
    assert _same(here, align(log))  # a longer flight: the check in place, at once
    assert len(forks) == 1
    assert any("motion says +0.200" in w.message for w in beside.warnings)
    assert beside.clock.trial_cost.shape[0] > 0
    parent = os.getpid()
    real_match = known.match_relation

    def killed_in_the_child(*args):  # type: ignore[no-untyped-def]
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
        return real_match(*args)

    monkeypatch.setattr(known, "match_relation", killed_in_the_child)
    assert _same(here, align(log))  # a lost child costs time: the check ran here


def test_periodic_motion_is_flagged_ambiguous() -> None:
    weave = Track(segments=((2.0, 0.15), (2.0, -0.15)) * 200, climb_amp_m=0.0)
    flight = make_flight(Scenario(track=weave, duration_s=600.0, outage=None, offset_s=1.0))
    pair = align(flight.log)
    assert pair.clock.ambiguity > 0.5
    assert any(w.kind == AlignWarningKind.AMBIGUOUS_MATCH for w in pair.warnings)


def test_unordered_timestamps_reaching_align_are_dropped_with_a_warning() -> None:
    flight = make_flight(Scenario(duration_s=300.0, outage=None))
    ins = flight.log.ins
    assert ins is not None
    df = pd.concat([ins.data.iloc[:5000], ins.data.iloc[4990:5000], ins.data.iloc[5000:]])
    pair = align(replace(flight.log, ins=replace(ins, data=df.reset_index(drop=True))))
    assert any("step back in time" in w.message for w in pair.warnings)
    assert len(pair.ins_full) == len(ins)


# ---- errors --------------------------------------------------------------------------------


def _short() -> FlightLog:
    return make_flight(Scenario(duration_s=200.0, outage=None)).log


def test_no_gnss_stream() -> None:
    log = replace(_short(), gnss=None, warnings=(IngestWarning(WarningKind.NO_FIX, "never fixed"),))
    with pytest.raises(AlignmentError, match=r"no GNSS reference stream.*never fixed"):
        align(log)


def test_no_fixed_epoch() -> None:
    log = _short()
    assert log.gnss is not None
    df = log.gnss.data.assign(fix_type=1)
    with pytest.raises(AlignmentError, match=r"no usable epoch.*fix types seen.*1: 2000"):
        align(replace(log, gnss=replace(log.gnss, data=df)))


def test_no_time_overlap_names_both_ranges() -> None:
    log = _short()
    assert log.gnss is not None
    df = log.gnss.data.assign(t_ns=log.gnss.data["t_ns"] + 3600 * 10**9)
    with pytest.raises(
        AlignmentError, match=r"do not overlap.*INS 2024-05-17T09:30.*GNSS 2024-05-17T10:30"
    ):
        align(replace(log, gnss=replace(log.gnss, data=df)))


def test_too_few_epochs() -> None:
    log = _short()
    assert log.gnss is not None
    df = log.gnss.data.iloc[::300].reset_index(drop=True)
    with pytest.raises(AlignmentError, match=r"too few|only"):
        align(replace(log, gnss=replace(log.gnss, data=df)), AlignOptions(given_offset_s=3.2))


def test_no_motion_is_refused() -> None:
    straight = Track(segments=((5000.0, 0.0),), climb_amp_m=0.0)
    flight = make_flight(Scenario(track=straight, duration_s=300.0, outage=None))
    with pytest.raises(AlignmentError, match="motion"):
        align(flight.log)


def test_lever_arm_without_attitude() -> None:
    log = _short()
    ins = log.ins
    assert ins is not None
    cols = [c for c in ins.data.columns if c.startswith(("q_nb", "roll", "pitch", "yaw"))]
    bare: Stream = replace(ins, data=ins.data.drop(columns=cols))
    with pytest.raises(AlignmentError, match="lever arm"):
        align(replace(log, ins=bare), AlignOptions(lever_arm_b_m=(1.0, 0.0, 0.0)))


def test_ins_clock_step_is_found_and_its_epochs_invalidated() -> None:
    flight = make_flight(Scenario(outage=None, offset_s=2.0, drift_ppm=0.0))
    ins = flight.log.ins
    assert ins is not None
    t = ins.t_ns.copy()
    k = int(np.searchsorted(t, t[0] + 600 * 10**9))
    t[k:] += 1_500_000_000  # the INS recorder's wall clock steps forward 1.5 s at 600 s
    pair = align(replace(flight.log, ins=replace(ins, data=ins.data.assign(t_ns=t))))
    assert abs(pair.clock.offset_s - 2.0) < 2e-3  # fitted on the pieces that agree
    jumps = [w for w in pair.warnings if w.kind == AlignWarningKind.CLOCK_JUMP]
    assert len(jumps) == 1 and "-1.500" in jumps[0].message
    t_rel = (pair.t_gps_ns - flight.gnss_t_gps_ns[0]) / 1e9
    assert not pair.valid[t_rel > 602].any() and pair.valid[t_rel < 598].all()
    assert any(g.reason == "INS clock jump" for g in pair.gaps)


def test_boot_clock_linked_to_utc_on_another_recorder_than_the_reference() -> None:
    """INS on a boot clock with a boot → UTC link (MAVLink SYSTEM_TIME), reference on GPS."""
    flight = make_flight(Scenario(offset_s=-1.25, drift_ppm=10.0, outage=None))
    ins = flight.log.ins
    assert ins is not None
    boot = ins.t_ns - ins.t_ns[0] + 5 * 10**9
    link = ClockLink(
        "ins:boot",
        ClockKind.BOOT,
        "ins:utc",
        ClockKind.UTC,
        boot[::50],
        ins.t_ns[::50],
        "SYSTEM_TIME",
    )
    log = replace(
        flight.log,
        ins=replace(
            ins, data=ins.data.assign(t_ns=boot), clock=ClockKind.BOOT, clock_id="ins:boot"
        ),
        clock_links=(link,),
    )
    pair = align(log)
    assert pair.clock.method == "estimated"
    assert abs(pair.clock.offset_s + 1.25) < 2e-3 and abs(pair.clock.drift_ppm - 10.0) < 5.0


def test_linked_clocks_need_no_estimation() -> None:
    """INS and GNSS on two clocks of one recorder with a link between them."""
    flight = make_flight(Scenario(ins_clock=ClockKind.GPS, offset_s=0.0, drift_ppm=0.0))
    g = flight.log.gnss
    assert g is not None and flight.log.ins is not None
    rec = g.t_ns + 77 * 10**9  # the GNSS stamped on a second clock of the same box
    link = ClockLink(
        "box:rec",
        ClockKind.BOOT,
        flight.log.ins.clock_id,
        ClockKind.GPS,
        rec[::10],
        g.t_ns[::10],
        "box clock ↔ GPS",
    )
    log = replace(
        flight.log,
        gnss=replace(g, data=g.data.assign(t_ns=rec), clock=ClockKind.BOOT, clock_id="box:rec"),
        clock_links=(link,),
    )
    pair = align(log)
    assert pair.clock.method in ("link", "shared_clock") and abs(pair.clock.offset_s) < 1e-6
    assert np.max(np.abs(_time_error_ms(flight, pair))) < 1e-3


def test_reference_without_velocity_is_matched_on_positions() -> None:
    """NavSatFix-like reference (positions only, 2.5 m at 5 Hz): the clock from the positions."""
    flight = make_flight(Scenario(gnss_rate_hz=5.0, sigma_h_m=2.5, seed=3, drift_ppm=12.0))
    g = flight.log.gnss
    assert g is not None
    cols = ["vel_n_mps", "vel_e_mps", "vel_d_mps", "sigma_vel_mps"]
    pair = align(replace(flight.log, gnss=replace(g, data=g.data.drop(columns=cols))))
    assert pair.clock.method == "estimated" and pair.clock.sigma_offset_s < 2e-3
    assert np.max(np.abs(_time_error_ms(flight, pair))) < 2.0
    assert abs(pair.clock.drift_ppm - 12.0) < 5.0
    assert np.isnan(pair.dvel_ned_mps).all() and pair.valid.all()
