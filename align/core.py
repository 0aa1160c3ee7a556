"""The ``align`` façade: FlightLog → :class:`AlignedPair` (one time base, one frame).

Steps: each stream's clock to GPS time (:mod:`align.clock`); the clock relation INS →
reference, known (shared clock or a link between the clocks), given, or estimated from the
motion (:mod:`align.match`); reference epochs classified (:mod:`align.reference`); the INS
resampled at them (:mod:`align.resample`), the lever arm applied and INS − reference
differences formed in the NED frame at the reference position (:mod:`align.geodesy`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from align.clock import link_path, nominal_gps_ns
from align.consistency import Disagreement, check_pieces
from align.errors import AlignmentError
from align.geodesy import (
    C_en_from_latlon,
    ecef_from_llh,
    ecef_from_ned_vec,
    lever_arm_offsets,
    llh_from_ecef,
    ned_from_ecef_vec,
)
from align.pair import AlignedPair, AlignWarning, AlignWarningKind, ClockRelation
from align.reference import outages, select_epochs, stretch_gaps
from align.relation import Timing, relate
from align.resample import C_from_quat, bracket, hermite, interval_mean, lerp, quat_nb, slerp_C_nb
from align.timesys import gps_range_text, iso_utc_from_gps_ns, leaps_between_gps
from ingest import FlightLog, Stream, WarningKind
from ingest.flightlog import T_GPS_NS
from ingest.units import DEG_TO_RAD, NS_PER_S

VEL_COLS = ("vel_n_mps", "vel_e_mps", "vel_d_mps")
FSP_COLS = ("fsp_b_x_mps2", "fsp_b_y_mps2", "fsp_b_z_mps2")
RATE_COLS = ("rate_b_x_radps", "rate_b_y_radps", "rate_b_z_radps")
#: fewer usable reference epochs than this in the overlap is an error
MIN_EPOCHS = 10
#: an overlap shorter than this (s) is warned about
SHORT_OVERLAP_S = 120.0


@dataclass(frozen=True, slots=True)
class AlignOptions:
    """How to align. Times in s, lengths in m, drift in ppm.

    - ``given_offset_s`` / ``given_drift_ppm``: user's clock relation (method ``"given"``);
      a drift alone fixes the drift while the offset is still estimated.
    - ``lever_arm_b_m``: INS reference point → GNSS antenna, body FRD.
    - ``max_interp_gap_s``: no INS interpolation across a longer INS step.
    - ``min_fix_type`` (MAVLink numbering), ``max_sigma_h_m``: reference epochs rejected below /
      above these.
    - ``max_offset_search_s``: half-width of the offset search around the nominal conversion.
    - ``ros_time_is_gps``: ROS stamps are on GPS time (else UTC-like, the ROS convention).
    - ``highpass_s``: window of the moving average removed before the fine clock fit.
    - ``fit_ins_errors``: fit the velocity-error shapes of a heading error and accelerometer
      biases alongside the clock (in steady turns they mimic a clock offset).
    - ``verify_shared_clock``: also match the motion when the clocks are known, and warn
      when the data disagree with the clocks by more than 3σ + 20 ms (typically the GNSS
      latency of an autopilot log, whose GPS records are stamped on arrival).
    - ``check_clock_pieces``: with an estimated relation, match each piece of the flight
      again and invalidate pieces whose clock disagrees (an INS clock step).
    - ``estimate_shared_latency``: with known clocks, use the motion-matched offset (±1 s
      around the clocks' value) instead, method ``"estimated"``.
    """

    given_offset_s: float | None = None
    given_drift_ppm: float | None = None
    lever_arm_b_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_interp_gap_s: float = 1.0
    min_fix_type: int = 3
    max_sigma_h_m: float = 50.0
    max_offset_search_s: float = 10.0
    ros_time_is_gps: bool = False
    highpass_s: float = 120.0
    verify_shared_clock: bool = True
    check_clock_pieces: bool = True
    fit_ins_errors: bool = True
    estimate_shared_latency: bool = False


def _check_increasing(stream: Stream, name: str) -> tuple[Stream, list[AlignWarning]]:
    """Drop records that do not advance time (ingest should have), with a warning."""
    t = stream.t_ns
    if t.shape[0] == 0:
        return stream, []
    prev = np.concatenate(([np.iinfo(np.int64).min], np.maximum.accumulate(t)[:-1]))
    keep = t > prev
    if keep.all():
        return stream, []
    bad = int((~keep).sum())
    first = int(np.flatnonzero(~keep)[0])
    w = AlignWarning(
        AlignWarningKind.OTHER,
        f"{name} ({stream.source}): {bad} records repeat or step back in time (first at "
        f"record {first}); dropped",
        count=bad,
    )
    return replace(stream, data=stream.data.loc[keep].reset_index(drop=True)), [w]


def _reference_times(gnss: Stream, nominal: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """GPS time of each epoch (int64 ns) and whether it is known: the record's own GPS time
    (``t_gps_ns``) where present, else the stream clock's conversion."""
    m = len(gnss)
    t = np.zeros(m, np.int64) if nominal is None else nominal.copy()
    have = np.zeros(m, bool) if nominal is None else np.ones(m, bool)
    if T_GPS_NS in gnss.data.columns:
        col = gnss.data[T_GPS_NS]
        ok = col.notna().to_numpy()
        if col.dtype.kind == "f":  # NaN where absent (precision of float64: 256 ns)
            own: np.ndarray = np.where(ok, col.fillna(0).to_numpy(np.float64), 0).astype(np.int64)
        else:  # int64 or pandas' nullable Int64
            own = col.fillna(0).astype(np.int64).to_numpy()
        t = np.where(ok, own, t)
        have |= ok
    return t, have


def _velocity_from_position(t_s: np.ndarray, llh: np.ndarray) -> np.ndarray:
    """NED velocity (n, 3) from positions by central differences in ECEF."""
    x = ecef_from_llh(llh)
    v_e = np.gradient(x, t_s, axis=0)
    return ned_from_ecef_vec(C_en_from_latlon(llh[:, 0], llh[:, 1]), v_e)


def _ins_arrays(ins: Stream) -> tuple[np.ndarray, np.ndarray, bool]:
    """INS llh (n, 3) [rad, rad, m] and NED velocity (n, 3) or NaN; True if velocity logged."""
    df = ins.data
    llh = np.stack(
        [
            df["lat_deg"].to_numpy(np.float64) * DEG_TO_RAD,
            df["lon_deg"].to_numpy(np.float64) * DEG_TO_RAD,
            df["alt_m"].to_numpy(np.float64),
        ],
        axis=1,
    )
    if ins.has(*VEL_COLS):
        return llh, df[list(VEL_COLS)].to_numpy(np.float64), True
    return llh, np.full_like(llh, np.nan), False


def align(log: FlightLog, options: AlignOptions | None = None) -> AlignedPair:
    """Put ``log``'s INS and GNSS streams on GPS time and in NED; return their differences.

    Raises :class:`AlignmentError` when there is no INS or GNSS stream, no fixed reference
    epoch, no time overlap, too few usable epochs, or no motion to estimate the clocks from.
    """
    opt = options or AlignOptions()
    if log.ins is None or len(log.ins) < 2:
        raise AlignmentError(f"{_files(log)}: no INS stream (or fewer than 2 INS records)")
    if log.gnss is None or len(log.gnss) == 0:
        said = [str(w) for w in log.warnings if w.kind in (WarningKind.NO_FIX, WarningKind.GAP)]
        more = f" (ingest: {'; '.join(said)})" if said else ""
        raise AlignmentError(f"{_files(log)}: no GNSS reference stream{more}")
    warns: list[AlignWarning] = []
    ins, w1 = _check_increasing(log.ins, "INS")
    gnss, w2 = _check_increasing(log.gnss, "GNSS")
    warns += w1 + w2
    if len(ins) < 2:
        raise AlignmentError(f"{_files(log)}: fewer than 2 INS records with increasing time")

    # --- the reference on GPS time ---------------------------------------------------------
    gconv = nominal_gps_ns(gnss, log.clock_links, ros_is_gps=opt.ros_time_is_gps)
    warns += gconv.warnings
    t_ref, have = _reference_times(gnss, gconv.t_gps_ns)
    if not have.any():
        raise AlignmentError(
            f"{_files(log)}: the GNSS stream ({gnss.source}) is on a {gnss.clock} clock with no "
            "link to GPS or UTC time and carries no GPS time, so it cannot be the time reference"
        )
    advance = t_ref > np.concatenate(
        ([np.iinfo(np.int64).min], np.maximum.accumulate(np.where(have, t_ref, 0))[:-1])
    )
    keep = have & advance
    if not keep.all():
        warns.append(
            AlignWarning(
                AlignWarningKind.OTHER,
                f"GNSS ({gnss.source}): {int((~keep).sum())} epochs without a GPS time or whose "
                "GPS time does not advance; dropped",
                count=int((~keep).sum()),
            )
        )
        gnss = replace(gnss, data=gnss.data.loc[keep].reset_index(drop=True))
        t_ref = t_ref[keep]
        if gconv.t_gps_ns is not None:
            gconv = replace(gconv, t_gps_ns=gconv.t_gps_ns[keep])
    ref, rejected, w3 = select_epochs(
        gnss, t_ref, min_fix_type=opt.min_fix_type, max_sigma_h_m=opt.max_sigma_h_m
    )
    warns += w3
    if not ref.usable.any():
        fixes = gnss.data["fix_type"].value_counts(dropna=False).sort_index()
        seen = ", ".join(f"{k}: {v}" for k, v in fixes.items())
        raise AlignmentError(
            f"{_files(log)}: the GNSS stream ({gnss.source}) has no usable epoch (fix type ≥ "
            f"{opt.min_fix_type} with a position); fix types seen (type: epochs) {seen}; "
            f"rejected {dict(rejected)}"
        )

    # --- the INS on GPS time ------------------------------------------------------------------
    iconv = nominal_gps_ns(ins, log.clock_links, ros_is_gps=opt.ros_time_is_gps)
    warns += iconv.warnings
    llh_ins, vel_ins, has_vel = _ins_arrays(ins)
    if not np.isfinite(llh_ins).all(axis=1).any():
        raise AlignmentError(
            f"{_files(log)}: the INS stream ({ins.source}) has no position (latitude, longitude "
            "and altitude are never all present), so there is no INS − reference difference "
            "to form"
        )
    shared = ins.clock_id == gnss.clock_id or (
        link_path(ins.clock_id, log.clock_links, goal=gnss.clock_id) is not None
    )
    timing = Timing(
        t_ins_nominal_ns=iconv.t_gps_ns if iconv.t_gps_ns is not None else ins.t_ns,
        ins_absolute=iconv.t_gps_ns is not None,
        t_ref_ns=ref.t_gps_ns,
        ref_usable=ref.usable,
        t_gnss_nominal_ns=gconv.t_gps_ns,
        shared=shared,
    )
    if not has_vel:
        t_s = (timing.t_ins_nominal_ns - timing.t_ins_nominal_ns[0]) / NS_PER_S
        vel_ins = _velocity_from_position(t_s, llh_ins)
        warns.append(
            AlignWarning(
                AlignWarningKind.ASSUMED,
                f"INS ({ins.source}) logs no velocity; derived from its positions",
            )
        )
    lever = np.asarray(opt.lever_arm_b_m, np.float64)
    q = quat_nb(ins.data)
    rate_cols = ins.data[list(RATE_COLS)].to_numpy(np.float64) if ins.has(*RATE_COLS) else None
    vel_match = vel_ins
    C_all = None
    if q is not None:
        good = np.isfinite(q).all(axis=1)
        C_all = np.full((len(ins), 3, 3), np.nan)
        C_all[good] = C_from_quat(q[good])
    if np.any(lever != 0):
        if C_all is None:
            raise AlignmentError(
                f"{_files(log)}: a lever arm {tuple(lever)} m is given but the INS stream "
                f"({ins.source}) has no attitude to rotate it"
            )
        # the reference sees the antenna: match its velocity, v + C_nb (ω × l)
        vel_match = vel_ins + lever_arm_offsets(C_all, lever, rate_cols)[1]
    timing = replace(timing, C_nb_ins=C_all)
    clock, w4 = relate(timing, llh_ins, vel_match, ref, opt, _files(log))
    warns += w4
    jumps: list[Disagreement] = []
    if clock.method == "estimated" and opt.check_clock_pieces:

        def refit(mask: np.ndarray) -> tuple[ClockRelation, list[AlignWarning]]:
            sub = replace(timing, ref_usable=timing.ref_usable & mask)
            return relate(sub, llh_ins, vel_match, ref, opt, _files(log))

        clock, jumps, w_j, w_refit = check_pieces(
            timing, vel_match, ref, clock, opt, _files(log), refit
        )
        if w_refit is not None:  # the first fit's remarks are about a compromise: replace them
            warns = [w for w in warns if w not in w4] + w_refit
        warns += w_j
    nom = timing.t_ins_nominal_ns
    x = (nom - clock.t_mid_gps_ns).astype(np.float64) / NS_PER_S
    t_ins_gps = nom + np.round((clock.offset_s + clock.drift_ppm * 1e-6 * x) * NS_PER_S).astype(
        np.int64
    )
    ins_full = ins.data.copy()
    ins_full[T_GPS_NS] = t_ins_gps

    # --- overlap ------------------------------------------------------------------------------
    ins_lo, ins_hi = int(t_ins_gps[0]), int(t_ins_gps[-1])
    keep = (ref.t_gps_ns >= ins_lo) & (ref.t_gps_ns <= ins_hi)
    if not keep.any():
        raise AlignmentError(
            f"{_files(log)}: INS and GNSS do not overlap in time: INS "
            f"{gps_range_text(ins_lo, ins_hi)}, GNSS "
            f"{gps_range_text(int(ref.t_gps_ns[0]), int(ref.t_gps_ns[-1]))}"
        )
    idx = np.flatnonzero(keep)
    t_ep = ref.t_gps_ns[idx]
    t0 = int(t_ep[0])
    tq = (t_ep - t0).astype(np.float64) / NS_PER_S
    ti = (t_ins_gps - t0).astype(np.float64) / NS_PER_S
    # each quantity from the INS rows that have it (merged streams interleave their messages)
    rows_p = np.isfinite(llh_ins).all(axis=1) & np.isfinite(vel_ins).all(axis=1)
    if rows_p.sum() < 2:
        raise AlignmentError(f"{_files(log)}: fewer than 2 INS records with position and velocity")
    br = bracket(ti[rows_p], tq, opt.max_interp_gap_s)
    # position: Hermite in ECEF with the INS velocity; velocity: linear in NED
    x_e = ecef_from_llh(llh_ins[rows_p])
    C_en_ins = C_en_from_latlon(llh_ins[rows_p, 0], llh_ins[rows_p, 1])
    v_e = ecef_from_ned_vec(C_en_ins, vel_ins[rows_p])
    pos_e = hermite(x_e, v_e, br)
    vel_n = lerp(vel_ins[rows_p], br)
    C_nb: np.ndarray | None = None
    att_ok = np.ones(idx.shape[0], bool)
    if q is not None:
        rows_a = np.isfinite(q).all(axis=1)
        if rows_a.sum() >= 2:
            br_a = bracket(ti[rows_a], tq, opt.max_interp_gap_s)
            C_nb, good = slerp_C_nb(q[rows_a], br_a)
            att_ok = good & br_a.ok
    fsp = (
        interval_mean(ti, ins.data[list(FSP_COLS)].to_numpy(np.float64), tq)
        if ins.has(*FSP_COLS)
        else None
    )
    rate = interval_mean(ti, rate_cols, tq) if rate_cols is not None else None
    llh_i = llh_from_ecef(pos_e)
    C_en_i = C_en_from_latlon(llh_i[:, 0], llh_i[:, 1])
    if np.any(lever != 0):
        if C_nb is None:
            raise AlignmentError(
                f"{_files(log)}: a lever arm is given but the INS attitude is missing"
            )
        # the rate at the epoch itself (interpolated), not the interval mean reported
        rate_at = None
        if rate_cols is not None:
            rows_r = np.isfinite(rate_cols).all(axis=1)
            if rows_r.sum() >= 2:
                rate_at = lerp(rate_cols[rows_r], bracket(ti[rows_r], tq, np.inf))
        dp_n, dv_n = lever_arm_offsets(np.nan_to_num(C_nb), lever, rate_at)
        pos_e = pos_e + ecef_from_ned_vec(C_en_i, dp_n)
        vel_n = vel_n + dv_n
        llh_i = llh_from_ecef(pos_e)
    else:
        att_ok = np.ones(idx.shape[0], bool)  # the attitude is only reported, not needed
    ref_llh = ref.llh[idx]
    C_en_r = C_en_from_latlon(ref_llh[:, 0], ref_llh[:, 1])
    dpos = ned_from_ecef_vec(C_en_r, pos_e - ecef_from_llh(ref_llh))
    # velocity: NED components of each (the INS's in its own local frame), as in the phi-angle
    # error model and the simulator's truth (C_nb(INS) = (I − [φ×]) C_nb(true)); rotating
    # the INS velocity into the reference's frame would add δθ × v (0.04 m/s at 1 km, 230 m/s)
    ref_vel = ref.vel_ned_mps[idx]
    dvel = vel_n - ref_vel
    ins_gap = ~br.ok
    valid = ref.usable[idx] & br.ok & att_ok & np.isfinite(dpos).all(axis=1)
    jumped = np.zeros(idx.shape[0], bool)
    for d in jumps:
        jumped |= (t_ep >= d.t_start_gps_ns) & (t_ep <= d.t_end_gps_ns)
    valid &= ~jumped

    # --- gaps and warnings --------------------------------------------------------------------
    warns += outages(t_ep, gnss.source)
    why = np.where(ref.reason[idx] != "", "rejected: " + ref.reason[idx].astype(str), "")
    why = np.where((why == "") & ins_gap, "INS gap", why)
    why = np.where((why == "") & jumped, "INS clock jump", why)
    why = np.where((why == "") & ~valid, "no INS attitude or position", why)
    gaps = stretch_gaps(t_ep, valid, why)
    if ins_gap.any():
        warns.append(
            AlignWarning(
                AlignWarningKind.GAP,
                f"{int(ins_gap.sum())} reference epochs fall in INS gaps longer "
                f"than {opt.max_interp_gap_s} s; not interpolated",
                t_ep[ins_gap][0] / NS_PER_S,
                t_ep[ins_gap][-1] / NS_PER_S,
                count=int(ins_gap.sum()),
            )
        )
    for reason, n in rejected.items():
        warns.append(
            AlignWarning(
                AlignWarningKind.REJECTED, f"{n} reference epochs rejected: {reason}", count=n
            )
        )
    for leap in leaps_between_gps(int(t_ep[0]), int(t_ep[-1])):
        warns.append(
            AlignWarning(
                AlignWarningKind.LEAP_SECOND,
                f"the flight spans the leap second before {iso_utc_from_gps_ns(leap)}; "
                "UTC clocks were converted by date on each side",
                leap / NS_PER_S,
                leap / NS_PER_S,
            )
        )
    n_valid = int(valid.sum())
    if n_valid < MIN_EPOCHS:
        raise AlignmentError(
            f"{_files(log)}: only {n_valid} usable reference epochs in the overlap "
            f"{gps_range_text(int(t_ep[0]), int(t_ep[-1]))} (need {MIN_EPOCHS})"
        )
    span = (t_ep[-1] - t_ep[0]) / NS_PER_S
    if span < SHORT_OVERLAP_S:
        warns.append(
            AlignWarning(
                AlignWarningKind.SHORT_OVERLAP,
                f"INS and reference overlap for only {span:.1f} s",
                t_ep[0] / NS_PER_S,
                t_ep[-1] / NS_PER_S,
            )
        )
    warns += _datum_warnings(ins, gnss, dpos[valid])
    gaps.sort(key=lambda g: g.t_start_gps_ns)
    return AlignedPair(
        t_gps_ns=t_ep,
        valid=valid,
        ins_llh=llh_i,
        ref_llh=ref_llh,
        ins_vel_ned_mps=vel_n,
        ref_vel_ned_mps=ref_vel,
        dpos_ned_m=dpos,
        dvel_ned_mps=dvel,
        sigma_pos_ned_m=ref.sigma_pos_ned_m[idx],
        sigma_vel_ned_mps=ref.sigma_vel_ned_mps[idx],
        C_nb=C_nb,
        fsp_b_mps2=fsp,
        rate_b_radps=rate,
        clock=clock,
        lever_arm_b_m=lever,
        ins_full=ins_full,
        gaps=tuple(gaps),
        rejected=dict(rejected),
        sources=log.sources,
        ingest_warnings=log.warnings,
        warnings=tuple(dict.fromkeys(warns)),  # each warning once, in order
    )


#: a mean vertical INS − reference difference above this (m) points at different datums
DATUM_SUSPECT_M = 15.0


def _datum_warnings(ins: Stream, gnss: Stream, dpos_valid: np.ndarray) -> list[AlignWarning]:
    """Warn when the two altitudes are on different (or unknown) datums and differ a lot."""
    if dpos_valid.shape[0] == 0:
        return []
    mean_d = float(np.nanmean(dpos_valid[:, 2]))
    if abs(mean_d) <= DATUM_SUSPECT_M:
        return []
    return [
        AlignWarning(
            AlignWarningKind.OTHER,
            f"INS − reference height is {-mean_d:+.1f} m on average: the altitudes may be on "
            f"different datums (INS {ins.alt_datum}, reference {gnss.alt_datum}); vertical "
            "differences include it",
        )
    ]


def _files(log: FlightLog) -> str:
    return " + ".join(s.path for s in log.sources) or "<flight log>"
