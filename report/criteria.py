"""Acceptance criteria from a TOML file with explicit units → limits in SI.

File format (the documented default is ``report/default_criteria.toml``)::

    name = "navigation-grade INS"
    [decision]
    confidence = 0.95            # one-sided; k = Φ⁻¹(confidence) multiplies each σ
    require_consistent = false   # true: an inconsistent filter makes every verdict inconclusive
    [ins_class]                  # 1σ of each error source, for the PREDICTED contributions
    gyro_drift = "0.01 deg/h"
    accel_bias = "50 ug"
    ...
    [loop]
    kind = "free"                # "free" | "designed" (omega0_fraction) | "gains" (K1/K2/K3)
    [criteria]
    gyro_drift = "0.01 deg/h"    # or a table: { limit = "0.01 deg/h" }
    radial_error_rate = { limit = "2 nmi/h", percentile = 95, min_time = "15 min" }
    [solution]                   # the kind of INS solution (estimate.solution)
    kind = "free"                # stated: "free" | "corrected" | "fused"; absent: judged
    min_duration = "15 min"      # the data test's thresholds (SolutionOptions)
    window = "1 min"
    bounded_rms_ratio = 3.0
    bounded_window_ratio = 5.0
    unaided_rms_ratio = 10.0
    unaided_growth_ratio = 2.0
    [vertical]                   # the INS's vertical channel, for the 3-D model
    model = "identify"           # "identify" | "loop" | "free" | "gnss_height" | "baro"
    k1_per_s = 0.0283            # stated loop gains (all three; model "loop"/"gnss_height")
    k2_per_s2 = 4.0e-4
    k3_per_s3 = 0.0
    baro_time_constant = "100 s" # model "loop" without gains: the third-order loop's τ

Every quantity is a string ``"<number> <unit>"`` (units in :mod:`report.quantity`); a bare
number, an unknown unit, a unit of the wrong dimension, or an unknown key is a
:class:`~report.errors.ConfigError` that names the file and the key.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from statistics import NormalDist
from typing import Any

from estimate import ModelSource, SolutionKind, SolutionOptions, Source, VerticalMode, choices
from report.errors import ConfigError
from report.quantity import Quantity, UnitError, quantity_of

DEFAULT_NAME = "default_criteria.toml"


@dataclass(frozen=True, slots=True)
class CriterionSpec:
    """What a criterion key means: its dimension, the estimates it judges, the report unit."""

    dimension: str
    estimates: tuple[str, ...]
    unit: str  # unit the report shows values in
    description: str
    #: the criterion judges an unaided INS's error sources or error growth: it does not apply
    #: to a solution that fuses the reference (SolutionKind.FUSED) and is then not_applicable
    assumes_unaided: bool = True


#: the criterion (and its one verdict) measured from the differences, not estimated: the
#: percentile of the horizontal radial position error growth (INS − reference) [m/s]
RADIAL_ERROR_RATE = "radial_error_rate"
#: criterion key -> meaning. Each named estimate gets its own verdict.
CRITERIA: dict[str, CriterionSpec] = {
    "gyro_drift": CriterionSpec(
        "angular_rate",
        (Source.GYRO_DRIFT_N, Source.GYRO_DRIFT_E),
        "deg/h",
        "horizontal gyro drift, nav-frame north/east components (flight mean)",
    ),
    "accel_bias": CriterionSpec(
        "acceleration",
        (Source.ACCEL_BIAS_N, Source.ACCEL_BIAS_E),
        "ug",
        "horizontal accelerometer bias, nav-frame north/east components",
    ),
    "tilt": CriterionSpec(
        "angle",
        (Source.TILT_N_FINAL, Source.TILT_E_FINAL),
        "arcsec",
        "tilt about north/east, last epoch",
    ),
    "heading_error": CriterionSpec(
        "angle",
        (Source.HEADING_ERROR_FINAL,),
        "arcmin",
        "heading error at the last epoch (3-D model)",
    ),
    "gyro_bias_body": CriterionSpec(
        "angular_rate",
        (Source.GYRO_BIAS_X, Source.GYRO_BIAS_Y, Source.GYRO_BIAS_Z),
        "deg/h",
        "gyro bias per body axis (3-D model)",
    ),
    "accel_bias_body": CriterionSpec(
        "acceleration",
        (Source.ACCEL_BIAS_X, Source.ACCEL_BIAS_Y, Source.ACCEL_BIAS_Z),
        "ug",
        "accelerometer bias per body axis (3-D model)",
    ),
    RADIAL_ERROR_RATE: CriterionSpec(
        "speed",
        (RADIAL_ERROR_RATE,),
        "nmi/h",
        "observed horizontal radial position error growth (INS − reference), percentile",
    ),
}

#: ins_class key (the single-channel model's sources, estimate.ModelSource) -> dimension
INS_CLASS_KEYS: dict[str, str] = {
    ModelSource.GYRO_DRIFT: "angular_rate",
    ModelSource.ACCEL_BIAS: "acceleration",
    ModelSource.RADIUS_ERROR: "length",
    ModelSource.GRAVITY_ERROR: "acceleration",
    ModelSource.GNSS_VEL_ERROR: "speed",
    ModelSource.GNSS_POS_ERROR: "length",
}

LOOP_KINDS = ("free", "designed", "gains")
#: the 3-D model's vertical channel (estimate.SmootherOptions.vertical, estimate.VerticalMode)
VERTICAL_MODELS: tuple[str, ...] = choices(VerticalMode)
VERTICAL_GAINS = ("k1_per_s", "k2_per_s2", "k3_per_s3")


@dataclass(frozen=True, slots=True)
class Criterion:
    """One acceptance criterion: ``|estimate| ≤ limit_si`` for each of ``spec.estimates``."""

    key: str
    limit_si: float
    given: str  # the limit as written, e.g. "0.01 deg/h"
    spec: CriterionSpec
    percentile: float = 95.0  # radial_error_rate only
    min_time_s: float = 900.0  # radial_error_rate only: ignore the first minutes


@dataclass(frozen=True, slots=True)
class LoopSpec:
    """The INS loop the predictions assume (MODEL.md §2): free inertial, designed or given."""

    kind: str = "free"
    omega0_fraction: float = 0.01
    K1_per_s: float = 0.0
    K2_per_m: float = 0.0
    K3_per_s: float = 0.0


@dataclass(frozen=True, slots=True)
class VerticalSpec:
    """The INS's vertical channel as the configuration states it (``[vertical]``).

    ``model``: one of :data:`VERTICAL_MODELS`, None when the file does not say (the
    estimator's default, identification, is used); ``gains``: (k1 [1/s], k2 [1/s²], k3 [1/s³])
    as the INS manufacturer states them, or None; ``baro_time_constant_s``: the third-order
    loop's τ [s] (``model = "loop"`` without gains), or None.
    """

    model: str | None = None
    gains: tuple[float, float, float] | None = None
    baro_time_constant_s: float | None = None


@dataclass(frozen=True, slots=True)
class Criteria:
    """A parsed configuration. ``sha256`` is of the file's bytes (traceability)."""

    path: str
    sha256: str
    name: str
    confidence: float
    k: float  # σ multiplier: Φ⁻¹(confidence)
    require_consistent: bool
    ins_sigmas_si: Mapping[str, float]  # model source -> 1σ in SI
    ins_given: Mapping[str, str]
    loop: LoopSpec
    criteria: tuple[Criterion, ...] = field(default_factory=tuple)
    #: the stated INS kind (``[solution] kind``, None: judged) and the data test's thresholds
    solution: SolutionOptions = field(default_factory=SolutionOptions)
    #: the INS's vertical channel (``[vertical]``), for the 3-D model
    vertical: VerticalSpec = field(default_factory=VerticalSpec)


def default_criteria_path() -> Path:
    """The packaged default file (a navigation-grade INS)."""
    return Path(__file__).with_name(DEFAULT_NAME)


def load_criteria(path: Path | str | None = None) -> Criteria:
    """Read and check a criteria file (``None``: the packaged default)."""
    p = Path(path) if path is not None else default_criteria_path()
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ConfigError(f"{p}: cannot read the criteria file ({err.strerror})") from err
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise ConfigError(f"{p}: not valid TOML ({err})") from err
    return parse_criteria(doc, str(p), hashlib.sha256(raw).hexdigest())


def _fail(path: str, key: str, why: str) -> ConfigError:
    return ConfigError(f"{path}: key '{key}': {why}")


def _quantity(path: str, key: str, value: Any, dimension: str) -> Quantity:
    try:
        return quantity_of(value, dimension)
    except UnitError as err:
        raise _fail(path, key, str(err)) from None


def _check_keys(path: str, where: str, table: Mapping[str, Any], allowed: set[str]) -> None:
    for k in table:
        if k not in allowed:
            name = f"{where}.{k}" if where else k
            raise _fail(path, name, f"unknown key; allowed here: {', '.join(sorted(allowed))}")


def _table(path: str, doc: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    t = doc.get(key, {})
    if not isinstance(t, dict):
        raise _fail(path, key, "expected a table")
    return t


def _number(path: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(path, key, f"expected a finite number, got {value!r}")
    return float(value)


def _criterion(path: str, key: str, value: Any) -> Criterion:
    spec = CRITERIA[key]
    name = f"criteria.{key}"
    if isinstance(value, str):
        q = _quantity(path, name, value, spec.dimension)
        return Criterion(key, q.si, q.given, spec)
    if not isinstance(value, dict):
        raise _fail(
            path,
            name,
            f"expected '<number> <unit>' (the unit is required) or a table with 'limit', "
            f"got {value!r}",
        )
    allowed = {"limit"} | ({"percentile", "min_time"} if key == RADIAL_ERROR_RATE else set())
    _check_keys(path, name, value, allowed)
    if "limit" not in value:
        raise _fail(path, f"{name}.limit", "missing")
    q = _quantity(path, f"{name}.limit", value["limit"], spec.dimension)
    percentile = _number(path, f"{name}.percentile", value.get("percentile", 95.0))
    if not 0.0 < percentile <= 100.0:
        raise _fail(path, f"{name}.percentile", f"must be in (0, 100], got {percentile}")
    min_time_s = 900.0
    if "min_time" in value:
        min_time_s = _quantity(path, f"{name}.min_time", value["min_time"], "time").si
    if q.si <= 0.0:
        raise _fail(path, f"{name}.limit", f"must be positive, got {q.given!r}")
    return Criterion(key, q.si, q.given, spec, percentile=percentile, min_time_s=min_time_s)


def _loop(path: str, t: Mapping[str, Any]) -> LoopSpec:
    _check_keys(path, "loop", t, {"kind", "omega0_fraction", "K1_per_s", "K2_per_m", "K3_per_s"})
    kind = t.get("kind", "free")
    if kind not in LOOP_KINDS:
        raise _fail(path, "loop.kind", f"{kind!r} is not one of {', '.join(LOOP_KINDS)}")
    frac = _number(path, "loop.omega0_fraction", t.get("omega0_fraction", 0.01))
    if frac <= 0.0:
        raise _fail(path, "loop.omega0_fraction", "must be positive")
    gains = {
        g: _number(path, f"loop.{g}", t.get(g, 0.0)) for g in ("K1_per_s", "K2_per_m", "K3_per_s")
    }
    if kind == "gains" and not all(g in t for g in gains):
        raise _fail(path, "loop", "kind = 'gains' needs K1_per_s, K2_per_m and K3_per_s")
    return LoopSpec(kind=kind, omega0_fraction=frac, **gains)


SOLUTION_RATIOS = (
    "bounded_rms_ratio",
    "bounded_window_ratio",
    "unaided_rms_ratio",
    "unaided_growth_ratio",
)


def _solution(path: str, t: Mapping[str, Any]) -> SolutionOptions:
    _check_keys(path, "solution", t, {"kind", "min_duration", "window", *SOLUTION_RATIOS})
    kind = t.get("kind")
    kinds = choices(SolutionKind)
    if kind is not None and kind not in kinds:
        raise _fail(path, "solution.kind", f"{kind!r} is not one of {', '.join(kinds)}")
    values: dict[str, float] = {}
    for key in SOLUTION_RATIOS:
        if key in t:
            values[key] = _number(path, f"solution.{key}", t[key])
            if values[key] <= 0.0:
                raise _fail(path, f"solution.{key}", "must be positive")
    for key, field_name in (("min_duration", "min_duration_s"), ("window", "window_s")):
        if key in t:
            values[field_name] = _quantity(path, f"solution.{key}", t[key], "time").si
            if values[field_name] <= 0.0:
                raise _fail(path, f"solution.{key}", "must be positive")
    stated_by = f"[solution] kind in {path}" if kind is not None else ""
    return SolutionOptions(stated=kind, stated_by=stated_by, **values)


def _vertical(path: str, t: Mapping[str, Any]) -> VerticalSpec:
    _check_keys(path, "vertical", t, {"model", "baro_time_constant", *VERTICAL_GAINS})
    model = t.get("model")
    if model is not None and model not in VERTICAL_MODELS:
        raise _fail(path, "vertical.model", f"{model!r} is not one of {', '.join(VERTICAL_MODELS)}")
    given = [g for g in VERTICAL_GAINS if g in t]
    gains: tuple[float, float, float] | None = None
    if given:
        if len(given) != len(VERTICAL_GAINS):
            raise _fail(path, "vertical", "gains need all of k1_per_s, k2_per_s2 and k3_per_s3")
        k1, k2, k3 = (_number(path, f"vertical.{g}", t[g]) for g in VERTICAL_GAINS)
        if min(k1, k2, k3) < 0.0:
            raise _fail(path, "vertical", "loop gains cannot be negative")
        gains = (k1, k2, k3)
        if model in (None, VerticalMode.IDENTIFY):
            model = VerticalMode.LOOP.value  # gains that are stated are used, not identified
        elif model in (VerticalMode.FREE, VerticalMode.BARO):
            raise _fail(path, "vertical", f"model = {model!r} takes no loop gains")
    tau = None
    if "baro_time_constant" in t:
        tau = _quantity(path, "vertical.baro_time_constant", t["baro_time_constant"], "time").si
        if tau <= 0.0:
            raise _fail(path, "vertical.baro_time_constant", "must be positive")
    return VerticalSpec(model=model, gains=gains, baro_time_constant_s=tau)


def parse_criteria(doc: Mapping[str, Any], path: str = "<criteria>", sha256: str = "") -> Criteria:
    """Check a parsed TOML document (see the module docstring) and convert it to SI."""
    _check_keys(
        path, "", doc, {"name", "decision", "ins_class", "loop", "criteria", "solution", "vertical"}
    )
    name = doc.get("name", "")
    if not isinstance(name, str):
        raise _fail(path, "name", "expected a string")
    decision = _table(path, doc, "decision")
    _check_keys(path, "decision", decision, {"confidence", "require_consistent"})
    confidence = _number(path, "decision.confidence", decision.get("confidence", 0.95))
    if not 0.5 <= confidence < 1.0:
        raise _fail(path, "decision.confidence", f"must be in [0.5, 1), got {confidence}")
    require = decision.get("require_consistent", False)
    if not isinstance(require, bool):
        raise _fail(path, "decision.require_consistent", "expected true or false")

    ins = _table(path, doc, "ins_class")
    _check_keys(path, "ins_class", ins, set(INS_CLASS_KEYS))
    sigmas: dict[str, float] = {}
    given: dict[str, str] = {}
    for key, dim in INS_CLASS_KEYS.items():
        if key in ins:
            q = _quantity(path, f"ins_class.{key}", ins[key], dim)
            if q.si < 0:
                raise _fail(path, f"ins_class.{key}", "a 1σ cannot be negative")
            sigmas[key], given[key] = q.si, q.given
    if not sigmas:
        raise _fail(path, "ins_class", "needs at least one error source's 1σ (e.g. gyro_drift)")

    crit_table = _table(path, doc, "criteria")
    _check_keys(path, "criteria", crit_table, set(CRITERIA))
    criteria = tuple(_criterion(path, key, value) for key, value in crit_table.items())
    for c in criteria:
        if c.limit_si <= 0.0:
            raise _fail(path, f"criteria.{c.key}", f"limit must be positive, got {c.given!r}")
    return Criteria(
        path=path,
        sha256=sha256,
        name=name,
        confidence=confidence,
        k=NormalDist().inv_cdf(confidence),
        require_consistent=require,
        ins_sigmas_si=sigmas,
        ins_given=given,
        loop=_loop(path, _table(path, doc, "loop")),
        criteria=criteria,
        solution=_solution(path, _table(path, doc, "solution")),
        vertical=_vertical(path, _table(path, doc, "vertical")),
    )
