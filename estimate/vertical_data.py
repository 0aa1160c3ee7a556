"""The decimated problem the vertical-loop identification evaluates its likelihood on.

The reference epochs after the first are cut into consecutive blocks of ``m`` epochs (at most
``SmootherOptions.vertical_identify_max_block_s`` long, about ``vertical_identify_epochs``
blocks over the flight); the first epoch stays alone (it sets the initial state, as in the full
run). Each block becomes one model epoch at its mean time with

- measurement z̄ = the mean of its finite components, ``H̄`` their mean row, variance R̄ = ΣR/c²
  (c components averaged; white reference noise, the full run's own assumption);
- the INS state over the model interval from the previous block's time: the dt-weighted mean of
  the full-rate intervals whose midpoints fall inside it (midpoint position, velocity, C_nb,
  interval-mean specific force, share of the loop closed).

A block mean equals the state at the block's mean time up to the state's curvature over the
block, (ωT)²/24 of the signal at frequency ω (0.08 % for a 0.02 rad/s loop and 7 s blocks),
while the noise falls by √c: the slow loop dynamics keep their information at a fraction of the
cost. Candidate models share this problem (:func:`candidate_transitions`), and the sources'
sensitivity to the loop's gains is measured on it (:func:`gain_covariance`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from estimate.ins3d import Inputs3d
from estimate.ins3d_dynamics import (
    Intervals,
    base_system_matrices,
    discretise_into,
    intervals,
    noise,
)
from estimate.ins3d_measure import Measurements, measurements
from estimate.ins3d_model import (
    ATT,
    BA,
    BG,
    FLIGHT_MEANS,
    HEADING,
    N_STATES,
    VerticalChannel,
    add_vertical,
    earth_rates,
    vertical_noise_density,
)
from estimate.kalman import KalmanSetup, filter_smooth
from estimate.kalman_stats import smoothed_mean
from estimate.names import Source
from estimate.options import SmootherOptions
from estimate.parallel import split_map


@dataclass(frozen=True)
class Decimated:
    """The block-averaged problem: ``iv`` (nb − 1 intervals), ``z`` (nb, 6), ``H`` (nb, 6, k),
    ``R`` (nb, 6), the prior ``x0``/``P0``, ``t_s`` (nb,) block times [s], ``C_nb`` (nb, 3, 3)
    and ``lat_rad``/``h_m``/``vel_ned_mps`` block means, ``block`` epochs per block,
    ``n_components``: finite measurement components (for the model-order penalty), ``F0``
    (nb − 1, 16, 16): the intervals' system matrices without the vertical channel, which every
    candidate channel shares (:func:`base_system_matrices`)."""

    iv: Intervals
    z: np.ndarray
    H: np.ndarray
    R: np.ndarray
    x0: np.ndarray
    P0: np.ndarray
    t_s: np.ndarray
    C_nb: np.ndarray
    lat_rad: np.ndarray
    h_m: np.ndarray
    vel_ned_mps: np.ndarray
    block: int
    n_components: int
    state_names: tuple[str, ...]
    F0: np.ndarray

    @property
    def n_epochs(self) -> int:
        return int(self.t_s.size)


def block_size(inp: Inputs3d, options: SmootherOptions) -> int:
    """Reference epochs per block: about ``vertical_identify_epochs`` blocks, none longer than
    ``vertical_identify_max_block_s``, at least 1."""
    n = inp.t_s.size
    if n < 3:
        return 1
    dt = float(np.median(np.diff(inp.t_s)))
    by_count = math.ceil((n - 1) / max(1, options.vertical_identify_epochs))
    by_time = max(1, math.floor(options.vertical_identify_max_block_s / dt)) if dt > 0 else 1
    return max(1, min(by_count, by_time))


def _block_sums(a: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return np.add.reduceat(a, starts, axis=0)


def decimate(inp: Inputs3d, options: SmootherOptions) -> Decimated:
    """The block-averaged problem of ``inp`` (see the module docstring)."""
    meas: Measurements = measurements(inp, options)
    full = intervals(inp)
    m = block_size(inp, options)
    n = inp.t_s.size
    starts = np.concatenate([[0], np.arange(1, n, m)])
    counts = np.diff(np.append(starts, n)).astype(np.float64)
    t_b = _block_sums(inp.t_s, starts) / counts

    ok = np.isfinite(meas.z)
    c = _block_sums(ok.astype(np.float64), starts)  # (nb, 6) components averaged
    z_sum = _block_sums(np.where(ok, meas.z, 0.0), starts)
    r_sum = _block_sums(np.where(ok, meas.R, 0.0), starts)
    h_sum = _block_sums(np.where(ok[:, :, None], meas.H, 0.0), starts)
    has = c > 0
    cc = np.where(has, c, 1.0)
    z = np.where(has, z_sum / cc, np.nan)
    R = np.where(has, r_sum / cc**2, np.nan)
    H = h_sum / cc[:, :, None]
    C_b = _block_sums(inp.C_nb, starts) / counts[:, None, None]

    # model interval j ends at block time t_b[j]; full-rate interval i (midpoint tm) goes to j
    tm = 0.5 * (inp.t_s[1:] + inp.t_s[:-1])
    j = np.clip(np.searchsorted(t_b, tm, side="left"), 1, t_b.size - 1) - 1  # 0-based interval
    nb1 = t_b.size - 1
    w = full.dt_s
    wsum = np.bincount(j, weights=w, minlength=nb1)
    empty = wsum <= 0.0

    def mean(a: np.ndarray) -> np.ndarray:
        flat = a.reshape(a.shape[0], -1)
        out = (
            np.stack(
                [
                    np.bincount(j, weights=w * flat[:, q], minlength=nb1)
                    for q in range(flat.shape[1])
                ],
                -1,
            )
            / np.where(empty, 1.0, wsum)[:, None]
        )
        if empty.any():  # no full-rate interval inside (cannot happen for m ≥ 1; kept safe)
            near = np.clip(np.searchsorted(tm, t_b[1:]), 0, tm.size - 1)
            out[empty] = flat[near[empty]]
        return out.reshape((nb1, *a.shape[1:]))

    iv = Intervals(
        dt_s=np.diff(t_b),
        lat_rad=mean(full.lat_rad),
        h_m=mean(full.h_m),
        vel_ned_mps=mean(full.vel_ned_mps),
        C_nb=mean(full.C_nb),
        fsp_ned_mps2=mean(full.fsp_ned_mps2),
        loop_on=mean(full.loop_on),
    )
    lat_b = _block_sums(inp.lat_rad, starts) / counts
    h_b = _block_sums(inp.h_m, starts) / counts
    v_b = _block_sums(inp.vel_ned_mps, starts) / counts[:, None]
    return Decimated(
        iv=iv,
        z=z,
        H=H,
        R=R,
        x0=meas.x0,
        P0=meas.P0,
        t_s=t_b,
        C_nb=C_b,
        lat_rad=lat_b,
        h_m=h_b,
        vel_ned_mps=v_b,
        block=m,
        n_components=int(np.isfinite(z).sum()),
        state_names=inp.state_names,
        F0=base_system_matrices(iv),
    )


def candidate_transitions(
    dec: Decimated, options: SmootherOptions, channels: Sequence[VerticalChannel]
) -> tuple[np.ndarray, np.ndarray]:
    """Φ and Q_d (b, nb, k, k) of each candidate vertical channel on the decimated problem
    (index 0 of the epoch axis unused, the clock block identity/zero)."""
    k = dec.x0.size
    nb = dec.n_epochs
    b = len(channels)
    if k != N_STATES or nb < 2:  # (the clock block: identity/zero around the series)
        Phi = np.zeros((b, nb, k, k))
        Qd = np.zeros((b, nb, k, k))
        Phi[:, :] = np.eye(k)
    else:  # the series fills epochs 1 … in place: only epoch 0 is set here
        Phi, Qd = np.empty((b, nb, k, k)), np.empty((b, nb, k, k))
        Phi[:, 0], Qd[:, 0] = np.eye(k), 0.0
    if nb < 2:
        return Phi, Qd
    Q = noise(options)
    iv = dec.iv
    for q, ch in enumerate(channels):
        on = iv.loop_on if ch.aid_psd_m2_s > 0.0 else None
        F = add_vertical(dec.F0.copy(), ch, on)
        Qv = vertical_noise_density(ch)
        Qc = Q + Qv if on is None else Q + Qv * (on**2)[:, None, None]
        blocks = np.s_[q, 1:, :N_STATES, :N_STATES]  # all of each epoch without clock states
        discretise_into(F, Qc, iv.dt_s, Phi[blocks], Qd[blocks])
    return Phi, Qd


def decimated_setup(dec: Decimated, options: SmootherOptions, ch: VerticalChannel) -> KalmanSetup:
    """A :class:`KalmanSetup` of the decimated problem with one vertical channel (no gate)."""
    Phi, Qd = candidate_transitions(dec, options, [ch])
    return KalmanSetup(
        state_names=dec.state_names,
        x0=dec.x0,
        P0=dec.P0,
        Phi=Phi[0],
        Qd=Qd[0],
        z=dec.z,
        H=dec.H,
        R=np.where(np.isfinite(dec.z), dec.R, 1.0),
        gate_sigma=math.inf,
    )


#: the sources whose σ the loop's uncertainty widens (flight means, then the final attitude)
SPREAD_NAMES: tuple[str, ...] = (
    *FLIGHT_MEANS,
    Source.TILT_N_FINAL,
    Source.TILT_E_FINAL,
    Source.HEADING_ERROR_FINAL,
)


def mean_rows(dec: Decimated) -> np.ndarray:
    """A (nb, 12, k): the flight-mean rows of :data:`SPREAD_NAMES` on the blocks."""
    nb, k = dec.n_epochs, dec.x0.size
    A = np.zeros((nb, 12, k))
    for a in range(3):
        A[:, a, BG.start + a] = 1.0
        A[:, 3 + a, BA.start + a] = 1.0
    C = dec.C_nb
    A[:, 6, BG], A[:, 7, BG] = C[:, 0], C[:, 1]
    A[:, 8, BA], A[:, 9, BA] = C[:, 0], C[:, 1]
    w_ie, w_en = earth_rates(dec.lat_rad, dec.h_m, dec.vel_ned_mps)
    w = w_ie + w_en
    A[:, 10, BG], A[:, 10, HEADING] = C[:, 0], w[:, 1]
    A[:, 11, BG], A[:, 11, HEADING] = C[:, 1], -w[:, 0]
    return A


def flight_sources(
    dec: Decimated, options: SmootherOptions, ch: VerticalChannel
) -> tuple[np.ndarray, np.ndarray]:
    """:data:`SPREAD_NAMES` from the decimated smoother with channel ``ch``: values (15,) and
    their covariance (15, 15), SI (flight means with the exact smoothed covariance of the
    mean, the final attitude with its own; the two groups taken as uncorrelated)."""
    setup = decimated_setup(dec, options, ch)
    A = mean_rows(dec)
    run = filter_smooth(setup, options.kalman_engine, keep_filtered=False, mean_rows=A)
    y, cov = smoothed_mean(run, setup.Phi, A)
    q = y.size
    C = np.zeros((q + 3, q + 3))
    C[:q, :q] = cov
    C[q:, q:] = run.P_smooth[-1, ATT, ATT]
    return np.concatenate([y, run.x_smooth[-1, ATT]]), C


def gain_covariance(
    dec: Decimated,
    options: SmootherOptions,
    channel: Callable[[np.ndarray], VerticalChannel],
    theta: np.ndarray,
    cov: np.ndarray,
) -> np.ndarray:
    """J Σ_θ Jᵀ (15, 15) of :data:`SPREAD_NAMES`: central differences of the decimated
    smoother's sources along the principal axes u of Σ_θ, Δ_u = (y(θ + u) − y(θ − u))/2,
    Σ_u Δ_u Δ_uᵀ; ``channel`` maps θ to the vertical channel. The 2p smoother runs are
    independent: one part per allowed core (:func:`estimate.parallel.split_map`)."""
    lam, V = np.linalg.eigh(cov)
    steps = [math.sqrt(max(float(lv), 0.0)) * v for lv, v in zip(lam, V.T, strict=True)]
    chans = [channel(theta + s * u) for u in steps for s in (1.0, -1.0)]

    def sources(part: Sequence[VerticalChannel]) -> list[np.ndarray]:
        return [flight_sources(dec, options, ch)[0] for ch in part]

    ys = split_map(sources, chans)
    out = np.zeros((len(SPREAD_NAMES), len(SPREAD_NAMES)))
    for y_p, y_m in zip(ys[0::2], ys[1::2], strict=True):
        d = 0.5 * (y_p - y_m)
        out += np.outer(d, d)
    return out
