"""Ingest and align in a forked child (``navbase.handoff``, ``navcert.stages``): the result
arrives whole, its arrays intact and writable, through the shared file or the pipe; the
child's events arrive in order; its errors are raised in the parent as they were raised there;
a child that dies costs time, never the flight; and a flight gives the same report either way.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from ingest.errors import CorruptRecordError, IngestError
from navbase import handoff
from navbase.handoff import ChildLostError, Handoff, can_fork
from navcert import stages
from navcert.pipeline import ProcessOptions, process_flight

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs POSIX fork")

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_logs" / "an148_20min" / "flight.bin"


def _payload() -> dict[str, Any]:
    rng = np.random.default_rng(3)
    return {
        "big": rng.standard_normal((300_000, 3)),  # 7.2 MB: far more than a pipe holds
        "ints": np.arange(1001, dtype=np.int64),
        "odd": np.arange(7, dtype=np.uint8),  # a length that is not a multiple of 8
        "frame": pd.DataFrame({"t_gps_ns": np.arange(5, dtype=np.int64), "x": np.ones(5)}),
        "text": "INS − GNSS",
    }


@pytest.mark.parametrize("shared", [True, False], ids=["shared-file", "pipe"])
def test_a_large_result_arrives_whole_with_writable_aligned_arrays(
    shared: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    if not shared:
        monkeypatch.setattr(handoff, "_memfd", lambda: -1)
    sent = _payload()
    got = Handoff(lambda post: sent).collect(lambda event: None)
    for key in ("big", "ints", "odd"):
        assert np.array_equal(got[key], sent[key])
        assert got[key].dtype == sent[key].dtype
        assert got[key].flags.writeable
    assert got["big"].ctypes.data % 8 == 0 and got["ints"].ctypes.data % 8 == 0
    got["big"][0, 0] = 42.0  # a private copy of the mapping: the child's data are not touched
    assert got["frame"].equals(sent["frame"])
    assert got["text"] == sent["text"]


def test_empty_arrays_arrive_too() -> None:
    sent = {"none": np.zeros(0), "rows": np.zeros((0, 3)), "frame": pd.DataFrame({"x": []})}
    got = Handoff(lambda post: sent).collect(lambda event: None)
    assert got["none"].shape == (0,) and got["rows"].shape == (0, 3)
    assert got["frame"].equals(sent["frame"])
    # an out-of-band buffer of no bytes: a shared file of no bytes cannot be mapped
    got = Handoff(lambda post: [pickle.PickleBuffer(bytearray())]).collect(lambda event: None)
    assert bytes(got[0]) == b""


def test_events_arrive_in_order_before_the_result() -> None:
    seen: list[Any] = []

    def work(post: handoff.Post) -> int:
        for i in range(50):
            post(("stage", i))
        return 7

    assert Handoff(work).collect(seen.append) == 7
    assert seen == [("stage", i) for i in range(50)]


def test_the_childs_error_is_raised_with_its_class_and_attributes(tmp_path: Path) -> None:
    path = tmp_path / "log.bin"

    def fail(post: handoff.Post) -> None:
        raise CorruptRecordError(path, "bad CRC", offset=4096, index=12)

    with pytest.raises(CorruptRecordError) as info:
        Handoff(fail).collect(lambda event: None)
    err = info.value
    assert isinstance(err, IngestError)
    assert (err.path, err.offset, err.index) == (path, 4096, 12)
    assert str(err) == f"{path}: bad CRC at byte offset 4096, message index 12"


def test_an_error_that_does_not_pickle_arrives_as_its_text() -> None:
    class LocalError(Exception):  # a local class: pickled by name, it cannot be found
        pass

    def fail(post: handoff.Post) -> None:
        raise LocalError("no way back")

    with pytest.raises(RuntimeError, match="LocalError: no way back"):
        Handoff(fail).collect(lambda event: None)


def test_a_child_that_dies_is_lost_and_reaped() -> None:
    def die(post: handoff.Post) -> int:
        post("about to die")
        os.kill(os.getpid(), signal.SIGKILL)
        return 1

    child = Handoff(die)
    seen: list[Any] = []
    with pytest.raises(ChildLostError):
        child.collect(seen.append)
    assert seen == ["about to die"]
    with pytest.raises(ChildProcessError):  # reaped: no zombie left behind
        os.waitpid(child.pid, os.WNOHANG)


def test_a_cancelled_child_is_killed() -> None:
    child = Handoff(lambda post: time.sleep(60.0))
    t0 = time.monotonic()
    child.cancel()
    assert time.monotonic() - t0 < 10.0
    with pytest.raises(ChildProcessError):
        os.waitpid(child.pid, os.WNOHANG)
    with pytest.raises(ChildLostError):
        child.collect(lambda event: None)


def test_no_fork_while_another_thread_lives() -> None:
    assert can_fork()
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not can_fork()
    finally:
        stop.set()
        t.join()
    assert can_fork()


# --- the pipeline --------------------------------------------------------------------------


def _run(out: Path) -> tuple[dict[str, Any], list[tuple[str, str]]]:
    events: list[tuple[str, str]] = []
    outcome = process_flight(
        SAMPLE,
        None,
        out,
        options=ProcessOptions(pdf=False, model="3d"),
        progress=lambda stage, event: events.append((stage, event)),
    )
    rep = json.loads((out / "report.json").read_text())
    assert outcome.overall == rep["overall"]
    return rep, events


def _comparable(rep: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in rep.items() if k not in ("created_utc", "timings_s")}


@pytest.fixture
def preloads(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """Records each call of the pipeline's preload: it runs only beside a forked child."""
    calls: list[bool] = []
    real = stages.preload

    def spy(pdf: bool) -> None:
        calls.append(pdf)
        real(pdf)

    monkeypatch.setattr(stages, "preload", spy)
    return calls


