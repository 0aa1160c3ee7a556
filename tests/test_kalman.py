"""The Kalman engine against filterpy, and its gate, missing-data, NIS and failure behaviour.

The systems here are random linear-Gaussian models synthesised in the test (seeded), so the
reference answers are filterpy's ``KalmanFilter`` and ``rts_smoother`` on the same numbers, and
the chi-square laws that a correct filter's innovations and errors obey.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2

from estimate.errors import EstimationError
from estimate.kalman import REACQUIRE_AFTER, KalmanSetup, filter_smooth
from estimate.kalman_stats import smoothed_mean


def _system(
    rng: np.random.Generator, n: int = 200, k: int = 4, m: int = 2, dt: float = 0.1
) -> tuple[KalmanSetup, np.ndarray]:
    """A constant-velocity-like model with small random couplings; returns (setup, truth (n,k))."""
    A = np.zeros((k, k))
    for j in range(0, k - 1, 2):
        A[j, j + 1] = 1.0
    A += 0.05 * rng.standard_normal((k, k))
    Phi1 = np.eye(k) + A * dt + 0.5 * (A @ A) * dt**2
    Q1 = np.diag(rng.uniform(0.01, 0.1, k)) * dt
    H1 = rng.standard_normal((m, k))
    r = rng.uniform(0.05, 0.5, m)
    P0 = np.diag(rng.uniform(0.5, 2.0, k))
    x0 = np.zeros(k)
    Phi = np.broadcast_to(Phi1, (n, k, k)).copy()
    Qd = np.broadcast_to(Q1, (n, k, k)).copy()
    H = np.broadcast_to(H1, (n, m, k)).copy()
    R = np.broadcast_to(r, (n, m)).copy()
    truth = np.empty((n, k))
    x = rng.multivariate_normal(x0, P0)
    z = np.empty((n, m))
    for i in range(n):
        if i > 0:
            x = Phi1 @ x + rng.multivariate_normal(np.zeros(k), Q1)
        truth[i] = x
        z[i] = H1 @ x + rng.standard_normal(m) * np.sqrt(r)
    names = tuple(f"s{j}" for j in range(k))
    return KalmanSetup(names, x0, P0, Phi, Qd, z, H, R, gate_sigma=math.inf), truth


def _filterpy_reference(s: KalmanSetup) -> tuple[np.ndarray, ...]:
    """filterpy's filter (per-epoch reduced H/R for missing components) and its RTS smoother."""
    n, k = s.Phi.shape[0], s.Phi.shape[1]
    kf = KalmanFilter(dim_x=k, dim_z=s.z.shape[1])
    kf.x = s.x0.copy()
    kf.P = s.P0.copy()
    xs, Ps = np.empty((n, k)), np.empty((n, k, k))
    for i in range(n):
        if i > 0:
            kf.predict(F=s.Phi[i], Q=s.Qd[i])
        ok = np.isfinite(s.z[i])
        if ok.any():
            kf.dim_z = int(ok.sum())
            kf.update(s.z[i, ok], R=np.diag(s.R[i, ok]), H=s.H[i, ok])
        xs[i], Ps[i] = kf.x, kf.P
    xsm, Psm, _, _ = kf.rts_smoother(xs, Ps, Fs=s.Phi, Qs=s.Qd)
    return xs, Ps, xsm, Psm


def test_matches_filterpy_filter_and_smoother() -> None:
    setup, _ = _system(np.random.default_rng(1))
    run = filter_smooth(setup)
    xs, Ps, xsm, Psm = _filterpy_reference(setup)
    np.testing.assert_allclose(run.x_filt, xs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.P_filt, Ps, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.x_smooth, xsm, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.P_smooth, Psm, rtol=0, atol=1e-9)
    assert run.state_names == setup.state_names
    assert np.all(run.dof == 2)
    assert run.n_rejected == 0


