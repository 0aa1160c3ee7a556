"""The smoother façade: :func:`run` picks and runs the error-state models over an AlignedPair.

Models: ``"3d"`` (``estimate.ins3d``: 16-state error-state model; needs the INS attitude) and
``"channel"`` (``estimate.channel``: the paper's two horizontal channels). ``"auto"`` runs
every model the pair allows, with the headline from ``3d`` whenever the pair has attitude
(MODEL.md §5: the channel model is biased by the couplings it neglects) and the channel model
beside it as the paper's method; ``"both"`` insists on both.

Usage::

    from estimate import run, SmootherOptions
    result = run(pair)                     # EstimateSet
    result.headline.sources["gyro_drift_e"].value, result.reason
    result.headline.solution.kind          # free | corrected | fused (estimate.solution)
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace

from align import AlignedPair
from estimate.errors import EstimationError
from estimate.ins3d import estimate_3d
from estimate.names import Model, ModelChoice, choices
from estimate.options import SmootherOptions
from estimate.result import Estimate
from estimate.solution import SolutionOptions, judge_solution
from navbase.cores import allowed
from navbase.handoff import ChildLostError, Handoff, can_fork, can_watch

MODELS: tuple[str, ...] = choices(ModelChoice)


@dataclass(frozen=True, slots=True)
class EstimateSet:
    """The estimates of one flight: ``headline`` (the one to report), every model run in
    ``by_model`` ("3d", "channel"), and ``reason``: why the headline came from that model."""

    headline: Estimate
    by_model: Mapping[Model, Estimate]
    reason: str


def has_3d_inputs(pair: AlignedPair) -> bool:
    """True when the pair has attitude and specific force (or the velocity to derive it)."""
    return pair.C_nb is not None and (pair.fsp_b_mps2 is not None or len(pair) > 1)


def _channel() -> Callable[[AlignedPair, SmootherOptions], Estimate] | None:
    """The channel model's entry point, imported lazily (None when it is not installed)."""
    try:
        from estimate.channel import estimate_channel
    except ImportError:
        return None
    fn: Callable[[AlignedPair, SmootherOptions], Estimate] = estimate_channel
    return fn


def _import_kernels() -> None:
    """Import what both models' runs import lazily (the compiled engine, the streamed run, the
    vertical identification), so that the two threads never import a module for the first time
    at once."""
    import estimate.kalman_compiled
    import estimate.kalman_stream
    import estimate.vertical
    import estimate.vertical_inflate  # noqa: F401


#: how far the channel model's child lowers its priority (``os.nice``; 19 = the lowest)
BESIDE_NICE = 19
#: [s] the child counts as starved when, its result not ready, it used less than
#: :data:`STARVED_SHARE` of one core over this long
STARVED_SLICE_S = 0.25
STARVED_SHARE = 0.25


def _starved(child: Handoff[Estimate]) -> bool:
    """Wait until the child's result (or end) can be read: False. True as soon as the child,
    not done, gets less than :data:`STARVED_SHARE` of a core over :data:`STARVED_SLICE_S`;
    never where its CPU time cannot be read (the child then runs at normal priority)."""
    last = child.cpu_s()
    while not child.ready(STARVED_SLICE_S):
        now = child.cpu_s()
        if last is None or now is None:
            last = now
            continue
        if now - last < STARVED_SHARE * STARVED_SLICE_S:
            return True
        last = now
    return False


class _Beside:
    """The channel model run beside the 3-D one (the two share nothing).

    In a forked child where forking is safe (:func:`navbase.handoff.can_fork`): the two runs
    then share no GIL, ~15 % less wall time than a thread at 3 h; its estimate comes back
    through :class:`~navbase.handoff.Handoff`, its EstimationError raised here as it was
    raised there, and a child that is lost (killed) costs time: the model then runs here.
    Else in a second thread (the compiled kernels and NumPy's large operations release the
    GIL).

    The child runs at the lowest priority (:data:`BESIDE_NICE`) where its CPU time can be
    watched (Linux): the 3-D model is the headline and the longer run, and its threads then
    keep the cores they share with it (a 3-hour flight: the estimate stage's median 2.71 →
    2.42 s over 12 interleaved runs; the child finishes in the cycles they leave). When the
    result is asked for and the child, not done, gets no CPU for :data:`STARVED_SLICE_S`
    (other work holds every core), it is stopped and the model runs here instead: a starved
    child costs a quarter second, never a wait on the machine's load.
    """

    def __init__(
        self,
        fn: Callable[[AlignedPair, SmootherOptions], Estimate],
        pair: AlignedPair,
        opts: SmootherOptions,
    ) -> None:
        self._fn, self._pair, self._opts = fn, pair, opts
        self._child: Handoff[Estimate] | None = None
        self._pool: ThreadPoolExecutor | None = None
        self._future: Future[Estimate] | None = None
        if can_fork():
            with contextlib.suppress(OSError):  # no fork: a thread, then
                nice = BESIDE_NICE if can_watch() else 0
                self._child = Handoff(lambda post: self._run_child(), nice)
        if self._child is None:
            _import_kernels()  # here, before the thread: no first import races another
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="navcert-channel")
            self._future = self._pool.submit(self._run)

    def _run(self) -> Estimate:
        return self._fn(self._pair, self._opts)

    def _run_child(self) -> Estimate:
        """The run in the child, which exits when done: freed memory kept for reuse
        (:func:`navbase.pages.keep_freed_memory`; a 3-hour flight: ~65 000 → ~22 000 page
        faults, ~0.1 s less kernel time). NumPy's page size is the parent's: huge pages in a
        library caller's process (small pages as well gave the child ~44 000 faults), small
        pages under ``navcert process`` (:func:`navcert.cli.run`), whose whole run measured
        less kernel time with them."""
        from navbase.pages import keep_freed_memory

        keep_freed_memory()
        return self._run()

    def result(self) -> Estimate:
        """The channel model's estimate (raises its EstimationError)."""
        if self._child is not None:
            child, self._child = self._child, None
            if _starved(child):
                child.cancel()
                return self._run()
            try:
                return child.collect(lambda event: None)
            except ChildLostError:
                return self._run()
        assert self._future is not None
        return self._future.result()

    def close(self) -> None:
        """Stop what is left of the run (the child killed; the thread waited for)."""
        if self._child is not None:
            self._child.cancel()
            self._child = None
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


