"""What kind of INS solution is this? Judged before any verdict (:class:`SolutionJudgement`).

The error models of this package describe an INS whose horizontal channels are unaided
(``free``) or corrected by the paper's loop with known gains (``corrected``). A solution that
already fuses the reference it is judged against (``fused``: an autopilot's EKF, a ROS fusion
node) follows that reference by construction; criteria that assume an unaided INS do not apply
to it. Three sources of evidence, in this order of authority:

1. **The user's statement** (``--ins-kind``, ``[solution] kind`` in the criteria file) wins.
   A contradiction with strong evidence (provenance, or the data test's ``bounded`` /
   ``growing`` outcome) is a warning.
2. **Provenance** (:mod:`ingest.provenance`, in the INS file's ``SourceInfo.details``):
   message types that are GNSS-fused by definition, or navcert's own marker. A ``fused``
   provenance stands whatever the data show (a fused filter can drift from its GNSS: lag,
   tuning, another receiver).
3. **The data**, from the INS − reference position differences alone (no model): over the
   valid epochs, with σ_ref the median of the reference's stated per-axis horizontal 1σ,

   - ``rms_ratio``: per-axis RMS of the horizontal differences / σ_ref;
   - ``max_window_rms_ratio``: the same over consecutive windows of ``window_s``, largest;
   - ``growth_ratio``: RMS over the last quarter of the flight / RMS over the first quarter.

   *bounded* (strong evidence of fusion): the flight lasts at least ``min_duration_s`` and
   both ratios stay at the reference's noise level (``rms_ratio ≤ bounded_rms_ratio`` and
   ``max_window_rms_ratio ≤ bounded_window_ratio``): no free-inertial error has grown, no
   Schuler oscillation. The minimum duration matters: a well-aligned navigation-grade INS
   (0.01 °/h) drifts only ≈ 2 m in its first 5 minutes, 50 m in 15 (the default, 900 s).
   *growing*: ``rms_ratio ≥ unaided_rms_ratio`` and ``growth_ratio ≥ unaided_growth_ratio``:
   the differences grow far above the noise, as an unaided INS's do.
   Otherwise the data are *inconclusive*.

   A *bounded* outcome overrides a provenance of ``free`` (a marker is a writer's claim; the
   data are the data), not one of ``corrected`` (a strongly corrected loop is bounded too).
   Without provenance: *bounded* → fused, *growing* → free; else free by default, saying so.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from align import AlignedPair
from estimate.errors import EstimationError
from estimate.names import SolutionKind
from estimate.result import EstimateWarning, EstimateWarningKind, SolutionJudgement
from ingest import SourceInfo

#: SourceInfo.details keys written by ingest.provenance
PROVENANCE_KEY = "ins_solution"
PROVENANCE_REASON_KEY = "ins_solution_reason"
BOUNDED = "bounded"
GROWING = "growing"
INCONCLUSIVE = "inconclusive"
#: fewest valid epochs (and per window) the data test needs
MIN_EPOCHS = 20


@dataclass(frozen=True, slots=True)
class SolutionOptions:
    """The statement and the thresholds of the data test (see the module docstring).

    ``stated``: the user's statement (``"free"``, ``"corrected"``, ``"fused"``) or None;
    ``stated_by``: where it was made, for the report (``"--ins-kind"``, the criteria file).
    """

    stated: str | None = None
    stated_by: str = ""
    min_duration_s: float = 900.0
    window_s: float = 60.0
    bounded_rms_ratio: float = 3.0
    bounded_window_ratio: float = 5.0
    unaided_rms_ratio: float = 10.0
    unaided_growth_ratio: float = 2.0

    def __post_init__(self) -> None:
        if self.stated is not None and self.stated not in {k.value for k in SolutionKind}:
            kinds = ", ".join(k.value for k in SolutionKind)
            raise EstimationError(f"unknown INS kind {self.stated!r}; choose one of {kinds}")
        for name in ("min_duration_s", "window_s", "bounded_rms_ratio", "bounded_window_ratio"):
            if not getattr(self, name) > 0:
                raise EstimationError(f"solution option {name} must be positive")

    def thresholds(self) -> dict[str, float]:
        """The thresholds, named for the report's evidence (``limit_*``)."""
        return {
            "limit_min_duration_s": self.min_duration_s,
            "limit_window_s": self.window_s,
            "limit_bounded_rms_ratio": self.bounded_rms_ratio,
            "limit_bounded_window_rms_ratio": self.bounded_window_ratio,
            "limit_unaided_rms_ratio": self.unaided_rms_ratio,
            "limit_unaided_growth_ratio": self.unaided_growth_ratio,
        }


