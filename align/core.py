"""The ``align`` façade: FlightLog → :class:`AlignedPair` (one time base, one frame).

Steps: each stream's clock to GPS time (:mod:`align.clock`); the clock relation INS →
reference, known (shared clock or a link between the clocks), given, nominal (each stream's
own absolute time, :mod:`align.nominal`) checked by the motion, or estimated from the
motion (:mod:`align.match`); reference epochs classified (:mod:`align.reference`); the INS
resampled at them (:mod:`align.resample`), the lever arm applied and INS − reference
differences formed (:mod:`align.geodesy`).

Conventions of the differences (INS minus reference, at each reference epoch):

- ``dpos_ned_m``: the ECEF vector from the reference antenna to the INS-predicted antenna,
  rotated into the NED frame at the reference position (exact at any separation).
- ``dvel_ned_mps``: INS antenna velocity in its own NED components minus the reference's,
  as in the phi-angle error model and the simulator's truth; rotating the INS velocity into
  the reference's frame would add δθ × v (0.04 m/s at 1 km and 230 m/s).
- ``sigma_*``: the reference's stated 1σ (horizontal → N and E, vertical → D, speed → each
  velocity axis), or documented defaults by fix type with an ASSUMED warning.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from align.clock import drop_ambiguous, link_path, nominal_gps_ns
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
from align.known import meanwhile, relate_start
from align.nominal import nominal_clock, reference_absolute
from align.options import AlignOptions
from align.pair import AlignedPair, AlignWarning, AlignWarningKind, ClockRelation
from align.reference import outages, select_epochs, stretch_gaps
from align.relation import Timing, attitude_at, relate
from align.resample import bracket, bracket_rows, hermite, interval_mean, lerp, quat_nb, slerp_C_nb
from align.streams import (
    FSP_COLS,
    RATE_COLS,
    check_increasing,
    datum_warnings,
    ins_arrays,
    reference_times,
    velocity_from_position,
)
from align.timesys import gps_range_text, iso_utc_from_gps_ns, leaps_between_gps
from ingest import T_GPS_NS, ClockKind, FlightLog, WarningKind
from navbase.units import NS_PER_S

#: fewer usable reference epochs than this in the overlap is an error
MIN_EPOCHS = 10
#: an overlap shorter than this (s) is warned about
SHORT_OVERLAP_S = 120.0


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
    ins, w1 = check_increasing(log.ins, "INS")
    gnss, w2 = check_increasing(log.gnss, "GNSS")
    warns += w1 + w2
    if len(ins) < 2:
        raise AlignmentError(f"{_files(log)}: fewer than 2 INS records with increasing time")

    # --- the reference on GPS time ---------------------------------------------------------
    gconv = nominal_gps_ns(gnss, log.clock_links, ros_is_gps=opt.ros_time_is_gps)
    warns += gconv.warnings
    gnss, gconv, w_amb = drop_ambiguous(gnss, gconv, "GNSS")
    warns += w_amb
    t_ref, have = reference_times(gnss, gconv.t_gps_ns)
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
        gnss,
        t_ref,
        min_fix_type=opt.min_fix_type,
        max_sigma_h_m=opt.max_sigma_h_m,
        ins=ins,
        sigma_override=(
            opt.reference_sigma_h_m,
            opt.reference_sigma_v_m,
            opt.reference_sigma_vel_mps,
        ),
        replace_stated=opt.reference_sigma_replace,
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
    ins, iconv, w_amb = drop_ambiguous(ins, iconv, "INS")
    warns += w_amb
    llh_ins, vel_ins, has_vel = ins_arrays(ins)
    if not np.isfinite(llh_ins).all(axis=1).any():
        raise AlignmentError(
            f"{_files(log)}: the INS stream ({ins.source}) has no position (latitude, longitude "
            "and altitude are never all present), so there is no INS − reference difference "
            "to form"
        )
    # linked through the recorder's stamps is not one clock: those carry transport latency
    firm = tuple(
        lk for lk in log.clock_links if ClockKind.RECORDER not in (lk.from_clock, lk.to_clock)
    )
    shared = ins.clock_id == gnss.clock_id or (
        link_path(ins.clock_id, firm, goal=gnss.clock_id) is not None
    )
    t_ins_nominal = iconv.t_gps_ns if iconv.t_gps_ns is not None else ins.t_ns
    nominal = None
    if (
        opt.nominal_clock
        and not shared
        and reference_absolute(gconv, gnss, T_GPS_NS in gnss.data.columns)
    ):
        nominal = nominal_clock(
            ins, gnss, log.clock_links, iconv, t_ins_nominal, opt, ros_is_gps=opt.ros_time_is_gps
        )
    timing = Timing(
        t_ins_nominal_ns=t_ins_nominal,
        ins_absolute=iconv.t_gps_ns is not None,
        t_ref_ns=ref.t_gps_ns,
        ref_usable=ref.usable,
        t_gnss_nominal_ns=gconv.t_gps_ns,
        shared=shared,
        nominal=nominal,
    )
    if not has_vel:
        t_s = (timing.t_ins_nominal_ns - timing.t_ins_nominal_ns[0]) / NS_PER_S
        vel_ins = velocity_from_position(t_s, llh_ins)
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
    C_all = None  # the attitude at every INS sample: made for a lever arm only
    if q is not None and np.any(lever != 0):
        C_all = attitude_at(q, np.arange(len(ins)))
    if np.any(lever != 0):
        if C_all is None:
            raise AlignmentError(
                f"{_files(log)}: a lever arm {tuple(lever)} m is given but the INS stream "
                f"({ins.source}) has no attitude to rotate it"
            )
        # the reference sees the antenna: match its velocity, v + C_nb (ω × l)
        vel_match = vel_ins + lever_arm_offsets(C_all, lever, rate_cols)[1]
    # the INS antenna in ECEF, for the clock match on positions when the reference logs no
    # velocity (at some epochs: the match may run on a stretch of them)
    pos_ins_e = None
    if not np.isfinite(ref.vel_ned_mps).any(axis=1).all():
        pos_ins_e = ecef_from_llh(llh_ins)
    if pos_ins_e is not None and np.any(lever != 0) and C_all is not None:
        dp = lever_arm_offsets(C_all, lever, None)[0]
        pos_ins_e = pos_ins_e + ecef_from_ned_vec(
            C_en_from_latlon(llh_ins[:, 0], llh_ins[:, 1]), dp
        )
    timing = replace(timing, q_nb_ins=q, pos_ins_e_m=pos_ins_e)
    clock, w4, check = relate_start(timing, llh_ins, vel_match, ref, opt, _files(log))
    checked = meanwhile(check, len(ins))  # the known clocks' motion check, beside the rest
    warns += w4
    at_check = len(warns)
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
    # (pandas copy-on-write: the INS columns are shared with the log, not copied; 91 MB on a
    # 3-hour 50 Hz flight)
    ins_full = ins.data.assign(**{T_GPS_NS: t_ins_gps})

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
    # position: Hermite in ECEF with the INS velocity; velocity: linear in NED; both made
    # from the INS rows the epochs fall between only (the same numbers, row by row)
    near, br_near = bracket_rows(br)
    at = np.flatnonzero(rows_p)[near]
    llh_near, vel_near = llh_ins[at], vel_ins[at]
    x_e = ecef_from_llh(llh_near)
    v_e = ecef_from_ned_vec(C_en_from_latlon(llh_near[:, 0], llh_near[:, 1]), vel_near)
    pos_e = hermite(x_e, v_e, br_near)
    vel_n = lerp(vel_near, br_near)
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
    warns += datum_warnings(ins, gnss, dpos[valid])
    if checked is not None:  # the same offset and drift, with the match's curve
        clock, w_check = checked()
        warns[at_check:at_check] = w_check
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
        sigma_time_s=_sigma_time(clock, t_ep),
    )


def _sigma_time(clock: ClockRelation, t_gps_ns: np.ndarray) -> np.ndarray:
    """1σ of the clock relation at each epoch [s], offset and drift taken as independent."""
    dt = (t_gps_ns - clock.t_mid_gps_ns).astype(np.float64) / NS_PER_S
    s_d = clock.sigma_drift_ppm if np.isfinite(clock.sigma_drift_ppm) else 0.0
    out: np.ndarray = np.sqrt(clock.sigma_offset_s**2 + (s_d * 1e-6 * dt) ** 2)
    return out


def _files(log: FlightLog) -> str:
    return " + ".join(s.path for s in log.sources) or "<flight log>"
