"""Velocity-error signatures of the INS errors that mimic a clock offset in turns (heading
error, accelerometer bias), fitted beside the offset by the fine clock match
(:func:`align.match.fine_fit`, its ``nuisance``) so that the offset keeps only what a timing
error alone explains.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: the INS error signatures are formed on samples at least this far apart (s)
SIGNATURE_STEP_S = 0.1


def ins_error_signatures(
    t_ins: np.ndarray,
    v_ins: np.ndarray,
    attitude: Callable[[np.ndarray], np.ndarray] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity-error shapes of the INS errors that mimic a clock offset in turns, (n, 3, q).

    A heading error ψ makes the INS velocity error ψ·(ẑ × v) and an accelerometer bias b
    (body) the error ∫ C_nb b dt; in a steady turn both are proportional to the
    acceleration, exactly like a timing error v(t − τ) − v(t) ≈ −a τ (a 35 µg bias in a
    rate-one-half turn at 230 m/s equals 2 ms). Fitting them alongside the offset leaves the
    offset to what only a timing error explains (turn entries and exits, speed changes).
    Columns: ẑ × v, then ∫ C_nb e_j dt for j = x, y, z when the attitude is known. They are
    smooth, so they are formed on INS samples at least :data:`SIGNATURE_STEP_S` apart;
    returns (their times (p,), values (p, 3, q)). ``attitude(i)``: C_nb (p, 3, 3) at the
    samples ``i`` (p,) of ``t_ins`` (NaN where unknown), or None: made only where used.
    """
    step = float(np.median(np.diff(t_ins))) if t_ins.shape[0] > 1 else 1.0
    every = max(1, int(SIGNATURE_STEP_S / step)) if step > 0 else 1
    C_nb = attitude(np.arange(0, t_ins.shape[0], every)) if attitude is not None else None
    t_ins, v_ins = t_ins[::every], v_ins[::every]
    z_cross_v = np.stack([-v_ins[:, 1], v_ins[:, 0], np.zeros(v_ins.shape[0])], axis=1)
    cols = [z_cross_v]
    if C_nb is not None and np.isfinite(C_nb).all():
        dt = np.diff(t_ins)[:, None, None]
        mid = 0.5 * (C_nb[1:] + C_nb[:-1]) * dt
        integ = np.concatenate((np.zeros((1, 3, 3)), np.cumsum(mid, axis=0)))
        cols += [integ[:, :, j] for j in range(3)]
    out: np.ndarray = np.stack(cols, axis=2)
    return t_ins, out


def integrate_signatures(t: np.ndarray, sig: np.ndarray) -> np.ndarray:
    """Time integrals (trapezoid, from 0) of velocity signatures (p, k, q): position ones."""
    dt = np.diff(t)[:, None, None]
    steps = 0.5 * (sig[1:] + sig[:-1]) * dt
    out: np.ndarray = np.concatenate((np.zeros((1, *sig.shape[1:])), np.cumsum(steps, axis=0)))
    return out
