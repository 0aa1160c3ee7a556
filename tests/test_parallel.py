"""Threads inside the estimate stage (``estimate.parallel``, ``navbase.cores``): the work split
across cores is the same arithmetic in the same order, so the estimates do not depend on the
number of cores, bit for bit; errors surface where the serial code raised them. With two
cores the channel model runs in a forked child (``estimate.smoother``), in a thread where
forking is not safe."""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest

from estimate.parallel import ahead, meanwhile, split_map
from navbase import cores

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


@pytest.fixture
def two_cores(allow_cores: Callable[[int], None]) -> None:
    allow_cores(2)


def test_allowed_cores_follow_the_share_and_the_environment_cap(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv(cores.ENV, raising=False)
    try:
        cores.set_allowed(3)
        assert cores.allowed() == 3
        monkeypatch.setenv(cores.ENV, "1")
        assert cores.allowed() == 1
        monkeypatch.setenv(cores.ENV, "8")
        assert cores.allowed() == 3  # a cap, not a request
        monkeypatch.setenv(cores.ENV, "many")
        assert cores.allowed() == 3  # malformed: ignored
        cores.set_allowed(0)
        assert cores.allowed() == 1
    finally:
        cores.set_allowed(None)
    monkeypatch.delenv(cores.ENV)
    assert cores.allowed() == cores.available() >= 1


def test_ahead_yields_in_order_and_makes_the_next_result_meanwhile(two_cores: None) -> None:
    started = [threading.Event() for _ in range(4)]

    def job(i: int) -> Callable[[], int]:
        def run() -> int:
            started[i].set()
            return i * i

        return run

    got = []
    for i, value in enumerate(ahead(job(i) for i in range(4))):
        if i + 1 < 4:  # the next job runs while this result is in use
            assert started[i + 1].wait(5.0)
        got.append(value)
    assert got == [0, 1, 4, 9]


def test_ahead_raises_a_failed_job_where_its_result_was_due() -> None:
    def job(i: int) -> Callable[[], int]:
        def run() -> int:
            if i == 2:
                raise ValueError(f"job {i}")
            return i

        return run

    for threaded in (True, False):
        got = []
        with pytest.raises(ValueError, match="job 2"):
            for value in ahead((job(i) for i in range(5)), threaded=threaded):
                got.append(value)
        assert got == [0, 1]


def test_split_map_equals_one_call_and_raises_the_first_failing_part(two_cores: None) -> None:
    seen: list[int] = []

    def square(part: Sequence[int]) -> list[int]:
        seen.append(len(part))
        if 13 in part:
            raise ValueError("part with 13")
        if 17 in part:
            raise KeyError("part with 17")
        return [v * v for v in part]

    items = list(range(11))
    assert split_map(square, items) == [v * v for v in items]
    assert sorted(seen) == [5, 6]  # two parts, one per allowed core
    with pytest.raises(ValueError, match="part with 13"):
        split_map(square, list(range(10, 20)))  # 13 in the first part, 17 in the second
    assert split_map(square, []) == []


@pytest.mark.parametrize("n_cores", [1, 2])
def test_meanwhile_runs_the_job_beside_the_body_and_raises_its_error(
    allow_cores: Callable[[int], None], n_cores: int
) -> None:
    """With two cores the job runs in a second thread while the body goes on (the body sees it
    start before asking for its result); with one it runs when its result is asked for. Its
    exception is raised there; no thread is left either way."""
    allow_cores(n_cores)
    started = threading.Event()
    where: list[str] = []

    def job() -> int:
        where.append(threading.current_thread().name)
        started.set()
        return 42

    with meanwhile(job) as result:
        assert started.wait(5.0 if n_cores > 1 else 0.05) is (n_cores > 1)  # 1 core: at result()
        assert result() == 42
    assert where[0].startswith("navcert-meanwhile") is (n_cores > 1)

    def bad() -> int:
        raise ValueError("the job failed")

    with pytest.raises(ValueError, match="the job failed"), meanwhile(bad) as result:
        result()
    assert not [t for t in threading.enumerate() if t.name.startswith("navcert-meanwhile")]


def test_the_estimates_do_not_depend_on_the_number_of_cores(
    allow_cores: Callable[[int], None],
) -> None:
    """Both models of the 20-minute sample (the 3-D one with its vertical identification in
    parts and its streamed run made ahead; the channel model in a second thread): the same
    numbers, bit for bit, on one core and on two."""
    from align import AlignOptions, align
    from estimate import run
    from ingest.registry import load_flight

    pair = align(load_flight(SAMPLES / "an148_20min" / "flight.bin"), AlignOptions())
    got = {}
    for n in (1, 2):
        allow_cores(n)
        got[n] = run(pair, "both")  # two cores: the channel model in a forked child
    stop = threading.Event()
    live = threading.Thread(target=stop.wait)  # a live thread: no fork, a second thread
    live.start()
    try:
        got[3] = run(pair, "both")
    finally:
        stop.set()
        live.join()
    for other in (2, 3):
        _same_estimates(got[other], got[1])


def _same_estimates(x: Any, y: Any) -> None:
    assert x.by_model.keys() == y.by_model.keys()
    assert x.reason == y.reason
    for model, a in x.by_model.items():
        b = y.by_model[model]
        for table in ("sources", "derived"):
            ta, tb = getattr(a, table), getattr(b, table)
            assert ta.keys() == tb.keys()
            for name, sa in ta.items():
                assert (sa.value, sa.sigma) == (tb[name].value, tb[name].sigma), (model, name)
        assert a.states.equals(b.states), model


def _sample_run_on_one_core(allow_cores: Callable[[int], None]) -> tuple[Any, Any]:
    """The 20-minute sample's aligned pair and its ``both`` estimates on one core; two cores
    allowed afterwards."""
    from align import AlignOptions, align
    from estimate import run
    from ingest.registry import load_flight

    pair = align(load_flight(SAMPLES / "an148_20min" / "flight.bin"), AlignOptions())
    allow_cores(1)
    here = run(pair, "both")
    allow_cores(2)
    return pair, here


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs POSIX fork")
def test_a_lost_channel_child_costs_time_not_the_estimate(
    allow_cores: Callable[[int], None], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The channel model's child is killed: the model then runs in this process, and its
    error (raised in the child) is raised here as it was, so ``auto`` notes it."""
    import estimate.channel
    from estimate import EstimationError, run

    pair, here = _sample_run_on_one_core(allow_cores)
    parent = os.getpid()
    real = estimate.channel.estimate_channel

    def killed_in_the_child(*args: Any) -> Any:
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
        return real(*args)

    monkeypatch.setattr(estimate.channel, "estimate_channel", killed_in_the_child)
    _same_estimates(run(pair, "both"), here)

    def fails_in_the_child(*args: Any) -> Any:
        if os.getpid() != parent:
            raise EstimationError("the channel filter diverged", epoch=17)
        return real(*args)

    monkeypatch.setattr(estimate.channel, "estimate_channel", fails_in_the_child)
    auto = run(pair, "auto")
    assert "the channel model could not run beside it: the channel filter diverged" in (auto.reason)
    with pytest.raises(EstimationError, match="diverged"):
        run(pair, "both")


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs POSIX fork")
def test_a_starved_channel_child_is_replaced_at_once_by_a_run_here(
    allow_cores: Callable[[int], None], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """The channel model's child gets no CPU (here: it sleeps, as a niced process does when
    other work holds every core): once the 3-D model is done, the child is stopped within a
    slice or two and the model runs here, with the same estimate."""
    import time

    import estimate.channel
    import estimate.smoother
    from estimate import run
    from navbase.handoff import can_watch

    if not can_watch():
        pytest.skip("a child's CPU time cannot be read here (no /proc): the child is not niced")
    pair, here = _sample_run_on_one_core(allow_cores)
    parent = os.getpid()
    real = estimate.channel.estimate_channel

    def starved_in_the_child(*args: Any) -> Any:
        if os.getpid() != parent:
            (tmp_path / "nice").write_text(str(os.nice(0)))
            time.sleep(120.0)  # no CPU used: starved
        return real(*args)

    monkeypatch.setattr(estimate.channel, "estimate_channel", starved_in_the_child)
    asked = []
    real_starved = estimate.smoother._starved

    def timed(child: Any) -> bool:
        t0 = time.monotonic()
        out = real_starved(child)
        asked.append((out, time.monotonic() - t0))
        return out

    monkeypatch.setattr(estimate.smoother, "_starved", timed)
    _same_estimates(run(pair, "both"), here)
    assert len(asked) == 1 and asked[0][0] is True
    assert asked[0][1] < 4 * estimate.smoother.STARVED_SLICE_S + 1.0  # at once, not 120 s
    # the child ran at the lowest priority
    want = min(os.nice(0) + estimate.smoother.BESIDE_NICE, 19)
    assert int((tmp_path / "nice").read_text()) == want


def test_malloc_arenas_can_be_limited_on_linux() -> None:
    import sys

    assert cores.limit_malloc_arenas(1) is sys.platform.startswith("linux")