def test_missing_components_are_skipped_like_filterpy() -> None:
    rng = np.random.default_rng(2)
    setup, _ = _system(rng, m=3)
    z = setup.z.copy()
    z[rng.random(z.shape) < 0.3] = np.nan
    z[50:60] = np.nan  # a gap: predicted through
    setup = KalmanSetup(**{**setup.__dict__, "z": z})
    run = filter_smooth(setup)
    xs, Ps, xsm, Psm = _filterpy_reference(setup)
    np.testing.assert_allclose(run.x_filt, xs, atol=1e-9)
    np.testing.assert_allclose(run.P_filt, Ps, atol=1e-9)
    np.testing.assert_allclose(run.P_smooth, Psm, atol=1e-9)
    np.testing.assert_allclose(run.x_smooth, xsm, atol=1e-9)
    assert np.array_equal(run.dof, np.isfinite(z).sum(axis=1))
    assert np.array_equal(np.isnan(run.innov), ~np.isfinite(z))
    assert np.all(np.isnan(run.nis[50:60]))
    # in the gap the filter only predicts
    np.testing.assert_allclose(run.x_filt[55], run.x_pred[55])


def test_gate_rejects_outliers_and_counts_them() -> None:
    rng = np.random.default_rng(3)
    clean, _ = _system(rng, n=400)
    z = clean.z.copy()
    bad = [(40, 0), (120, 1), (300, 0), (300, 1)]
    for i, j in bad:
        z[i, j] += 1e3
    gated = filter_smooth(KalmanSetup(**{**clean.__dict__, "z": z, "gate_sigma": 5.0}))
    ref = filter_smooth(KalmanSetup(**{**clean.__dict__, "gate_sigma": 5.0}))
    assert ref.n_rejected == 0  # no 5σ event among 800 Gaussian innovations with this seed
    assert gated.n_rejected == len(bad)
    assert {tuple(ij) for ij in np.argwhere(gated.rejected)} == set(bad)
    assert gated.dof[40] == 1 and gated.dof[300] == 0
    # rejected components keep their innovation for diagnostics
    assert gated.innov[40, 0] > 900.0
    # outliers did not move the estimate: identical to the run with the component missing
    z_missing = clean.z.copy()
    for i, j in bad:
        z_missing[i, j] = np.nan
    miss = filter_smooth(KalmanSetup(**{**clean.__dict__, "z": z_missing}))
    np.testing.assert_allclose(gated.x_smooth, miss.x_smooth, atol=1e-12)


def test_nis_and_nees_follow_chi_square() -> None:
    """A correctly specified model: mean NIS and mean smoothed NEES in their 99 % bands."""
    nis_sum, nis_dof, nees_sum, nees_n = 0.0, 0, 0.0, 0
    for seed in range(10):
        setup, truth = _system(np.random.default_rng(100 + seed), n=300)
        run = filter_smooth(setup)
        nis_sum += float(np.nansum(run.nis))
        nis_dof += int(run.dof.sum())
        e = run.x_smooth - truth
        nees = np.einsum("ni,nij,nj->n", e, np.linalg.inv(run.P_smooth), e)
        nees_sum += float(nees[::30].sum())  # thinned: smoothed errors are correlated in time
        nees_n += nees[::30].size
    lo, hi = chi2.ppf([0.005, 0.995], nis_dof)
    assert lo <= nis_sum <= hi, (nis_sum / nis_dof, lo / nis_dof, hi / nis_dof)
    k = setup.x0.size
    mean_nees = nees_sum / nees_n
    lo, hi = chi2.ppf([0.005, 0.995], k * nees_n) / nees_n
    assert lo <= mean_nees <= hi, (mean_nees, lo, hi)


def test_covariances_are_symmetric_and_smoother_not_worse() -> None:
    setup, _ = _system(np.random.default_rng(4))
    run = filter_smooth(setup)
    for P in (run.P_filt, run.P_pred, run.P_smooth):
        assert np.array_equal(P, np.swapaxes(P, 1, 2))
        assert np.all(np.linalg.eigvalsh(P) > 0.0)
    d_f = np.diagonal(run.P_filt, axis1=1, axis2=2)
    d_s = np.diagonal(run.P_smooth, axis1=1, axis2=2)
    assert np.all(d_s <= d_f * (1 + 1e-12))
    np.testing.assert_allclose(run.x_smooth[-1], run.x_filt[-1])


def test_loss_of_definiteness_names_the_epoch() -> None:
    setup, _ = _system(np.random.default_rng(5), n=50)
    Qd = setup.Qd.copy()
    Qd[17] = -100.0 * np.eye(setup.x0.size)
    with pytest.raises(EstimationError, match="epoch 17") as err:
        filter_smooth(KalmanSetup(**{**setup.__dict__, "Qd": Qd}))
    assert err.value.epoch == 17


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("H", np.zeros((3, 2, 4)), "H has shape"),
        ("x0", np.zeros(3), "x0"),
        ("P0", np.full((4, 4), np.nan), "P0 contains NaN"),
        ("gate_sigma", 0.0, "gate_sigma"),
    ],
)
def test_bad_setup_is_an_estimation_error(field: str, value: object, message: str) -> None:
    setup, _ = _system(np.random.default_rng(6), n=20)
    with pytest.raises(EstimationError, match=message):
        filter_smooth(KalmanSetup(**{**setup.__dict__, field: value}))


