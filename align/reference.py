"""Reference (GNSS) epochs: which are usable, their stated accuracies, and their outages.

An epoch is rejected, with a reason counted in ``rejected``, when its fix type is below the
minimum (``"fix type"``), its stated horizontal accuracy is worse than allowed (``"stated
accuracy"``) or its position is missing (NaN, or exactly 0°/0° as receivers write before a
fix: ``"no position"``). When the log states no accuracy, defaults by fix type are used and an
ASSUMED warning says so (:data:`DEFAULT_SIGMAS`).

The measurement σ are the stated (or assumed) accuracies with the rounding of the logged
integer fields of both streams added in quadrature (LSB²/12 per field,
:func:`align.streams.quantisation_variance`): MAVLink's cm/s, cdeg course and 1e-7°
positions are part of the difference the smoother sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from align.pair import AlignWarning, AlignWarningKind, Gap
from align.streams import quantisation_variance
from ingest import FIX_3D, FIX_DGPS, FIX_RTK_FIXED, FIX_RTK_FLOAT, Stream
from navbase.units import DEG_TO_RAD, NS_PER_S

#: 1σ (horizontal m, vertical m, velocity per axis m/s) assumed by fix type when none is stated
DEFAULT_SIGMAS: dict[int, tuple[float, float, float]] = {
    FIX_3D: (2.5, 5.0, 0.2),
    FIX_DGPS: (1.0, 2.0, 0.1),
    FIX_RTK_FLOAT: (0.5, 1.0, 0.05),
    FIX_RTK_FIXED: (0.02, 0.05, 0.02),
}
#: a reference step longer than this many median steps is an outage
OUTAGE_STEPS = 3.0


@dataclass(frozen=True, slots=True)
class RefEpochs:
    """Reference epochs on GPS time with validity and 1σ. Shapes (m,) and (m, 3).

    ``sigma_*``: measurement 1σ, the stated accuracy with the quantisation of both streams'
    logged integer fields added in quadrature (see the module docstring).
    """

    t_gps_ns: np.ndarray
    llh: np.ndarray  # rad, rad, m
    vel_ned_mps: np.ndarray  # NaN where absent
    sigma_pos_ned_m: np.ndarray
    sigma_vel_ned_mps: np.ndarray
    usable: np.ndarray  # bool
    reason: np.ndarray  # object array: "" or the rejection reason


def select_epochs(
    gnss: Stream,
    t_gps_ns: np.ndarray,
    *,
    min_fix_type: int,
    max_sigma_h_m: float,
    ins: Stream | None = None,
    sigma_override: tuple[float | None, float | None, float | None] = (None, None, None),
    replace_stated: bool = False,
) -> tuple[RefEpochs, dict[str, int], list[AlignWarning]]:
    """Classify each epoch of ``gnss`` (times ``t_gps_ns``, (m,) int64); ``ins``: the INS
    stream whose quantisation joins the σ (None: the reference's alone).

    ``sigma_override``: the user's 1σ (horizontal m, vertical m, velocity m/s; None: not
    given) used where the log states none instead of the defaults by fix type, and, with
    ``replace_stated``, for every epoch instead of the stated accuracy."""
    df = gnss.data
    m = len(df)
    warns: list[AlignWarning] = []
    llh = np.stack(
        [
            df["lat_deg"].to_numpy(np.float64) * DEG_TO_RAD,
            df["lon_deg"].to_numpy(np.float64) * DEG_TO_RAD,
            df["alt_m"].to_numpy(np.float64),
        ],
        axis=1,
    )
    fix = df["fix_type"].to_numpy(np.float64)
    vel = np.full((m, 3), np.nan)
    for j, c in enumerate(("vel_n_mps", "vel_e_mps", "vel_d_mps")):
        if gnss.has(c):
            vel[:, j] = df[c].to_numpy(np.float64)
    fix_i = np.nan_to_num(fix, nan=0.0).astype(np.int64)
    # σ by fix type 3 … 6 (an unknown one as a 3D fix), looked up per epoch in one step
    by_fix = np.array([DEFAULT_SIGMAS.get(f, DEFAULT_SIGMAS[FIX_3D]) for f in range(3, 7)])
    defaults = by_fix[np.clip(fix_i, 3, 6) - 3].reshape(m, 3)
    for j, s_user in enumerate(sigma_override):
        if s_user is not None:
            defaults[:, j] = s_user

    def col(name: str, j: int) -> tuple[np.ndarray, int]:
        v = df[name].to_numpy(np.float64) if name in df.columns else np.full(m, np.nan)
        if replace_stated and sigma_override[j] is not None:
            return defaults[:, j].copy(), 0
        bad = ~(np.isfinite(v) & (v > 0))
        return np.where(bad, defaults[:, j], v), int(bad.sum())

    sh, nh = col("sigma_h_m", 0)
    sv, nv = col("sigma_v_m", 1)
    svel, nvel = col("sigma_vel_mps", 2)
    if np.all(np.isnan(vel)):
        nvel = 0
    for name, k, j in (("horizontal", nh, 0), ("vertical", nv, 1), ("velocity", nvel, 2)):
        if k and sigma_override[j] is None:
            warns.append(
                AlignWarning(
                    AlignWarningKind.ASSUMED,
                    f"reference ({gnss.source}) states no {name} accuracy for {k} of {m} "
                    f"epochs; assumed by fix type (3D fix: {DEFAULT_SIGMAS[FIX_3D][j]} m"
                    f"{'/s' if j == 2 else ''} 1σ)",
                    count=k,
                )
            )
    reason = np.full(m, "", dtype=object)
    no_pos = ~np.isfinite(llh).all(axis=1) | ((llh[:, 0] == 0) & (llh[:, 1] == 0))
    reason[sh > max_sigma_h_m] = "stated accuracy"
    reason[no_pos] = "no position"
    reason[fix_i < min_fix_type] = "fix type"
    usable = reason == ""
    names, counts = np.unique(reason[~usable].astype(str), return_counts=True)
    rejected = {str(r): int(c) for r, c in zip(names, counts, strict=True)}
    q_pos, q_vel = quantisation_variance(gnss, llh, vel)
    if ins is not None:
        qi_pos, qi_vel = quantisation_variance(ins, llh, vel)
        q_pos, q_vel = q_pos + qi_pos, q_vel + qi_vel
    ref = RefEpochs(
        t_gps_ns=np.asarray(t_gps_ns, np.int64),
        llh=llh,
        vel_ned_mps=vel,
        sigma_pos_ned_m=np.sqrt(np.stack([sh, sh, sv], axis=1) ** 2 + q_pos),
        sigma_vel_ned_mps=np.sqrt(np.stack([svel, svel, svel], axis=1) ** 2 + q_vel),
        usable=usable,
        reason=reason,
    )
    return ref, rejected, warns


def nominal_step_ns(t_gps_ns: np.ndarray) -> float:
    """The stream's nominal step (ns): the median step, or the mean one for bursty streams.

    Telemetry links deliver messages in bursts (median step far below the mean); outages are
    then judged against the mean step, so that the bursts are not each reported.
    """
    step = np.diff(t_gps_ns)
    med = float(np.median(step))
    mean = float(np.mean(step))
    return mean if med < 0.5 * mean else med


#: at most this many outages are reported one by one; the rest are summarised
MAX_LISTED = 5


def outages(t_gps_ns: np.ndarray, source: str) -> list[AlignWarning]:
    """Warnings for reference steps longer than :data:`OUTAGE_STEPS` nominal steps."""
    if t_gps_ns.shape[0] < 3:
        return []
    step = np.diff(t_gps_ns)
    nom = nominal_step_ns(t_gps_ns)
    long = np.flatnonzero(step > OUTAGE_STEPS * nom)
    warns: list[AlignWarning] = []
    for i in sorted(long[np.argsort(step[long])[::-1][:MAX_LISTED]]):
        a, b = int(t_gps_ns[i]), int(t_gps_ns[i + 1])
        warns.append(
            AlignWarning(
                AlignWarningKind.OUTAGE,
                f"reference ({source}) has no epoch for {(b - a) / NS_PER_S:.1f} s "
                f"(nominal step {nom / NS_PER_S:.3f} s)",
                a / NS_PER_S,
                b / NS_PER_S,
            )
        )
    if long.shape[0] > MAX_LISTED:
        rest = long.shape[0] - MAX_LISTED
        warns.append(
            AlignWarning(
                AlignWarningKind.OUTAGE,
                f"reference ({source}) has {long.shape[0]} outages longer than "
                f"{OUTAGE_STEPS * nom / NS_PER_S:.2f} s in all, "
                f"{float(step[long].sum()) / NS_PER_S:.1f} s together; the {rest} shorter "
                "ones are not listed one by one",
                float(t_gps_ns[0]) / NS_PER_S,
                float(t_gps_ns[-1]) / NS_PER_S,
                count=rest,
            )
        )
    return warns


def stretch_gaps(t_gps_ns: np.ndarray, valid: np.ndarray, why: np.ndarray) -> list[Gap]:
    """Stretches longer than :data:`OUTAGE_STEPS` median steps with no valid epoch.

    ``why`` (m,) names why each invalid epoch is invalid; a gap's reason is the commonest among
    the epochs inside it, or ``"reference outage"`` when the reference has no epoch there.
    Leading and trailing invalid stretches are gaps too.
    """
    if t_gps_ns.shape[0] < 2:
        return []
    med = nominal_step_ns(t_gps_ns)
    iv = np.flatnonzero(valid)
    gaps: list[Gap] = []

    def reason(lo: int, hi: int) -> str:  # epochs lo..hi-1 are invalid
        if hi <= lo:
            return "reference outage"
        names, counts = np.unique(why[lo:hi].astype(str), return_counts=True)
        return str(names[int(np.argmax(counts))])

    if iv.shape[0] == 0:
        return [Gap(int(t_gps_ns[0]), int(t_gps_ns[-1]), reason(0, t_gps_ns.shape[0]))]
    if iv[0] > 0:
        gaps.append(Gap(int(t_gps_ns[0]), int(t_gps_ns[iv[0]]), reason(0, int(iv[0]))))
    long = np.flatnonzero(np.diff(t_gps_ns[iv]) > OUTAGE_STEPS * med)
    for j in long:
        a, b = int(iv[j]), int(iv[j + 1])
        gaps.append(Gap(int(t_gps_ns[a]), int(t_gps_ns[b]), reason(a + 1, b)))
    if iv[-1] < t_gps_ns.shape[0] - 1:
        last = int(iv[-1])
        gaps.append(
            Gap(int(t_gps_ns[last]), int(t_gps_ns[-1]), reason(last + 1, t_gps_ns.shape[0]))
        )
    return gaps