@dataclass(frozen=True, slots=True)
class DataTest:
    """The data test's outcome (``bounded`` | ``growing`` | ``inconclusive``), why, and the
    numbers (names with units)."""

    outcome: str
    reason: str
    evidence: Mapping[str, float]


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else math.nan


def data_test(pair: AlignedPair, options: SolutionOptions) -> DataTest:
    """Bounded at the reference's noise, growing, or inconclusive (module docstring, 3.)."""
    d = np.asarray(pair.dpos_ned_m, dtype=np.float64)[:, :2]
    s = np.asarray(pair.sigma_pos_ned_m, dtype=np.float64)[:, :2]
    ok = np.asarray(pair.valid, dtype=bool) & np.isfinite(d).all(axis=1)
    t = pair.t_s[ok]
    d, s = d[ok], s[ok]
    sig = s[np.isfinite(s) & (s > 0)]
    sigma_ref = float(np.median(sig)) if sig.size else math.nan
    duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
    ev: dict[str, float] = {
        "duration_s": duration,
        "n_epochs": float(t.size),
        "sigma_ref_h_m": sigma_ref,
    }
    if t.size < MIN_EPOCHS or not math.isfinite(sigma_ref):
        why = (
            f"only {t.size} valid epochs"
            if t.size < MIN_EPOCHS
            else "the reference states no horizontal accuracy"
        )
        return DataTest(INCONCLUSIVE, f"the data test cannot judge: {why}", ev)
    rms = _rms(d)
    k = ((t - t[0]) // options.window_s).astype(np.int64)
    windows = [_rms(d[k == i]) for i in np.unique(k) if np.count_nonzero(k == i) >= 5]
    q = (t - t[0]) / max(duration, 1e-9)
    first, last = _rms(d[q <= 0.25]), _rms(d[q >= 0.75])
    ev.update(
        rms_h_m=rms,
        rms_ratio=rms / sigma_ref,
        max_window_rms_ratio=max(windows) / sigma_ref if windows else math.nan,
        growth_ratio=last / first if first > 0 else math.inf,
    )
    ev.update(options.thresholds())
    level = (
        f"horizontal INS − reference RMS {rms:.3g} m per axis = {ev['rms_ratio']:.3g} × the "
        f"reference's σ {sigma_ref:.3g} m (largest {options.window_s:g} s window "
        f"{ev['max_window_rms_ratio']:.3g} ×), last/first quarter RMS "
        f"{ev['growth_ratio']:.3g} over {duration:.0f} s"
    )
    if (
        duration >= options.min_duration_s
        and ev["rms_ratio"] <= options.bounded_rms_ratio
        and ev["max_window_rms_ratio"] <= options.bounded_window_ratio
    ):
        return DataTest(
            BOUNDED,
            f"{level}: bounded at the reference's noise level for the whole flight, with no "
            f"free-inertial (Schuler) growth: the solution follows the reference (limits "
            f"{options.bounded_rms_ratio:g} ×, windows {options.bounded_window_ratio:g} ×, "
            f"flight ≥ {options.min_duration_s:g} s)",
            ev,
        )
    if (
        ev["rms_ratio"] >= options.unaided_rms_ratio
        and ev["growth_ratio"] >= options.unaided_growth_ratio
    ):
        return DataTest(
            GROWING,
            f"{level}: the differences grow far above the reference's noise, as an unaided "
            f"INS's do (limits {options.unaided_rms_ratio:g} × and growth "
            f"{options.unaided_growth_ratio:g} ×)",
            ev,
        )
    short = (
        f"; a flight shorter than {options.min_duration_s:g} s cannot show that a free-inertial "
        "error would have grown"
        if duration < options.min_duration_s
        else ""
    )
    return DataTest(INCONCLUSIVE, f"{level}: neither bounded nor clearly growing{short}", ev)


def provenance_of(sources: Sequence[SourceInfo]) -> tuple[SolutionKind, str] | None:
    """The kind the INS file's provenance states (``ins_solution`` in its details), if any."""
    ordered = sorted(sources, key=lambda s: "ins" not in s.roles)
    for src in ordered:
        kind = src.details.get(PROVENANCE_KEY)
        if kind in {k.value for k in SolutionKind}:
            return SolutionKind(kind), src.details.get(PROVENANCE_REASON_KEY, "")
    return None


def judge_solution(
    pair: AlignedPair, options: SolutionOptions | None = None
) -> tuple[SolutionJudgement, tuple[EstimateWarning, ...]]:
    """The solution kind of ``pair``'s INS, how it was decided, and any contradiction warning.

    Provenance is read from ``pair.sources``; the statement and thresholds from ``options``.
    """
    opts = options or SolutionOptions()
    test = data_test(pair, opts)
    prov = provenance_of(pair.sources)
    notes: list[str] = []
    warns: list[str] = []
    data_kind = {BOUNDED: SolutionKind.FUSED, GROWING: SolutionKind.FREE}.get(test.outcome)

    if opts.stated is not None:
        kind, by = SolutionKind(opts.stated), "user"
        first = f"the user's statement ({opts.stated_by or 'configuration'}): {kind}"
        if prov is not None and (prov[0] == SolutionKind.FUSED) != (kind == SolutionKind.FUSED):
            warns.append(
                f"the INS kind is stated as {kind}, but its provenance says {prov[0].value} "
                f"({prov[1]}); the statement is used"
            )
        if data_kind is not None and (data_kind == SolutionKind.FUSED) != (
            kind == SolutionKind.FUSED
        ):
            warns.append(
                f"the INS kind is stated as {kind}, but the data look {test.outcome} "
                f"({test.reason}); the statement is used"
            )
    elif prov is not None and prov[0] == SolutionKind.FUSED:
        kind, by, first = SolutionKind.FUSED, "provenance", f"provenance: {prov[1]}"
        if test.outcome == GROWING:
            notes.append(
                "the differences exceed the reference's noise, yet the message type is a "
                "fused filter's output by definition (lag, tuning or another receiver)"
            )
    elif test.outcome == BOUNDED and (prov is None or prov[0] == SolutionKind.FREE):
        kind, by, first = SolutionKind.FUSED, "data", f"the data: {test.reason}"
        if prov is not None:
            warns.append(
                f"the provenance says the INS is free-inertial ({prov[1]}), but the data are "
                f"bounded at the reference's noise ({test.reason}): judged fused"
            )
    elif prov is not None:
        kind, by, first = prov[0], "provenance", f"provenance: {prov[1]}"
        if test.outcome == BOUNDED:
            notes.append(
                "the differences are bounded at the reference's noise, as a strongly "
                "corrected loop's are"
            )
    elif data_kind is not None:
        kind, by, first = data_kind, "data", f"the data: {test.reason}"
    else:
        kind, by = SolutionKind.FREE, "default"
        first = (
            "default: neither the recording nor the data say otherwise, so free-inertial is "
            "assumed (state the kind with --ins-kind or [solution] kind)"
        )
    # the deciding reason first, then the other evidence
    reasons = [first]
    if prov is not None and by != "provenance":
        reasons.append(f"provenance: {prov[0].value} ({prov[1]})")
    if by != "data":
        reasons.append(f"the data: {test.outcome} ({test.reason})")
    reasons += notes
    ev = dict(test.evidence)
    ev["data_bounded"] = float(test.outcome == BOUNDED)
    ev["data_growing"] = float(test.outcome == GROWING)
    judgement = SolutionJudgement(kind, by, tuple(reasons), ev)
    warnings = tuple(EstimateWarning(EstimateWarningKind.SOLUTION_KIND, w) for w in warns)
    return judgement, warnings