def test_nonpositive_measurement_variance_is_reported() -> None:
    setup, _ = _system(np.random.default_rng(7), n=20)
    R = setup.R.copy()
    R[9, 1] = 0.0
    with pytest.raises(EstimationError, match=r"R\[9, 1\]"):
        filter_smooth(KalmanSetup(**{**setup.__dict__, "R": R}))


def _batch_posterior(s: KalmanSetup) -> tuple[np.ndarray, np.ndarray]:
    """Joint posterior of all epochs' states by batch least squares (mean (n·k,), cov)."""
    n, k = s.Phi.shape[0], s.Phi.shape[1]
    Lam = np.zeros((n * k, n * k))
    eta = np.zeros(n * k)
    P0i = np.linalg.inv(s.P0)
    Lam[:k, :k] += P0i
    eta[:k] += P0i @ s.x0
    for i in range(1, n):
        Qi = np.linalg.inv(s.Qd[i])
        D = np.zeros((k, n * k))  # x_i − Φ x_{i−1}
        D[:, i * k : (i + 1) * k] = np.eye(k)
        D[:, (i - 1) * k : i * k] = -s.Phi[i]
        Lam += D.T @ Qi @ D
    for i in range(n):
        ok = np.isfinite(s.z[i])
        Hi = np.zeros((int(ok.sum()), n * k))
        Hi[:, i * k : (i + 1) * k] = s.H[i, ok]
        Ri = np.diag(1.0 / s.R[i, ok])
        Lam += Hi.T @ Ri @ Hi
        eta += Hi.T @ Ri @ s.z[i, ok]
    cov = np.linalg.inv(Lam)
    return cov @ eta, cov


def test_smoother_and_flight_means_match_batch_least_squares() -> None:
    rng = np.random.default_rng(8)
    setup, _ = _system(rng, n=40, k=3, m=1)
    z = setup.z.copy()
    z[10:15] = np.nan
    setup = KalmanSetup(**{**setup.__dict__, "z": z})
    run = filter_smooth(setup)
    mean, cov = _batch_posterior(setup)
    n, k = run.x_smooth.shape
    np.testing.assert_allclose(run.x_smooth.ravel(), mean, atol=1e-8)
    for i in range(n):
        np.testing.assert_allclose(
            run.P_smooth[i], cov[i * k : (i + 1) * k, i * k : (i + 1) * k], atol=1e-9
        )
    A = rng.standard_normal((n, 2, k))  # a time-varying linear functional, like C_nb · b
    y, c = smoothed_mean(run, setup.Phi, A)
    big = np.zeros((2, n * k))
    for i in range(n):
        big[:, i * k : (i + 1) * k] = A[i] / n
    np.testing.assert_allclose(y, big @ mean, atol=1e-9)
    np.testing.assert_allclose(c, big @ cov @ big.T, rtol=1e-7, atol=1e-12)
    # the cross-epoch terms matter: ignoring them gives a different answer
    naive = np.einsum("nqk,nkl,nrl->qr", A, run.P_smooth, A) / n**2
    assert not np.allclose(naive, c, rtol=0.05)


def test_a_persistent_step_is_reacquired_after_the_gate_refused_it() -> None:
    rng = np.random.default_rng(9)
    clean, _ = _system(rng, n=400)
    z = clean.z.copy()
    z[200:, 0] += 10.0  # the data jump by 15σ and stay there: not outliers
    run = filter_smooth(KalmanSetup(**{**clean.__dict__, "z": z, "gate_sigma": 5.0}))
    assert np.array_equal(np.flatnonzero(run.rejected[:, 0]), np.arange(200, 200 + REACQUIRE_AFTER))
    assert not run.rejected[:, 1].any()
    nu = run.innov[-50:] / np.sqrt(run.innov_var[-50:])
    assert np.all(np.abs(nu) < 5.0)  # the filter follows the data again
    assert not run.rejected[-50:].any()