def test_a_flight_gives_the_same_report_forked_or_not(
    tmp_path: Path, allow_cores: Callable[[int | None], None], preloads: list[bool]
) -> None:
    allow_cores(1)
    one, events_one = _run(tmp_path / "one")
    assert preloads == []  # one core: no child
    allow_cores(2)
    two, events_two = _run(tmp_path / "two")
    assert preloads == [False]  # the child read the log while this process preloaded
    assert _comparable(one) == _comparable(two)
    assert events_one == events_two
    assert events_two[:4] == [
        ("ingest", "start"),
        ("ingest", "done"),
        ("align", "start"),
        ("align", "done"),
    ]
    assert (tmp_path / "one" / "estimate.parquet").read_bytes() == (
        tmp_path / "two" / "estimate.parquet"
    ).read_bytes()


def test_a_child_that_dies_costs_time_not_the_flight(
    tmp_path: Path,
    allow_cores: Callable[[int | None], None],
    monkeypatch: pytest.MonkeyPatch,
    preloads: list[bool],
) -> None:
    allow_cores(2)
    parent = os.getpid()
    real = stages.ingest_align

    def dies_in_the_child(*args: Any) -> Any:
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
        return real(*args)

    monkeypatch.setattr(stages, "ingest_align", dies_in_the_child)
    rep, events = _run(tmp_path / "out")
    assert preloads == [False]  # the child was forked (and died)
    assert rep["overall"] in ("pass", "fail", "inconclusive")
    assert events.count(("align", "done")) == 1  # the stages ran once more, here


def test_a_bad_file_fails_the_same_way_forked_or_not(
    tmp_path: Path, allow_cores: Callable[[int | None], None], preloads: list[bool]
) -> None:
    bad = tmp_path / "empty.bin"
    bad.write_bytes(b"")
    seen = []
    for cores in (1, 2):
        allow_cores(cores)
        with pytest.raises(IngestError) as info:
            process_flight(bad, None, tmp_path / f"out{cores}", options=ProcessOptions(pdf=False))
        seen.append((type(info.value), str(info.value), info.value.path))
        assert not (tmp_path / f"out{cores}").exists()
    assert preloads == [False]  # the two-core run forked
    assert seen[0] == seen[1]
    assert str(bad) in seen[0][1]


def test_the_command_line_forks_with_its_progress_bar_shown(
    tmp_path: Path,
    allow_cores: Callable[[int | None], None],
    preloads: list[bool],
    capsys: pytest.CaptureFixture[str],
) -> None:
    from navcert.cli import main

    allow_cores(2)
    args = ["process", "--ins", str(SAMPLE), "--out", str(tmp_path / "out"), "--no-pdf"]
    with pytest.raises(SystemExit) as info:
        main([*args, "--model", "3d"])  # not --quiet: the stage bar is drawn on stderr
    assert info.value.code == 0, capsys.readouterr().err
    assert preloads == [False]  # the bar started no thread that would have kept the child off
    assert (tmp_path / "out" / "report.json").exists()


def test_the_first_stage_is_announced_before_the_preload(
    tmp_path: Path, allow_cores: Callable[[int | None], None], monkeypatch: pytest.MonkeyPatch
) -> None:
    allow_cores(2)
    events: list[tuple[str, str]] = []
    seen_at_preload: list[list[tuple[str, str]]] = []
    real = stages.preload

    def spy(pdf: bool) -> None:
        seen_at_preload.append(list(events))
        real(pdf)

    monkeypatch.setattr(stages, "preload", spy)
    process_flight(
        SAMPLE,
        None,
        tmp_path / "out",
        options=ProcessOptions(pdf=False, model="3d"),
        progress=lambda stage, event: events.append((stage, event)),
    )
    assert seen_at_preload == [[("ingest", "start")]]  # the bar moves at once
    assert events.count(("ingest", "start")) == 1  # the child's own copy is not repeated


