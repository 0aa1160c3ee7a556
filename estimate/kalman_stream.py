"""A lean Kalman run whose transition matrices are made chunk by chunk and never held whole.

For a long flight the per-epoch Φ and Q_d are the largest arrays of the estimate (two
(n, k, k) stacks: 2 × 370 MB for 16 states over a 10-hour flight at 5 Hz), yet each is used
twice only, once forward and once backward. A streamed :class:`~estimate.kalman.KalmanSetup`
gives a function ``transitions(lo, hi)`` instead; this module runs the compiled kernels of
:mod:`estimate.kernels` over chunks of :data:`CHUNK` epochs, making each chunk's Φ and Q_d
once on the way forward and, unless it was kept, once more on the way back (the forward
state, the gate's refusal streaks and the backward recursion of the flight mean's cross terms
carried across the chunk boundaries). The kernels perform the same operations on the same
operands as on stored arrays, so a streamed run gives the stored lean run's numbers
(``tests/test_kalman_stream.py``). Per epoch it keeps only the states, the filtered →
smoothed covariance, and the small arrays the report and the fit tests read; of Φ and Q_d, the
last chunks of the forward pass up to ``keep_bytes`` (:data:`KEEP_BYTES`), which are the first
the backward pass needs: a flight of up to ~3.5 hours at 5 Hz (16 states) makes its
transitions once, a longer one makes the rest of them again.

The forward chunks are counted from the end of the flight, each made one epoch early, so that
a chunk's arrays are exactly those of one backward span (whose first epoch's Φ and Q_d the
smoother does not use). The backward pass is split where it can be: a span's smoother gains
need only its filtered covariances (``kernels.rts_gains``), so they are computed one span
ahead, in a second thread when one is allowed, of the recursion over the span below
(``rts_recursion``; the two give ``rts_lean``'s numbers).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from estimate import kernels
from estimate.errors import EstimationError
from estimate.fit import transition_summary
from estimate.kalman import REACQUIRE_AFTER, KalmanRun, KalmanSetup, _check_setup
from estimate.kalman_stats import summed_quadratic
from estimate.parallel import ahead

#: epochs per chunk: Φ and Q_d of a chunk are 2 × 8.4 MB for 16 states (two chunks are alive
#: when the next is made ahead in a second thread, estimate.parallel)
CHUNK = 4096
#: bytes of forward-pass Φ and Q_d kept for the backward pass (the last chunks; the others are
#: made again): every chunk of a 16-state run of up to ~3.5 h at 5 Hz (a 3-hour flight: 14
#: chunks of 2 × 8.4 MB). Each kept chunk saves making it again (~20 ms of CPU) for its bytes
#: at the memory peak
KEEP_BYTES = 256 << 20


def run_streamed(
    setup: KalmanSetup,
    filtered_block: slice | None,
    mean_rows: Callable[[int, int], np.ndarray] | None,
    chunk: int = CHUNK,
    keep_bytes: int | None = None,
) -> KalmanRun:
    """The lean run of a streamed ``setup`` (see :func:`estimate.kalman.filter_smooth`).

    ``mean_rows(lo, hi)``: A (hi − lo, q, k) of the flight-mean rows at epochs lo … hi − 1;
    their mean and its exact smoothed covariance land in ``KalmanRun.flight_mean``.
    ``keep_bytes``: Φ and Q_d of the forward pass kept for the backward one (0: made again;
    None: :data:`KEEP_BYTES`, or 0 if the setup says not to keep them).
    """
    n, k, m = _check_setup(setup)
    make = setup.transitions
    if make is None:
        raise EstimationError("run_streamed needs a setup with transitions")
    f64 = np.float64
    z, H = np.ascontiguousarray(setup.z, f64), np.ascontiguousarray(setup.H, f64)
    R = np.ascontiguousarray(setup.R, f64)
    x_pred, x_filt = np.empty((n, k)), np.empty((n, k))
    P = np.empty((n, k, k))  # filtered, then smoothed in place
    innov, innov_var = np.full((n, m), np.nan), np.full((n, m), np.nan)
    nis, dof = np.full(n, np.nan), np.zeros(n, dtype=np.int64)
    rejected = np.zeros((n, m), dtype=bool)
    streak = np.zeros(m, dtype=np.int64)
    no_pred = np.empty((1, k, k))
    qd_diag = np.zeros((max(n - 1, 0), k))
    unit = np.ones(k, dtype=bool)
    x, Pc = np.ascontiguousarray(setup.x0, f64), np.ascontiguousarray(setup.P0, f64)
    ends = range(n, 0, -chunk)  # counted from the end: each chunk is one backward span
    bounds = [(max(0, c1 - chunk), c1) for c1 in reversed(ends)]
    per_chunk = 2 * (chunk + 1) * k * k * 8
    if keep_bytes is None:
        keep_bytes = KEEP_BYTES if setup.keep_transitions else 0
    n_keep = min(len(bounds), keep_bytes // per_chunk if per_chunk else len(bounds))
    kept: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # backward span start -> Φ, Q_d

    def made(c0: int, c1: int) -> Callable[[], _Chunk]:
        return lambda: _forward_chunk(make, c0, c1, k)

    for j, ((c0, c1), (Phi_e, Qd_e, summary)) in enumerate(
        zip(bounds, ahead(made(c0, c1) for c0, c1 in bounds), strict=True)
    ):
        first = 1 if c0 == 0 else 0  # epoch 0's Φ, Q_d are not a transition
        if summary is not None:
            qd_diag[c0 + first - 1 : c1 - 1] = summary[0]
            unit &= summary[1]
        Phi, Qd = (Phi_e[1:], Qd_e[1:]) if c0 > 0 else (Phi_e, Qd_e)  # made one epoch early
        s = slice(c0, c1)
        status, epoch = kernels.forward(
            Phi, Qd, z[s], H[s], R[s], x, Pc, float(setup.gate_sigma), REACQUIRE_AFTER, c0 > 0,
            streak, x_pred[s], no_pred, x_filt[s], P[s], innov[s], innov_var[s], nis[s],
            dof[s], rejected[s],
        )  # fmt: skip
        if status:
            raise EstimationError(f"{kernels.FAILURES[status]} (compiled engine)", epoch=c0 + epoch)
        x, Pc = x_filt[c1 - 1].copy(), P[c1 - 1].copy()
        if j >= len(bounds) - n_keep and c1 > 1:  # (epoch 0 alone is no backward span)
            kept[max(c0 - 1, 0)] = (Phi_e, Qd_e)
    block = P[:, filtered_block, filtered_block].copy() if filtered_block is not None else None
    x_s = x_filt.copy()
    mean = _smooth_backward(make, mean_rows, x_s, P, x_pred, chunk, kept)
    return KalmanRun(
        state_names=tuple(setup.state_names),
        x_filt=x_filt,
        P_filt=None,
        x_pred=x_pred,
        P_pred=None,
        x_smooth=x_s,
        P_smooth=P,
        innov=innov,
        innov_var=innov_var,
        nis=nis,
        dof=dof,
        rejected=rejected,
        P_filt_block=block,
        flight_mean=mean,
        transition_summary=(qd_diag, unit),
    )


#: one forward chunk: Φ, Q_d and their transition summary (None for epoch 0 alone)
_Chunk = tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]
#: one backward span's gains: status, epoch, P_p, Cᵀ (rts_gains), its flight-mean rows, and the
#: flight-mean sums (Σ A x, Σ A P Aᵀ) of the span smoothed two spans before (None: none)
_Gains = tuple[int, int, np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]


def _forward_chunk(
    make: Callable[[int, int], tuple[np.ndarray, np.ndarray]], c0: int, c1: int, k: int
) -> _Chunk:
    """Φ, Q_d of epochs c0 − 1 … c1 − 1 (c0 … c1 − 1 for the first chunk) and the transition
    summary of the chunk's own epochs (epoch 0's Φ, Q_d are not a transition)."""
    Phi, Qd = _made(make, max(c0 - 1, 0), c1, k)
    summary = transition_summary(Phi[1:], Qd[1:]) if Phi.shape[0] > 1 else None
    return Phi, Qd, summary


def _made(
    make: Callable[[int, int], tuple[np.ndarray, np.ndarray]], lo: int, hi: int, k: int
) -> tuple[np.ndarray, np.ndarray]:
    Phi, Qd = make(lo, hi)
    if Phi.shape != (hi - lo, k, k) or Qd.shape != (hi - lo, k, k):
        raise EstimationError(
            f"streamed transitions({lo}, {hi}) gave Φ {Phi.shape}, Q_d {Qd.shape}; expected "
            f"{(hi - lo, k, k)}"
        )
    if not (np.all(np.isfinite(Phi)) and np.all(np.isfinite(Qd))):
        raise EstimationError("Kalman setup: Phi or Qd contains NaN or infinity", epoch=lo)
    f64 = np.float64
    return np.ascontiguousarray(Phi, f64), np.ascontiguousarray(Qd, f64)


def _smooth_backward(
    make: Callable[[int, int], tuple[np.ndarray, np.ndarray]],
    mean_rows: Callable[[int, int], np.ndarray] | None,
    x: np.ndarray,
    P: np.ndarray,
    x_pred: np.ndarray,
    chunk: int,
    kept: dict[int, tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray] | None:
    """The RTS pass in place over chunks [lo, hi] backwards (each chunk's first epoch the next
    one's last); returns the flight mean (y, cov) of ``mean_rows``, or None without them.
    ``kept``: Φ, Q_d of epochs lo … hi by span start lo, from the forward pass (each is
    dropped once used); the other spans' are made again."""
    n, k = x.shape
    rows = mean_rows if mean_rows is not None else (lambda lo, hi: np.zeros((hi - lo, 0, k)))
    A_last = np.ascontiguousarray(rows(n - 1, n), np.float64)
    q = A_last.shape[1]
    W, cross = np.zeros((k, q)), np.zeros((q, q))
    y_sum = A_last[0] @ x[n - 1]
    apa = A_last[0] @ P[n - 1] @ A_last[0].T
    spans = []
    hi = n - 1
    while hi > 0:
        spans.append((max(0, hi - chunk), hi))
        hi = spans[-1][0]

    def sums(lo: int, hi: int, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = A[:-1]  # epochs lo … hi − 1, smoothed
        return np.einsum("nqk,nk->q", a, x[lo:hi]), summed_quadratic(a, P[lo:hi])

    def gains(lo: int, hi: int, done: tuple[int, int, np.ndarray] | None) -> Callable[[], _Gains]:
        def job() -> _Gains:  # reads P[lo … hi − 1], still filtered while hi … is smoothed
            Phi, Qd = kept.pop(lo) if lo in kept else _made(make, lo, hi + 1, k)
            Pp, B = np.empty_like(Phi), np.empty_like(Phi)
            status, epoch = kernels.rts_gains(P[lo : hi + 1], Phi, Qd, Pp, B)
            part = sums(*done) if done is not None else None  # a span smoothed two spans back
            return status, epoch, Pp, B, np.ascontiguousarray(rows(lo, hi + 1), np.float64), part

        return job

    # span j's flight-mean sums are made in span j + 2's gains job, in the second thread (the
    # recursion, in this one, bounds the backward pass): the job is made once span j is
    # smoothed (ahead() makes job j + 2 when result j + 1 is asked for), and its sums are added
    # in span order, so the flight mean is the same to the bit
    smoothed: dict[int, tuple[int, int, np.ndarray]] = {}

    def jobs() -> Iterator[Callable[[], _Gains]]:
        for j, (lo, hi) in enumerate(spans):
            yield gains(lo, hi, smoothed.pop(j - 2, None))

    for j, ((lo, hi), (g_status, g_epoch, Pp, B, A, part)) in enumerate(
        zip(spans, ahead(jobs()), strict=True)
    ):
        s = slice(lo, hi + 1)
        status, epoch = kernels.rts_recursion(x[s], P[s], x_pred[s], Pp, B, A, W, cross, g_epoch)
        if not status:
            status, epoch = g_status, g_epoch
        if status:
            raise EstimationError(f"{kernels.FAILURES[status]} (compiled engine)", epoch=lo + epoch)
        if part is not None:
            y_sum += part[0]
            apa += part[1]
        smoothed[j] = (lo, hi, A)
    for lo, hi, A in (smoothed[j] for j in sorted(smoothed)):  # the last spans' sums
        y, quad = sums(lo, hi, A)
        y_sum += y
        apa += quad
    if mean_rows is None:
        return None
    cov = (apa + cross + cross.T) / (n * n)
    return y_sum / n, 0.5 * (cov + cov.T)


__all__ = ["CHUNK", "KEEP_BYTES", "run_streamed"]
