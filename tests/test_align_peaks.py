"""align.peaks against scipy.signal.find_peaks (which it replaces to keep scipy.signal's import
out of every run): the same peaks on random series, with plateaus, ties and flat stretches."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import find_peaks, peak_prominences

from align.peaks import local_maxima, prominences, prominent_peaks


@pytest.mark.parametrize("seed", range(40))
def test_the_same_peaks_and_prominences_as_scipy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    x = rng.normal(size=n).cumsum()
    if seed % 2:  # quantised: plateaus and ties
        x = np.round(x * 2.0) / 2.0
    if seed % 5 == 0:
        x[n // 3 : n // 2] = x[n // 3] if n > 3 else x[: n // 2]
    want, _ = find_peaks(x)
    np.testing.assert_array_equal(local_maxima(x), want)
    if want.size:
        np.testing.assert_allclose(prominences(x, want), peak_prominences(x, want)[0])
    for p in (0.0, 0.5, 2.0):
        np.testing.assert_array_equal(prominent_peaks(x, p), find_peaks(x, prominence=p)[0])


def test_a_process_run_does_not_import_scipy_signal() -> None:
    import subprocess
    import sys

    code = (  # the modules a process run imports (the packages themselves import lazily)
        "import align.core, estimate.smoother, report.build, sys; "
        "print('scipy.signal' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
