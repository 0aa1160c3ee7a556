"""The streamed lean run (``estimate.kalman_stream``: Φ and Q_d made chunk by chunk, never held
whole) gives the stored lean run's numbers, whatever the chunk size: the gate's refusal streaks,
the forward state and the backward recursion of the flight mean cross the chunk boundaries."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from estimate import SmootherOptions
from estimate.errors import EstimationError
from estimate.fit import random_walk_states
from estimate.ins3d import _run, build_setup, prepare_inputs, streamed_setup
from estimate.ins3d_dynamics import fixed_channel
from estimate.ins3d_report import mean_rows
from estimate.ins3d_synth import linear_pair
from estimate.kalman import KalmanSetup, filter_smooth
from estimate.kalman_stats import smoothed_mean
from estimate.kalman_stream import KEEP_BYTES, run_streamed
from tests.test_kalman_jit import damaged_system


def _streamed(setup: KalmanSetup) -> KalmanSetup:
    Phi, Qd = setup.Phi, setup.Qd

    def make(lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        return Phi[lo:hi].copy(), Qd[lo:hi].copy()

    empty = np.zeros((0, *Phi.shape[1:]))
    return dataclasses.replace(setup, Phi=empty, Qd=empty, transitions=make)


@pytest.mark.parametrize("keep_chunks", [0, 3, None, "not kept by the setup"])
@pytest.mark.parametrize("chunk", [1, 7, 64, 10_000])
def test_streamed_run_equals_the_stored_lean_run(chunk: int, keep_chunks: int | str | None) -> None:
    """Whatever the chunk size, and whether the backward pass makes its Φ and Q_d again (0
    chunks kept, or a setup that says not to keep them), uses the forward pass's (all kept:
    None, the default) or some of each (3 kept)."""
    setup = damaged_system(np.random.default_rng(5), n=300, k=8, m=4)
    A = np.random.default_rng(6).standard_normal((300, 3, 8))
    lean = filter_smooth(setup, keep_filtered=False, mean_rows=A)
    assert lean.n_rejected > 0  # the gate worked (and its streaks cross chunk boundaries)

    def rows(lo: int, hi: int) -> np.ndarray:
        return A[lo:hi]

    made: list[tuple[int, int]] = []
    streamed = _streamed(setup)
    make = streamed.transitions
    assert make is not None

    def counted(lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        made.append((lo, hi))
        return make(lo, hi)

    per_chunk = 2 * (chunk + 1) * 8 * 8 * 8  # bytes of one chunk's Φ and Q_d (k = 8)
    by_setup = isinstance(keep_chunks, str)
    keep = 0 if by_setup else KEEP_BYTES if keep_chunks is None else int(keep_chunks) * per_chunk
    run = run_streamed(
        dataclasses.replace(streamed, transitions=counted, keep_transitions=not by_setup),
        slice(0, 2), rows, chunk=chunk, keep_bytes=None if by_setup else keep,
    )  # fmt: skip
    n_chunks = -(-300 // chunk)  # counted from the end: the first may be epoch 0 alone
    spans = n_chunks - (300 - chunk * (n_chunks - 1) == 1)  # backward spans
    again = spans - min(spans, keep // per_chunk)  # spans whose Φ and Q_d are made again
    assert len(made) == n_chunks + again
    for name in ("x_filt", "x_pred", "x_smooth", "P_smooth", "innov", "nis", "rejected"):
        np.testing.assert_array_equal(getattr(run, name), getattr(lean, name), err_msg=name)
    assert run.P_filt_block is not None
    assert run.flight_mean is not None
    y, cov = run.flight_mean
    y_ref, cov_ref = smoothed_mean(lean, setup.Phi, A)
    np.testing.assert_allclose(y, y_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(cov, cov_ref, rtol=1e-10, atol=1e-14 * np.abs(cov_ref).max())


def test_a_streamed_setup_is_refused_where_it_cannot_run() -> None:
    setup = _streamed(damaged_system(np.random.default_rng(1), n=20, k=3, m=2))
    for kwargs in ({"engine": "numpy", "keep_filtered": False}, {"keep_filtered": True}):
        with pytest.raises(EstimationError, match="streamed Kalman setup"):
            filter_smooth(setup, **kwargs)  # type: ignore[arg-type]

    def bad(lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros((hi - lo + 1, 3, 3)), np.zeros((hi - lo, 3, 3))

    with pytest.raises(EstimationError, match=r"transitions\(0, "):
        filter_smooth(dataclasses.replace(setup, transitions=bad), keep_filtered=False)


def test_the_3d_model_streamed_equals_it_stored() -> None:
    """The 16-state model of a simulated racetrack (clock states on): the streamed transitions
    are build_setup's, epoch for epoch; the streamed estimate's run, flight means and
    random-walk summary equal the stored lean run's."""
    pair = linear_pair("racetrack", duration_s=1200.0, rate_hz=2.0, seed=3, leg_s=300.0).pair
    opts = SmootherOptions(vertical="loop")
    inp = prepare_inputs(pair, opts, with_clock=True)
    ch = fixed_channel(opts, inp)
    stored, streamed = build_setup(inp, opts, ch), streamed_setup(inp, opts, ch)
    assert streamed.transitions is not None and streamed.Phi.shape[0] == 0
    n = inp.t_s.size
    Phi, Qd = streamed.transitions(0, n)
    np.testing.assert_array_equal(Phi, stored.Phi)
    np.testing.assert_array_equal(Qd, stored.Qd)
    part = streamed.transitions(100, 357)
    np.testing.assert_array_equal(part[0], stored.Phi[100:357])

    A = mean_rows(inp)
    lean = filter_smooth(stored, keep_filtered=False, mean_rows=A)
    _, setup, run, _ = _run(pair, opts, True, keep_filtered=False)
    assert setup.transitions is not None and run.flight_mean is not None
    np.testing.assert_array_equal(run.x_smooth, lean.x_smooth)
    np.testing.assert_array_equal(run.P_smooth, lean.P_smooth)
    y_ref, cov_ref = smoothed_mean(lean, stored.Phi, A)
    np.testing.assert_allclose(run.flight_mean[0], y_ref, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(run.flight_mean[1], cov_ref, rtol=1e-10, atol=1e-30)
    walks, walks_ref = random_walk_states(setup, run), random_walk_states(stored)
    assert walks.keys() == walks_ref.keys() and walks
    for j, cum in walks.items():
        np.testing.assert_array_equal(cum, walks_ref[j])


@pytest.mark.parametrize("backend", ["c", "numba"])
@pytest.mark.parametrize("damage", ["gain", "gain below a smoothed one"])
def test_the_split_smoother_fails_where_the_lean_one_does(damage: str, backend: str) -> None:
    """``rts_gains`` ahead of ``rts_recursion`` (the streamed backward pass) report the failure
    ``rts_lean`` reports, at the same epoch: a gain that fails (a filtered covariance that lost
    definiteness), alone or below (earlier than) a smoothed covariance that is not definite,
    which rts_lean meets first. Both kernel sets (``estimate.kernels``)."""
    from estimate import kalman_jit, kernels

    if backend == "c" and not kernels.available():
        pytest.skip("estimate._kernels is not built here")
    m = kernels._c_module() if backend == "c" else kalman_jit
    rts_gains, rts_lean, rts_recursion = m.rts_gains, m.rts_lean, m.rts_recursion

    setup = damaged_system(np.random.default_rng(2), n=120, k=4, m=2)
    run = filter_smooth(setup, keep_filtered=True)
    assert run.P_filt is not None
    P, Qd = run.P_filt.copy(), setup.Qd.copy()
    P[50] = -np.eye(4)  # the gain of epoch 50 fails: P_p is not definite
    if damage != "gain":  # no noise into 91 and a ~0 covariance there: P_s[90] ≈ 0 fails
        Qd[91], P[91] = 0.0, 1e-30 * np.eye(4)
    n, k, q = 120, 4, 1
    A = np.ones((n, q, k))
    lean = (run.x_filt.copy(), P.copy())
    W, cross = np.zeros((k, q)), np.zeros((q, q))
    want = rts_lean(*lean, run.x_pred, setup.Phi, Qd, np.empty((1, k, k)), A, W, cross)
    Pp, B = np.empty_like(P), np.empty_like(P)
    g_status, g_epoch = rts_gains(P, setup.Phi, Qd, Pp, B)
    W2, cross2 = np.zeros((k, q)), np.zeros((q, q))
    x2 = run.x_filt.copy()
    got = rts_recursion(x2, P, run.x_pred, Pp, B, A, W2, cross2, g_epoch)
    if got == (0, 0):
        got = (g_status, g_epoch)
    assert want == ((5, 51) if damage == "gain" else (6, 90))
    assert got == want


def test_the_summed_quadratic_is_numpys_einsum_to_rounding() -> None:
    """Σ_n a_n P_n a_nᵀ as batched products equals the einsum it replaces (and a plain loop)."""
    from estimate.kalman_stats import summed_quadratic

    rng = np.random.default_rng(7)
    for n, q, k in ((1, 1, 1), (5, 3, 4), (300, 12, 18)):
        a = rng.standard_normal((n + 1, q, k))[:-1]  # a view, as the callers pass
        P = rng.standard_normal((n, k, k))
        got = summed_quadratic(a, P)
        want = np.einsum("nqk,nrk->qr", a @ P, a)
        loop = sum(a[i] @ P[i] @ a[i].T for i in range(n))
        assert got.shape == (q, q)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        np.testing.assert_allclose(got, loop, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_the_transition_summary_is_the_direct_formula_to_the_bit() -> None:
    """``fit.transition_summary``'s unit rows from two reductions over the epochs equal
    max_c |Φ_c − I| <= tolerance computed directly, on rows that are exactly, nearly (within
    and beyond the tolerance) and not unit rows, with a NaN, and for 0 and 1 epochs."""
    from estimate.fit import _UNIT_ROW_TOL, transition_summary

    rng = np.random.default_rng(3)
    for c in (0, 1, 7, 300):
        k = 6
        Phi = np.broadcast_to(np.eye(k), (c, k, k)).copy()
        Phi[:, 0] += rng.standard_normal((c, k)) * 0.1  # not a unit row
        Phi[:, 1, 4] += 0.5 * _UNIT_ROW_TOL  # within the tolerance
        if c:
            Phi[c // 2, 2, 2] += 2.0 * _UNIT_ROW_TOL  # beyond it, at one epoch only
            Phi[-1, 3, 0] = -3.0 * _UNIT_ROW_TOL
        if c > 1:
            Phi[1, 5, 5] = np.nan
        Qd = rng.random((c, k, k))
        qd, unit = transition_summary(Phi, Qd)
        want = (np.abs(Phi - np.eye(k)).max(axis=(0, 2)) if c else np.zeros(k)) <= _UNIT_ROW_TOL
        np.testing.assert_array_equal(unit, want)
        np.testing.assert_array_equal(qd, np.einsum("ckk->ck", Qd))
        if c:
            assert unit.tolist() == [False, True, False, False, True, c <= 1]


def test_the_streamed_flight_mean_does_not_depend_on_the_threads(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The backward pass's flight-mean sums are made in the second thread two spans late and
    added in span order: the same bits as one thread making everything in turn."""
    import estimate.parallel

    setup = damaged_system(np.random.default_rng(8), n=300, k=8, m=4)
    A = np.random.default_rng(9).standard_normal((300, 3, 8))

    def mean(cores: int) -> tuple[np.ndarray, np.ndarray]:
        monkeypatch.setattr(estimate.parallel, "allowed", lambda: cores)
        run = run_streamed(_streamed(setup), None, lambda lo, hi: A[lo:hi], chunk=16)
        assert run.flight_mean is not None
        return run.flight_mean

    (y1, c1), (y2, c2) = mean(1), mean(2)
    np.testing.assert_array_equal(y1, y2)
    np.testing.assert_array_equal(c1, c2)
