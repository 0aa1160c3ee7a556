"""The ``3d`` model's transitions: the INS state over each interval, and Φ, Q_d with the
INS's vertical channel (``estimate.ins3d_model.VerticalChannel``).

:func:`intervals` turns the run's epochs into model intervals (midpoint position, velocity and
C_nb, interval-mean specific force, and the share of each interval a loop closed on the
reference height had it); :func:`transitions` discretises F with the vertical channel added
(chunked over epochs); :func:`fixed_channel` is the channel the options fix without
identification. The block-averaged problem of the identification (``estimate.vertical_data``)
builds its own intervals and calls the same pieces.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from estimate.ins3d_model import (
    N_STATES,
    VerticalChannel,
    add_vertical,
    discretise,
    noise_density,
    system_matrix,
    vertical_noise_density,
)
from estimate.names import VerticalMode
from estimate.options import SmootherOptions

if TYPE_CHECKING:
    from estimate.ins3d import Inputs3d

#: epochs per chunk of the discretisation (bounds the temporary (c, 16, 16) arrays)
CHUNK = 8192


@dataclass(frozen=True)
class Intervals:
    """The INS state over each model interval (c intervals; at full rate (i−1, i], i = 1 … n−1).

    ``dt_s`` (c,) [s]; ``lat_rad``, ``h_m`` (c,); ``vel_ned_mps`` (c, 3); ``C_nb`` (c, 3, 3);
    ``fsp_ned_mps2`` (c, 3): means over the interval; ``loop_on`` (c,): share of the interval a
    loop closed on the reference height had that height (1 = always, 0 = an outage).
    """

    dt_s: np.ndarray
    lat_rad: np.ndarray
    h_m: np.ndarray
    vel_ned_mps: np.ndarray
    C_nb: np.ndarray
    fsp_ned_mps2: np.ndarray
    loop_on: np.ndarray


def interval_slice(iv: Intervals, lo: int, hi: int) -> Intervals:
    """Intervals ``lo:hi`` of ``iv`` (views)."""
    return Intervals(*(getattr(iv, f.name)[lo:hi] for f in dataclasses.fields(Intervals)))


#: a reference interval longer than this many median intervals opens a GNSS-height loop
LOOP_OPEN_AFTER_INTERVALS = 2.5


def intervals(inp: Inputs3d) -> Intervals:
    """The full-rate model intervals of ``inp`` (midpoint INS state, interval-mean force)."""
    a, b = slice(0, -1), slice(1, None)
    dt = np.diff(inp.t_s)
    has_h = np.isfinite(inp.z[:-1, 2])
    on = has_h & (dt <= LOOP_OPEN_AFTER_INTERVALS * float(np.median(dt)))
    return Intervals(
        dt_s=dt,
        lat_rad=0.5 * (inp.lat_rad[a] + inp.lat_rad[b]),
        h_m=0.5 * (inp.h_m[a] + inp.h_m[b]),
        vel_ned_mps=0.5 * (inp.vel_ned_mps[a] + inp.vel_ned_mps[b]),
        C_nb=0.5 * (inp.C_nb[a] + inp.C_nb[b]),
        fsp_ned_mps2=inp.fsp_ned_mps2[b],
        loop_on=on.astype(np.float64),
    )


def aid_psd_m2_s(inp: Inputs3d) -> float:
    """PSD [m²·s] of the reference height's white noise as a GNSS-height loop sees it, σ_D²·Δt
    (median vertical position σ and median reference interval)."""
    sig = inp.sigma[:, 2]
    sig = sig[np.isfinite(sig)]
    if sig.size == 0 or inp.t_s.size < 2:
        return 0.0
    return float(np.median(sig)) ** 2 * float(np.median(np.diff(inp.t_s)))


def fixed_channel(options: SmootherOptions, inp: Inputs3d) -> VerticalChannel:
    """The vertical channel the options fix without identification: ``vertical_gains`` when
    given, else the third-order loop of ``baro_time_constant_s`` (the a-priori model of
    ``vertical="identify"``); ``"free"``: free inertial; ``"baro"``: decoupled."""
    kind = options.vertical
    if kind == VerticalMode.FREE:
        return VerticalChannel()
    if kind == VerticalMode.BARO:
        return VerticalChannel(
            decoupled=True,
            decoupled_accel_noise_mps2_per_sqrt_hz=options.vertical_decoupled_accel_noise_mps2_per_sqrt_hz,
        )
    if options.vertical_gains is not None:
        k1, k2, k3 = (float(g) for g in options.vertical_gains)
        ch = VerticalChannel(k1, k2, k3, integrator=k3 != 0.0)
    else:
        ch = VerticalChannel.third_order(options.baro_time_constant_s)
    if kind == VerticalMode.GNSS_HEIGHT:
        ch = dataclasses.replace(ch, aid_psd_m2_s=aid_psd_m2_s(inp))
    return ch


def noise(options: SmootherOptions) -> np.ndarray:
    """The continuous process-noise density Q (16, 16) of the inertial error sources."""
    return noise_density(
        options.angle_random_walk_rad_per_sqrt_s,
        options.velocity_random_walk_mps_per_sqrt_s,
        options.gyro_bias_rw_radps_per_sqrt_s,
        options.accel_bias_rw_mps2_per_sqrt_s,
    )


def base_system_matrices(iv: Intervals, lo: int = 0, hi: int | None = None) -> np.ndarray:
    """The free-inertial F (c, 16, 16) over intervals ``lo:hi`` (the vertical loop not added)."""
    s = slice(lo, hi)
    return system_matrix(
        iv.lat_rad[s], iv.h_m[s], iv.vel_ned_mps[s], iv.C_nb[s], iv.fsp_ned_mps2[s]
    )


def transitions(
    iv: Intervals,
    options: SmootherOptions,
    vertical: VerticalChannel,
    out: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Φ and Q_d (c, 16, 16) over the intervals, with the vertical channel ``vertical``;
    ``out``: two (c, 16, 16) arrays (or views) to fill instead of new ones."""
    c = iv.dt_s.size
    if out is None:
        Phi = np.empty((c, N_STATES, N_STATES))
        Qd = np.empty((c, N_STATES, N_STATES))
    else:
        Phi, Qd = out
    Q = noise(options)
    Qv = vertical_noise_density(vertical)
    for c0 in range(0, c, CHUNK):
        c1 = min(c0 + CHUNK, c)
        on = iv.loop_on[c0:c1] if vertical.aid_psd_m2_s > 0.0 else None
        F = add_vertical(base_system_matrices(iv, c0, c1), vertical, on)
        Qc = Q + Qv if on is None else Q + Qv * (on**2)[:, None, None]
        discretise_into(F, Qc, iv.dt_s[c0:c1], Phi[c0:c1], Qd[c0:c1])
    return Phi, Qd


def discretise_into(
    F: np.ndarray, Q: np.ndarray, dt_s: np.ndarray, Phi: np.ndarray, Qd: np.ndarray
) -> None:
    """:func:`~estimate.ins3d_model.discretise` of ``F``, ``Q`` over ``dt_s`` into ``Phi``,
    ``Qd`` (c, 16, 16) arrays or views: filled in place by the compiled series when they are
    C-contiguous float64, else copied in."""
    direct = all(a.flags.c_contiguous and a.dtype == np.float64 for a in (Phi, Qd))
    got = discretise(F, Q, dt_s, out=(Phi, Qd) if direct else None)
    if got[0] is not Phi:
        Phi[...], Qd[...] = got
