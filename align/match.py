"""Clock relation INS → reference estimated from the motion both recorders saw.

Times here are float seconds on a common origin; the INS times already carry the coarse
prior (their nominal conversion to GPS time). The relation fitted is
``t_ref = t_ins + δ + d·(t_ins − t_mid)`` (δ in s, d dimensionless, reported in ppm).

1. Wide search (only when the INS has no absolute time): normalised FFT cross-correlation of
   the two NED velocity records over every lag with enough overlap (the velocity vector, not
   only the speed profile: a cruise at constant speed still has its turns).
2. Coarse grid: mean squared velocity difference (per-trial mean removed) on a grid of trial
   offsets around the prior; its prominent local minima give the ambiguity ratio.
3. Fine: Gauss–Newton least squares over (δ, d) on every epoch, on high-passed velocity
   differences (a local straight-line fit over ``highpass_s`` is removed from residuals and
   Jacobian, which projects out slowly varying INS velocity errors such as Schuler
   oscillations), with outlier rejection. The 1σ is the least-squares covariance scaled by
   the residual scatter and inflated for the residuals' lag-1 autocorrelation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from align.peaks import prominent_peaks

#: trial offsets in the coarse grid are this far apart (s)
COARSE_STEP_S = 0.05
#: at most this many reference epochs are used in the coarse grid (evenly picked)
COARSE_MAX_EPOCHS = 2000
#: at most this many reference epochs enter the fine fit (evenly picked; long flights)
FINE_MAX_EPOCHS = 30_000
#: the match is refused when the offset's 1σ exceeds this (s): no usable motion
MAX_SIGMA_OFFSET_S = 0.2
#: drift is estimated only when its 1σ would be below this (ppm); else it is held at 0
MAX_SIGMA_DRIFT_PPM = 20.0


@dataclass(frozen=True, slots=True)
class MatchResult:
    """Offset δ (s) and drift (ppm) at ``t_mid_s``, 1σ each, and the diagnostic curve."""

    offset_s: float
    sigma_offset_s: float
    drift_ppm: float
    sigma_drift_ppm: float
    drift_estimated: bool
    ambiguity: float
    trial_offsets_s: np.ndarray
    trial_cost: np.ndarray
    n_used: int
    rms_mps: float
    coarse_offset_s: float


class NoMotionError(ValueError):
    """The data do not determine the offset (no usable motion, or no overlap)."""


def wide_search(
    t_ins: np.ndarray,
    v_ins: np.ndarray,
    t_ref: np.ndarray,
    v_ref: np.ndarray,
    min_overlap_s: float = 60.0,
) -> tuple[float, float]:
    """Best lag τ (s, ``t_ref ≈ t_ins + τ``) of two velocity records and its correlation.

    ``v_*`` are (n, k): NED velocity (k = 3), or speed (k = 1). Both records are put on one
    uniform grid (10 Hz, coarser for very long records) with a validity mask (zero across
    gaps), and the masked normalised cross-correlation, summed over the k components, is
    evaluated at every lag by FFT. Lags with less than ``min_overlap_s`` of overlap are skipped.
    """
    span = max(t_ins[-1], t_ref[-1]) - min(t_ins[0], t_ref[0])
    dt = max(0.1, span / 2**20)

    def grid(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        g = np.arange(t[0], t[-1], dt)
        step = np.diff(t)
        w = np.ones(g.shape[0])
        for i in np.flatnonzero(step > max(1.0, 5 * float(np.median(step)))):
            w[(g > t[i]) & (g < t[i + 1])] = 0.0  # do not correlate across gaps
        y = np.stack([np.interp(g, t, v[:, j]) for j in range(v.shape[1])], axis=1)
        y = y - np.average(y, axis=0, weights=w)
        return y, w, float(g[0])

    a, wa, ta0 = grid(t_ins, v_ins)
    b, wb, tb0 = grid(t_ref, v_ref)
    nfft = 1 << int(np.ceil(np.log2(a.shape[0] + b.shape[0])))

    def xc(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        # c[k] = Σ_j x[j] y[j + k] for k = -(len x − 1) … len y − 1
        r = np.fft.irfft(np.conj(np.fft.rfft(x, nfft)) * np.fft.rfft(y, nfft), nfft)
        out: np.ndarray = np.concatenate((r[-(x.shape[0] - 1) :], r[: y.shape[0]]))
        return out

    num = sum(xc(a[:, j] * wa, b[:, j] * wb) for j in range(a.shape[1]))
    ea = xc((a * a).sum(axis=1) * wa, wb)
    eb = xc(wa, (b * b).sum(axis=1) * wb)
    cnt = xc(wa, wb)
    lags = (np.arange(-(a.shape[0] - 1), b.shape[0]) * dt) + (tb0 - ta0)
    ok = (cnt * dt >= min_overlap_s) & (ea > 1e-12) & (eb > 1e-12)
    if not ok.any():
        raise NoMotionError(f"the two records never overlap by {min_overlap_s:.0f} s at any lag")
    ncc = np.where(ok, num / np.sqrt(np.where(ok, ea * eb, 1.0)), -np.inf)
    k = int(np.argmax(ncc))
    return float(lags[k]), float(ncc[k])


def cost_curve(
    t_ins: np.ndarray,
    v_ins: np.ndarray,
    t_ref: np.ndarray,
    v_ref: np.ndarray,
    offsets: np.ndarray,
    min_inside: float = 0.5,
    max_epochs: int = COARSE_MAX_EPOCHS,
) -> np.ndarray:
    """Mean squared velocity difference (m²/s², per-axis mean removed) at each trial offset."""
    if t_ref.shape[0] > max_epochs:
        pick = np.linspace(0, t_ref.shape[0] - 1, max_epochs).astype(np.int64)
        t_ref, v_ref = t_ref[pick], v_ref[pick]
    # the INS on a uniform grid once (sorted queries: fast), then gathers, not searches
    step = max(float(np.median(np.diff(t_ins))), 1e-3)
    g = np.arange(t_ins[0], t_ins[-1] + 0.5 * step, step)
    vg = np.stack([np.interp(g, t_ins, col) for col in np.ascontiguousarray(v_ins.T)], axis=1)
    tq = t_ref[None, :] - offsets[:, None]
    inside = (tq >= t_ins[0]) & (tq <= t_ins[-1])
    x = np.clip((tq - g[0]) / step, 0.0, g.shape[0] - 1.000001)
    i0 = x.astype(np.int64)
    fr = x - i0
    total = np.zeros(offsets.shape[0])
    cnt = inside.sum(axis=1)
    for ax in range(v_ins.shape[1]):
        vi = vg[i0, ax] * (1.0 - fr) + vg[i0 + 1, ax] * fr
        d = np.where(inside, v_ref[None, :, ax] - vi, 0.0)
        mean = d.sum(axis=1) / np.maximum(cnt, 1)
        total += (np.where(inside, (d - mean[:, None]) ** 2, 0.0)).sum(axis=1)
    out: np.ndarray = np.where(
        cnt >= min_inside * t_ref.shape[0], total / np.maximum(cnt, 1), np.nan
    )
    return out


def ambiguity_of(cost: np.ndarray) -> tuple[int, float]:
    """Index of the best trial and the ratio best / second-best prominent local minimum."""
    finite = np.isfinite(cost)
    if not finite.any():
        raise NoMotionError("no trial offset gives enough overlap")
    c = np.where(finite, cost, np.nanmax(cost))
    best = int(np.argmin(c))
    span = float(c.max() - c.min())
    if span <= 0:
        return best, 1.0
    peaks = prominent_peaks(-np.concatenate(([c.max()], c, [c.max()])), 0.05 * span)
    mins = sorted(float(c[p - 1]) for p in peaks if p - 1 != best)
    if not mins:
        return best, 0.0
    return best, float(c[best] / mins[0]) if mins[0] > 0 else 1.0


def _segments(t: np.ndarray) -> np.ndarray:
    """Segment label per epoch: a new segment starts after a step > 5 median steps."""
    step = np.diff(t)
    med = float(np.median(step)) if step.size else 1.0
    return np.concatenate(([0], np.cumsum(step > 5 * med)))


def highpass(x: np.ndarray, seg: np.ndarray, t: np.ndarray, window_s: float) -> np.ndarray:
    """``x`` minus its local straight-line fit over ``window_s`` within each segment, (m, k).

    The line is fitted (least squares in time) to the epochs within ±``window_s``/2 (by epoch
    count) of each epoch and evaluated there: in the middle of a segment that is the centred
    moving average, and near a segment's ends, where the window is one-sided, linear trends
    (an INS velocity error's ramp, a position error's drift) are still removed exactly.
    """
    step = float(np.median(np.diff(t))) if t.shape[0] > 1 else 1.0
    half = max(1, round(window_s / step / 2))
    out = np.empty_like(x)
    for s in np.unique(seg):
        idx = np.flatnonzero(seg == s)
        n = idx.shape[0]
        xs = x[idx]
        ts = t[idx] - t[idx][0]

        def csum(a: np.ndarray) -> np.ndarray:
            return np.concatenate((np.zeros((1, *a.shape[1:])), np.cumsum(a, axis=0)))

        c1, ct, ctt = csum(np.ones(n)), csum(ts), csum(ts * ts)
        cx, ctx = csum(xs), csum(ts[:, None] * xs)
        i = np.arange(n)
        lo, hi = np.clip(i - half, 0, n), np.clip(i + half + 1, 0, n)
        s0, s1, s2 = c1[hi] - c1[lo], ct[hi] - ct[lo], ctt[hi] - ctt[lo]
        sx, stx = cx[hi] - cx[lo], ctx[hi] - ctx[lo]
        den = s0 * s2 - s1 * s1
        ok = den > 1e-12 * np.maximum(s0 * s2, 1e-300)
        slope = (
            np.where(ok[:, None], (s0[:, None] * stx - s1[:, None] * sx), 0.0)
            / np.where(ok, den, 1.0)[:, None]
        )
        fit = (sx - slope * s1[:, None]) / s0[:, None] + slope * ts[:, None]
        out[idx] = xs - fit
    return out


def fine_fit(
    t_ins: np.ndarray,
    v_ins: np.ndarray,
    t_ref: np.ndarray,
    v_ref: np.ndarray,
    w_ref: np.ndarray,
    offset0: float,
    t_mid: float,
    *,
    highpass_s: float,
    drift0_ppm: float = 0.0,
    fit_drift: bool = True,
    max_gap_s: float = 1.0,
    nuisance: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[float, float, float, float, int, float, bool]:
    """Gauss–Newton on (δ, d); returns δ, σδ, d_ppm, σd_ppm, epochs used, rms, drift fitted.

    ``nuisance`` (times (p,), values (p, k, q)): velocity-error signatures on the INS time
    base, fitted alongside with free coefficients (see
    :func:`align.signatures.ins_error_signatures`).
    """
    a_ins = np.gradient(v_ins, t_ins, axis=0)
    # the columns contiguous once: np.interp would copy a strided column at every call
    v_cols, a_cols = np.ascontiguousarray(v_ins.T), np.ascontiguousarray(a_ins.T)
    nz_fit = None  # the nuisance signatures' times, (k, q) and contiguous columns
    if nuisance is not None:
        t_nz, val = nuisance
        nz_fit = (t_nz, val.shape[1:], np.ascontiguousarray(val.reshape(val.shape[0], -1).T))
    off, drift = offset0, drift0_ppm
    use = np.ones(t_ref.shape[0], bool)
    cov = np.full((2, 2), np.inf)
    s2, rho = 1.0, 0.0
    npar = 2 if fit_drift else 1
    rms = float("nan")
    for it in range(10):
        k = 1.0 + drift * 1e-6
        tq = (t_ref - off + drift * 1e-6 * t_mid) / k
        j = np.clip(np.searchsorted(t_ins, tq, side="right") - 1, 0, t_ins.shape[0] - 2)
        sel = (tq >= t_ins[0]) & (tq <= t_ins[-1]) & use & (t_ins[j + 1] - t_ins[j] <= max_gap_s)
        if sel.sum() < 10:
            raise NoMotionError("fewer than 10 reference epochs overlap the INS")
        tqs, trs = tq[sel], t_ref[sel]
        vi = np.stack([np.interp(tqs, t_ins, col) for col in v_cols], axis=1)
        ai = np.stack([np.interp(tqs, t_ins, col) for col in a_cols], axis=1)
        r = v_ref[sel] - vi
        J = np.stack([ai / k, ai * ((tqs - t_mid) * 1e-6 / k)[:, None]], axis=2)[:, :, :npar]
        if nz_fit is not None:
            t_nz, (k_nz, q_nz), nz_cols = nz_fit
            nz = np.stack([np.interp(tqs, t_nz, col) for col in nz_cols], 1)
            J = np.concatenate((J, nz.reshape(-1, k_nz, q_nz)), axis=2)
        # projecting out slow INS errors: high-pass residual and Jacobian alike
        seg = _segments(trs)
        rh = highpass(r, seg, trs, highpass_s)
        Jh = highpass(J.reshape(J.shape[0], -1), seg, trs, highpass_s).reshape(J.shape)
        wv = w_ref[sel]
        N = np.einsum("m,mip,miq->pq", wv, Jh, Jh)
        g = np.einsum("m,mip,mi->p", wv, Jh, rh)
        scale = np.sqrt(np.diag(N))
        if not np.all(scale > 0) or np.linalg.cond(N / np.outer(scale, scale)) > 1e12:
            raise NoMotionError("velocity differences do not depend on the offset (no motion)")
        dx = -np.linalg.solve(N, g)
        off += float(dx[0])
        if abs(off - offset0) > 1.0:
            raise NoMotionError(
                f"the fine clock fit left the coarse match ({offset0:+.3f} s → {off:+.3f} s): "
                "too little motion to fix the offset"
            )
        if fit_drift:
            drift += float(dx[1])
        res = rh + np.einsum("mip,p->mi", Jh, dx)
        s2 = float(np.einsum("m,mi,mi->", wv, res, res)) / max(res.size - npar, 1)
        cov = np.full((2, 2), np.inf)
        cov[:npar, :npar] = (np.linalg.inv(N) * s2)[:npar, :npar]
        if res.shape[0] > 3:
            num = float(np.sum(res[1:] * res[:-1]))
            den = float(np.sum(res * res))
            rho = min(max(num / den if den > 0 else 0.0, 0.0), 0.98)
        rms = float(np.sqrt(np.mean(np.sum(res**2, axis=1))))
        # robust: drop epochs beyond 5 σ of the weighted residual scatter, then iterate
        z = np.sqrt(wv * np.mean(res**2, axis=1))
        new_use = use.copy()
        new_use[np.flatnonzero(sel)[z > 5.0 * np.sqrt(s2)]] = False
        if abs(dx[0]) < 1e-7 and np.array_equal(new_use, use) and it > 0:
            break
        use = new_use
    infl = (1.0 + rho) / (1.0 - rho)
    sig_off = float(np.sqrt(cov[0, 0] * infl))
    sig_d = float(np.sqrt(cov[1, 1] * infl)) if fit_drift else float("nan")
    return off, sig_off, drift, sig_d, int(use.sum()), rms, fit_drift


def match_clocks(
    t_ins: np.ndarray,
    v_ins: np.ndarray,
    t_ref: np.ndarray,
    v_ref: np.ndarray,
    sigma_vel_ref: np.ndarray,
    t_mid: float,
    *,
    window_s: float,
    wide: bool,
    highpass_s: float = 120.0,
    given_drift_ppm: float | None = None,
    max_gap_s: float = 1.0,
    nuisance: tuple[np.ndarray, np.ndarray] | None = None,
    coarse_epochs: int = COARSE_MAX_EPOCHS,
    fine: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> MatchResult:
    """Estimate δ and d (see module docstring). Arrays: t (m,), v (m, k) m/s, σ (m,).

    ``v`` holds the k velocity components both records have (N, E, D or fewer).
    ``fine`` = (t_ins, y_ins, t_ref, y_ref, σ_ref): other series for the fine fit (the
    reference's positions when it logs no velocity: differentiated positions are too noisy
    for a millisecond fit, while the positions themselves carry the timing as v·τ in turns).
    """
    center = 0.0
    if wide:
        center, _ = wide_search(t_ins, v_ins, t_ref, v_ref)
    offsets = center + np.arange(-window_s, window_s + 1e-9, COARSE_STEP_S)
    cost = cost_curve(t_ins, v_ins, t_ref, v_ref, offsets, max_epochs=coarse_epochs)
    best, amb = ambiguity_of(cost)
    coarse = float(offsets[best])
    lo, mid = float(np.nanmin(cost)), float(np.nanmedian(cost))
    if not mid - lo > 0.05 * lo + 1e-6:
        raise NoMotionError(
            f"the velocity match is flat over ±{window_s:g} s (cost {lo:.3g} to {mid:.3g} m²/s²): "
            "no usable motion (the flight needs speed or heading changes)"
        )
    w = 1.0 / np.maximum(sigma_vel_ref, 1e-3) ** 2
    if fine is not None:  # the fine fit on other quantities (positions) than the coarse one
        t_ins, v_ins, t_ref, v_ref, sig = fine
        w = 1.0 / np.maximum(sig, 1e-3) ** 2
    if t_ref.shape[0] > FINE_MAX_EPOCHS:
        every = int(np.ceil(t_ref.shape[0] / FINE_MAX_EPOCHS))
        t_ref, v_ref, w = t_ref[::every], v_ref[::every], w[::every]
    fit_drift = given_drift_ppm is None
    drift0 = given_drift_ppm if given_drift_ppm is not None else 0.0
    res = fine_fit(
        t_ins,
        v_ins,
        t_ref,
        v_ref,
        w,
        coarse,
        t_mid,
        highpass_s=highpass_s,
        max_gap_s=max_gap_s,
        nuisance=nuisance,
        drift0_ppm=drift0,
        fit_drift=fit_drift,
    )
    sig_unobservable = float("nan")
    if fit_drift and not res[3] < MAX_SIGMA_DRIFT_PPM:
        sig_unobservable = res[3]  # the drift stays this uncertain: reported as its 1σ
        res = fine_fit(
            t_ins,
            v_ins,
            t_ref,
            v_ref,
            w,
            coarse,
            t_mid,
            highpass_s=highpass_s,
            max_gap_s=max_gap_s,
            nuisance=nuisance,
            drift0_ppm=0.0,
            fit_drift=False,
        )
    off, sig_off, drift, sig_d, n_used, rms, fitted = res
    if not fitted and np.isfinite(sig_unobservable):
        sig_d = sig_unobservable
    if not sig_off < MAX_SIGMA_OFFSET_S or abs(off - coarse) > 5 * COARSE_STEP_S + 3 * sig_off:
        raise NoMotionError(
            f"the motion does not determine the clock offset (1σ {sig_off:.3f} s, coarse "
            f"{coarse:+.3f} s, fine {off:+.3f} s); the flight needs speed or heading changes"
        )
    return MatchResult(off, sig_off, drift, sig_d, fitted, amb, offsets, cost, n_used, rms, coarse)
