"""A forked child's result (``navbase.forked``) and the report's figures drawn in two processes:
the result arrives whole, however large; a child that raises, dies or hangs yields None (the
caller then does the work itself); the figures are the same bytes on one core and on two."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable

import pytest
from test_report_outputs import _report

from navbase.forked import Forked
from report import plots

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs POSIX fork")


def test_a_large_result_arrives_whole() -> None:
    blob = os.urandom(5 << 20)  # far more than a pipe holds
    child = Forked(lambda: (len(blob), blob))
    got = child.result(timeout_s=30.0)
    assert got == (len(blob), blob)
    assert child.error is None


def test_a_child_that_raises_or_dies_yields_none_and_says_why() -> None:
    def boom() -> int:
        raise ValueError("bad figure")

    child = Forked(boom)
    assert child.result(timeout_s=30.0) is None
    assert child.error == "ValueError: bad figure"

    def die() -> int:
        os.kill(os.getpid(), signal.SIGKILL)
        return 1

    child = Forked(die)
    assert child.result(timeout_s=30.0) is None
    assert child.error is not None and "unreadable" in child.error


def test_a_child_that_hangs_is_killed_at_the_deadline() -> None:
    child = Forked(lambda: time.sleep(60.0))
    t0 = time.monotonic()
    assert child.result(timeout_s=0.5) is None
    assert time.monotonic() - t0 < 10.0
    assert child.error == "no result within 0.5 s"
    with pytest.raises(ChildProcessError):  # killed and reaped: no zombie left behind
        os.waitpid(child.pid, os.WNOHANG)


def test_the_figures_are_the_same_bytes_on_one_core_and_on_two(
    allow_cores: Callable[[int], None],
) -> None:
    r = _report()
    got = {}
    for n in (1, 2):
        allow_cores(n)
        got[n] = plots.render_plots(r)
    assert [p.id for p in got[2]] == list(plots.PLOT_IDS)
    assert [(p.id, p.png) for p in got[2]] == [(p.id, p.png) for p in got[1]]


def test_figures_the_child_fails_to_deliver_are_drawn_here(
    monkeypatch: pytest.MonkeyPatch, allow_cores: Callable[[int], None]
) -> None:
    """The child draws its share in a forked copy of this process: make every drawing there
    fail, and the report still has every figure (drawn by the parent afterwards)."""
    r = _report()
    parent = os.getpid()
    draw = plots._draw_all

    def only_in_the_parent(*args: object, **kwargs: object) -> list[plots.Plot]:
        if os.getpid() != parent:
            raise RuntimeError("drawing fails in the child")
        return draw(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(plots, "_draw_all", only_in_the_parent)
    allow_cores(2)
    out = plots.render_plots(r)
    assert [p.id for p in out] == list(plots.PLOT_IDS)
    assert all(p.png.startswith(b"\x89PNG") for p in out)


def test_a_failed_fork_leaves_the_work_to_the_caller(
    monkeypatch: pytest.MonkeyPatch, allow_cores: Callable[[int], None]
) -> None:
    """fork refused (e.g. a process limit): no child, an error that says so, and the report's
    figures all drawn in this process."""

    def no_fork() -> int:
        raise OSError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", no_fork)
    child = Forked(lambda: 1)
    assert child.result(timeout_s=1.0) is None
    assert child.error is not None and child.error.startswith("fork failed")
    allow_cores(2)
    out = plots.render_plots(_report())
    assert [p.id for p in out] == list(plots.PLOT_IDS)


@pytest.mark.parametrize("n_cores", [1, 2])
def test_the_callers_work_is_done_while_the_child_draws_and_its_error_stops_the_child(
    monkeypatch: pytest.MonkeyPatch, allow_cores: Callable[[int], None], n_cores: int
) -> None:
    """``while_drawing`` runs once, after this process's figures (with a child, before its
    figures are collected); its exception is raised and the child is stopped and reaped."""
    allow_cores(n_cores)
    r = _report()
    calls: list[int] = []
    out = plots.render_plots(r, while_drawing=lambda: calls.append(len(calls)))
    assert calls == [0] and [p.id for p in out] == list(plots.PLOT_IDS)

    children: list[Forked[object]] = []
    real = plots.Forked

    def spy(fn: Callable[[], object]) -> Forked[object]:
        children.append(real(fn))
        return children[-1]

    monkeypatch.setattr(plots, "Forked", spy)

    def boom() -> None:
        raise ValueError("the caller's work failed")

    with pytest.raises(ValueError, match="the caller's work failed"):
        plots.render_plots(r, while_drawing=boom)
    assert len(children) == (1 if n_cores > 1 else 0)
    for child in children:
        with pytest.raises(ChildProcessError):  # killed and reaped: no zombie left behind
            os.waitpid(child.pid, os.WNOHANG)
