"""The compiled Kalman engine (``estimate.kalman_jit``) against the NumPy reference engine.

Both run the same algebra; on random linear-Gaussian models with missing components, outliers
for the gate, a persistent step that must be re-acquired, and a lost definiteness, they must
give the same numbers to rounding, the same gate decisions and the same failure epoch. (Both
engines are checked against filterpy in ``tests/test_kalman.py``.)
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from estimate.errors import EstimationError
from estimate.kalman import ENGINES, KalmanSetup, filter_smooth


def damaged_system(rng: np.random.Generator, n: int, k: int, m: int) -> KalmanSetup:
    """A random stable linear model, k states, m components, with ~10 % of the components
    missing, a few 20σ outliers and a 30-epoch step on component 0 (re-acquired by the gate)."""
    dt = 0.1
    M = rng.standard_normal((k, k))
    A = 0.5 * (M - M.T) - 0.05 * np.eye(k)  # rotation with damping: bounded states
    Phi1 = np.eye(k) + A * dt + 0.5 * (A @ A) * dt**2
    Q1 = np.diag(rng.uniform(0.01, 0.1, k)) * dt
    H = rng.standard_normal((n, m, k))
    R = rng.uniform(0.05, 0.5, (n, m))
    P0 = np.diag(rng.uniform(0.5, 2.0, k))
    x = rng.multivariate_normal(np.zeros(k), P0)
    z = np.empty((n, m))
    for i in range(n):
        if i > 0:
            x = Phi1 @ x + rng.multivariate_normal(np.zeros(k), Q1)
        z[i] = H[i] @ x + rng.standard_normal(m) * np.sqrt(R[i])
    z[rng.random((n, m)) < 0.1] = np.nan
    z[n // 2 : n // 2 + 3] = np.nan  # whole epochs without data
    hits = rng.integers(0, n, 8), rng.integers(0, m, 8)
    z[hits] += 20.0 * np.sqrt(R[hits])
    z[n // 4 : n // 4 + 30, 0] += 25.0 * np.sqrt(R[n // 4 : n // 4 + 30, 0])
    Phi = np.broadcast_to(Phi1, (n, k, k)).copy()
    Qd = np.broadcast_to(Q1, (n, k, k)).copy()
    names = tuple(f"s{j}" for j in range(k))
    return KalmanSetup(names, np.zeros(k), P0, Phi, Qd, z, H, R, gate_sigma=5.0)


FIELDS = ("x_filt", "P_filt", "x_pred", "P_pred", "x_smooth", "P_smooth", "innov", "innov_var")


def _same(setup: KalmanSetup) -> None:
    a = filter_smooth(setup, engine="compiled")
    b = filter_smooth(setup, engine="numpy")
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        scale = np.nanmax(np.abs(y)) or 1.0
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-10 * scale, err_msg=name, equal_nan=True)
    np.testing.assert_allclose(a.nis, b.nis, rtol=1e-9, equal_nan=True)
    np.testing.assert_array_equal(a.dof, b.dof)
    np.testing.assert_array_equal(a.rejected, b.rejected)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("k, m", [(4, 2), (16, 6), (18, 6)])
def test_compiled_engine_equals_the_numpy_engine(seed: int, k: int, m: int) -> None:
    setup = damaged_system(np.random.default_rng(seed), n=400, k=k, m=m)
    assert np.isnan(setup.z).any()
    rejected = filter_smooth(setup, engine="numpy").rejected
    assert rejected.any()  # the gate is exercised
    _same(setup)


def test_the_same_failure_epoch_and_unknown_engine() -> None:
    setup = damaged_system(np.random.default_rng(3), n=120, k=4, m=2)
    Qd = setup.Qd.copy()
    Qd[70] = -50.0 * np.eye(4)  # the predicted covariance of epoch 70 is not definite
    bad = dataclasses.replace(setup, Qd=Qd)
    epochs = []
    for engine in ENGINES:
        with pytest.raises(EstimationError, match=r"not positive|definiteness") as err:
            filter_smooth(bad, engine=engine)
        epochs.append(err.value.epoch)
    assert epochs[0] == epochs[1] is not None
    with pytest.raises(EstimationError, match="unknown Kalman engine 'cuda'"):
        filter_smooth(setup, engine="cuda")


SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


@pytest.mark.parametrize(
    "ins, gnss",
    [("an148_20min/flight.bin", None), ("racetrack_split/flight_ins.bin",
                                         "racetrack_split/flight_gnss.mcap")],
)  # fmt: skip
def test_estimates_of_the_sample_flights_do_not_depend_on_the_engine(
    ins: str, gnss: str | None
) -> None:
    """Regression: every estimate of both models (the 3-D one with its vertical identification,
    and the channel model) from the compiled engine equals the NumPy engine's to 1e-6 σ."""
    from align import AlignOptions, align
    from estimate import SmootherOptions, run
    from ingest.registry import load_flight

    pair = align(load_flight(SAMPLES / ins, SAMPLES / gnss if gnss else None), AlignOptions())
    got = {engine: run(pair, "both", SmootherOptions(kalman_engine=engine)) for engine in ENGINES}
    for model, a in got["compiled"].by_model.items():
        b = got["numpy"].by_model[model]
        for table in ("sources", "derived"):
            ta, tb = getattr(a, table), getattr(b, table)
            assert ta.keys() == tb.keys()
            for name, sa in ta.items():
                sb = tb[name]
                assert abs(sa.value - sb.value) <= 1e-6 * sb.sigma, (model, name)
                assert sa.sigma == pytest.approx(sb.sigma, rel=1e-6), (model, name)