def preload() -> None:
    """Import everything a run imports lazily and, on numba's kernels (where the C ones are not
    built, :mod:`estimate.kernels`), load them from numba's cache (compiling those it lacks), so
    that the run that follows pays neither (~0.4-0.6 s per process with numba; the C kernels
    load with their module). The pipeline calls it while a forked child reads the log."""
    from estimate import kernels

    _import_kernels()
    if kernels.BACKEND == "numba":
        from estimate.kalman_jit import warm_up

        warm_up(every_kernel=False)


def run(
    pair: AlignedPair,
    model: str = ModelChoice.AUTO,
    options: SmootherOptions | None = None,
    solution: SolutionOptions | None = None,
) -> EstimateSet:
    """Run ``model`` ("auto" | "3d" | "channel" | "both") over ``pair``; see the module doc.

    Every estimate carries the judged kind of INS solution (:mod:`estimate.solution`, with the
    user's statement and thresholds in ``solution``); the headline also any warning that the
    statement or the provenance contradicts the data.

    Raises :class:`EstimationError` for an unknown model, for "3d"/"both" on a pair without
    attitude, when the channel model is asked for but missing, or when no model can run.
    """
    if model not in MODELS:
        raise EstimationError(f"unknown smoother model {model!r}; choose one of {MODELS}")
    choice = ModelChoice(model)
    opts = options if options is not None else SmootherOptions()
    can_3d = has_3d_inputs(pair)
    channel = _channel()
    with_3d = choice in (ModelChoice.THREE_D, ModelChoice.BOTH)
    with_channel = choice in (ModelChoice.CHANNEL, ModelChoice.BOTH)
    if with_3d and not can_3d:
        raise EstimationError(
            f"model {choice.value!r} needs the INS attitude (C_nb) and the aligned pair has none"
        )
    if with_channel and channel is None:
        raise EstimationError(
            f"model {choice.value!r} needs estimate.channel, which is not available"
        )

    by_model: dict[Model, Estimate] = {}
    notes: list[str] = []
    run_3d = with_3d or (choice == ModelChoice.AUTO and can_3d)
    run_channel = channel is not None and choice != ModelChoice.THREE_D
    beside = (
        _Beside(channel, pair, opts)
        if run_3d and run_channel and channel is not None and allowed() > 1
        else None
    )
    try:
        if run_3d:
            by_model[Model.THREE_D] = estimate_3d(pair, opts)
        if run_channel and channel is not None:
            try:
                by_model[Model.CHANNEL] = (
                    beside.result() if beside is not None else channel(pair, opts)
                )
            except EstimationError as err:
                if not (choice == ModelChoice.AUTO and Model.THREE_D in by_model):
                    raise
                # the headline stands; say why the comparison is absent
                notes.append(f"the channel model could not run beside it: {err}")
        elif choice == ModelChoice.AUTO and channel is None:
            notes.append("the channel model (estimate.channel) is not available")
    finally:
        if beside is not None:
            beside.close()
    if not by_model:
        raise EstimationError(
            "no smoother can run on this pair: it has no attitude for the 3d model and the "
            "channel model is not available"
        )

    if Model.THREE_D in by_model:
        headline = by_model[Model.THREE_D]
        reason = "headline from the 3d error-state model: the log has INS attitude" + (
            " and specific force"
            if pair.fsp_b_mps2 is not None
            else " (specific force derived from the INS velocity)"
        )
        if Model.CHANNEL in by_model:
            reason += "; the channel model (the paper's method) is shown beside it"
    else:
        headline = by_model[Model.CHANNEL]
        reason = (
            "headline from the channel model: the model asked for"
            if choice == ModelChoice.CHANNEL
            else "headline from the channel model: the log has no INS attitude for the 3d model"
        )
    if notes:
        reason += "; " + "; ".join(notes)
    judged, warns = judge_solution(pair, solution)
    key = headline.model if headline.model in by_model else next(iter(by_model))
    by_model = {
        name: replace(
            est,
            solution=judged,
            warnings=est.warnings + (warns if name == key else ()),
        )
        for name, est in by_model.items()
    }
    return EstimateSet(headline=by_model[key], by_model=by_model, reason=reason)