def _numpy_hugepages() -> bool:
    """NumPy's huge-page advice as it stands (setting it returns the previous value)."""
    from numpy._core.multiarray import _set_madvise_hugepage

    now = bool(_set_madvise_hugepage(True))
    _set_madvise_hugepage(now)
    return now


def test_the_front_child_takes_small_pages_and_keeps_freed_memory_the_parent_unchanged(
    allow_cores: Callable[[int | None], None], monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    from navbase import pages

    monkeypatch.delenv(pages.NUMPY_HUGEPAGE_ENV, raising=False)
    allow_cores(2)
    before = _numpy_hugepages()
    kept: list[bool] = []
    real = pages.keep_freed_memory

    def spy(limit_bytes: int = pages.KEEP_BYTES) -> bool:
        kept.append(os.getpid() != parent)
        return real(limit_bytes)

    parent = os.getpid()
    monkeypatch.setattr(pages, "keep_freed_memory", spy)

    def front(progress: stages.Progress | None) -> stages.Front:
        # what the child saw: its pid, NumPy's advice, and whether keep_freed_memory ran there
        return stages.Front((os.getpid(), _numpy_hugepages(), list(kept)), None, [], {}, {})

    got = stages.run_front(front, None, lambda: None)
    pid, child_hugepages, child_kept = got.pair
    assert pid != parent  # it ran in the forked child
    assert child_hugepages is False
    assert child_kept == [True]
    assert _numpy_hugepages() == before  # this process is as it was
    assert kept == []
    assert real() is sys.platform.startswith("linux")


def test_small_pages_leave_numpy_as_the_user_set_it(monkeypatch: pytest.MonkeyPatch) -> None:
    from numpy._core.multiarray import _set_madvise_hugepage

    from navbase import pages

    before = _numpy_hugepages()
    try:
        monkeypatch.setenv(pages.NUMPY_HUGEPAGE_ENV, "1")
        assert pages.small_pages() is False
        assert _numpy_hugepages() == before
        monkeypatch.delenv(pages.NUMPY_HUGEPAGE_ENV)
        assert pages.small_pages() is True
        assert _numpy_hugepages() is False
    finally:
        _set_madvise_hugepage(before)


def test_the_imported_objects_are_frozen_once_per_process(
    tmp_path: Path, allow_cores: Callable[[int | None], None], monkeypatch: pytest.MonkeyPatch
) -> None:
    import gc

    allow_cores(2)
    monkeypatch.setattr(stages, "_frozen", False)
    gc.unfreeze()
    options = ProcessOptions(pdf=False, model="3d")
    process_flight(SAMPLE, None, tmp_path / "one", options=options)
    frozen = gc.get_freeze_count()
    assert frozen > 10_000  # the imported modules' objects, no longer scanned
    process_flight(SAMPLE, None, tmp_path / "two", options=options)
    assert gc.get_freeze_count() <= frozen  # the second flight froze nothing more


def _spin(seconds: float) -> float:
    t0 = time.process_time()
    while time.process_time() - t0 < seconds:
        pass
    return time.process_time() - t0


@pytest.mark.skipif(not handoff.can_watch(), reason="needs Linux /proc to read a child's CPU time")
def test_a_child_can_be_niced_and_watched_while_it_runs() -> None:
    mine = os.nice(0)

    def work(post: Callable[[Any], None]) -> int:
        _spin(0.6)
        return os.nice(0)

    child = Handoff(work, nice=5)
    assert not child.ready(0.05)  # still working
    time.sleep(0.3)
    used = child.cpu_s()
    assert used is not None and used > 0.05  # its CPU time grows while it runs
    assert child.collect(lambda event: None) == min(mine + 5, 19)  # niced first
    assert os.nice(0) == mine  # this process is not
    assert child.cpu_s() is None  # gone


@pytest.mark.parametrize("cores", [2, 1])
def test_the_paused_collector_runs_again_once_the_front_is_read(
    cores: int, allow_cores: Callable[[int | None], None]
) -> None:
    """``navcert process`` pauses the garbage collector for its imports
    (``stages.pause_collection``): off while the preload runs, on in the forked child from its
    start, and on here once the front is read; on either path (forked or not)."""
    import gc

    from navcert import stages

    allow_cores(cores)
    seen: list[bool] = []

    def front(progress: stages.Progress | None) -> stages.Front:
        return stages.Front(gc.isenabled(), None, [], {}, {})

    assert gc.isenabled()
    stages.pause_collection()
    try:
        assert not gc.isenabled()
        got = stages.run_front(front, None, lambda: seen.append(gc.isenabled()))
        on_after = gc.isenabled()
    finally:
        stages.resume_collection()
        gc.enable()
    assert got.pair is True  # the stages ran with the collector on
    assert seen == ([False] if cores > 1 else [])  # the preload (forked path only) with it off
    assert on_after
