"""Shared test fixtures: the real third-party logs, read in place (never copied); the number of
cores a flight may use."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
REAL_LOGS = Path(os.environ.get("NAVCERT_REAL_LOGS", REPO.parent / "shared" / "real_logs"))
MCAP_CONFORMANCE = Path(
    os.environ.get("NAVCERT_MCAP_CONFORMANCE", REPO.parent / "shared" / "conformance" / "mcap")
)


@pytest.fixture(scope="session")
def real_logs() -> Path:
    """The folder of real logs (env NAVCERT_REAL_LOGS, default ../shared/real_logs)."""
    if not REAL_LOGS.is_dir():
        pytest.skip(f"real logs folder {REAL_LOGS} is absent (set NAVCERT_REAL_LOGS)")
    return REAL_LOGS


@pytest.fixture(scope="session")
def mcap_conformance() -> Path:
    """The official MCAP conformance corpus (env NAVCERT_MCAP_CONFORMANCE, default
    ../shared/conformance/mcap), read in place."""
    if not MCAP_CONFORMANCE.is_dir():
        pytest.skip(
            f"MCAP conformance folder {MCAP_CONFORMANCE} is absent (set NAVCERT_MCAP_CONFORMANCE)"
        )
    return MCAP_CONFORMANCE


@pytest.fixture
def allow_cores(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[int | None], None]]:
    """``navbase.cores.set_allowed`` for one test (``NAVCERT_CORES`` cleared); every core
    allowed again afterwards."""
    from navbase import cores

    monkeypatch.delenv(cores.ENV, raising=False)
    yield cores.set_allowed
    cores.set_allowed(None)


@pytest.fixture(autouse=True)
def _no_library_thread_left() -> Iterator[None]:
    """After a test: stop a tqdm monitor thread, and retire distributed's process-wide offload
    thread after a test that used Dask in this process (a fresh executor takes its place and
    starts a thread only when used again).

    A live second thread keeps the pipeline from forking (``navbase.handoff.can_fork``), so
    without this every test after the first Dask test would run the stages in-process, and
    the tests of the forked paths would depend on the order the tests run in."""
    yield
    import sys
    from concurrent.futures import ThreadPoolExecutor

    tqdm_mod = sys.modules.get("tqdm")  # a library's bar (navcert's own start no monitor)
    monitor = getattr(getattr(tqdm_mod, "tqdm", None), "monitor", None)
    if monitor is not None and monitor.is_alive():
        monitor.exit()

    utils = sys.modules.get("distributed.utils")
    ex = getattr(utils, "_offload_executor", None)
    if isinstance(ex, ThreadPoolExecutor) and getattr(ex, "_threads", None):
        ex.shutdown(wait=True)
        utils._offload_executor = ThreadPoolExecutor(  # type: ignore[union-attr]
            max_workers=1, thread_name_prefix="Dask-Offload"
        )