@pytest.mark.parametrize("seed", range(3))
def test_a_lean_run_gives_the_same_smoother_and_flight_means(seed: int) -> None:
    """keep_filtered=False (the predicted covariances recomputed in the backward pass, the
    filtered ones smoothed in place, the gains kept): the same smoothed states and covariances
    as the full run bit for bit, and the same flight means with their covariance as the NumPy
    engine's gains recomputed from P_pred/P_filt."""
    from estimate.kalman_stats import smoothed_mean

    setup = damaged_system(np.random.default_rng(seed), n=300, k=16, m=6)
    full = filter_smooth(setup)
    lean = filter_smooth(setup, keep_filtered=False)
    assert lean.P_filt is None and lean.P_pred is None and lean.gain is not None
    np.testing.assert_array_equal(lean.x_smooth, full.x_smooth)
    np.testing.assert_array_equal(lean.P_smooth, full.P_smooth)
    np.testing.assert_array_equal(lean.x_filt, full.x_filt)
    ref = filter_smooth(setup, engine="numpy")
    rng = np.random.default_rng(seed + 10)
    for A in (rng.standard_normal((3, 16)), rng.standard_normal((300, 3, 16))):
        y_a, c_a = smoothed_mean(lean, setup.Phi, A)
        y_b, c_b = smoothed_mean(ref, setup.Phi, A)
        np.testing.assert_allclose(y_a, y_b, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(c_a, c_b, rtol=1e-8, atol=1e-14 * np.abs(c_b).max())
        # the rows given up front: the smoother sums the cross terms and keeps no gains
        summed = filter_smooth(setup, keep_filtered=False, mean_rows=A)
        assert summed.gain is None and summed.mean_cross is not None
        np.testing.assert_array_equal(summed.P_smooth, full.P_smooth)
        y_c, c_c = smoothed_mean(summed, setup.Phi, A)
        np.testing.assert_allclose(y_c, y_b, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(c_c, c_b, rtol=1e-8, atol=1e-14 * np.abs(c_b).max())
        with pytest.raises(EstimationError, match="mean_rows serves those rows only"):
            smoothed_mean(summed, setup.Phi, A.copy())


def test_warm_up_compiles_every_kernel_a_run_uses() -> None:
    """setup.sh's warm-up: afterwards the kernels a run calls have compiled signatures."""
    from estimate import kalman_jit

    kalman_jit.warm_up()
    from estimate import covariance_jit, discretise_jit

    kernels = (
        kalman_jit.forward,
        kalman_jit.rts,
        kalman_jit.rts_lean,
        kalman_jit.rts_gains,
        kalman_jit.rts_recursion,
        covariance_jit.mean_cross,
        covariance_jit.log_likelihood,
        covariance_jit.propagate,
    )
    for kernel in (*kernels, discretise_jit.series, discretise_jit.compose):
        assert kernel.signatures, kernel


def test_the_process_preload_loads_every_kernel_a_flight_uses() -> None:
    """On numba's kernels (``NAVCERT_KERNELS=numba``, or no C extension), ``estimate.preload``
    (``warm_up(every_kernel=False)``) leaves no kernel to load during a flight: in a fresh
    process, after it, an estimate of the sample flight (both models, the vertical
    identification) adds no compiled signature to any kernel. (On the C kernels numba is not
    imported at all: ``tests/test_kernels_c.py``.)"""
    import os
    import subprocess
    import sys

    code = f"""
import numba
from estimate.smoother import preload, run
from estimate import covariance_jit, discretise_jit, jit_linalg, kalman_jit, rts_jit
from align import AlignOptions, align
from ingest.registry import load_flight
preload()
kernels = [getattr(m, n) for m in (kalman_jit, rts_jit, covariance_jit, discretise_jit, jit_linalg)
           for n in dir(m) if isinstance(getattr(m, n), numba.core.registry.CPUDispatcher)]
before = {{k.py_func.__qualname__: len(k.signatures) for k in kernels}}
run(align(load_flight({str(SAMPLES / "an148_20min" / "flight.bin")!r}), AlignOptions()))
after = {{k.py_func.__qualname__: len(k.signatures) for k in kernels}}
print(sorted(n for n in after if after[n] != before[n]))
"""
    env = {**os.environ, "NAVCERT_KERNELS": "numba"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=True,
        env=env,
    )  # fmt: skip
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout + out.stderr
