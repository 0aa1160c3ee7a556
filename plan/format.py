"""The flight-plan file (TOML): where and how the aircraft will fly, the reference, the INS class.

Every quantity is a string ``"<number> <unit>"`` as in the criteria file (``report.criteria``;
units of ``report.quantity``), except counts and rates in Hz, which are numbers. Unknown keys,
missing units, wrong dimensions and bad values are errors naming the file and the key.

.. code-block:: toml

    name = "60-min straight north at 50° N"
    [start]
    latitude = "50 deg"        longitude = "30 deg"
    time_utc = "2026-06-15T08:00:00"
    heading = "0 deg"          altitude = "10600 m"     speed = "230 m/s"
    turn_rate = "1.5 deg/s"    # default for turns without rate or bank
    [reference]
    rate_hz = 5                sigma_horizontal = "0.5 m"
    sigma_vertical = "1 m"     sigma_velocity = "0.05 m/s"
    [ins_class]                # optional: overrides the criteria file's [ins_class]
    gyro_drift = "0.01 deg/h"  accel_bias = "50 ug"
    [[leg]]
    type = "straight"          heading = "0 deg"        duration = "60 min"

Leg types: ``straight`` (``duration``, optional ``heading``: a turn onto it first, the shorter
way), ``turn`` (``angle``, positive right; ``rate`` or ``bank``), ``climb`` (``altitude_change``
negative for a descent, ``duration``), ``racetrack`` (``laps``, ``leg``, ``direction`` right |
left, optional ``rate``/``bank``): per lap leg, 180°, leg, 180°; ``s_turns`` (``count``,
``angle``, ``leg``): +angle/2, then ``count`` reversals of ∓angle with ``leg`` between, and
back to the entry heading after a last ``leg``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from estimate import ModelSource
from plan.errors import PlanError
from report import UnitError, quantity_of
from sim import Segment

LEG_KEYS: dict[str, set[str]] = {
    "straight": {"duration", "heading"},
    "turn": {"angle", "rate", "bank"},
    "climb": {"altitude_change", "duration"},
    "racetrack": {"laps", "leg", "direction", "rate", "bank"},
    "s_turns": {"count", "angle", "leg", "rate", "bank"},
}
START_KEYS = {"latitude", "longitude", "time_utc", "heading", "altitude", "speed", "turn_rate"}
REFERENCE_KEYS = {"rate_hz", "sigma_horizontal", "sigma_vertical", "sigma_velocity"}
INS_CLASS_KEYS: dict[str, str] = {
    ModelSource.GYRO_DRIFT: "angular_rate",
    ModelSource.ACCEL_BIAS: "acceleration",
}
TOP_KEYS = {"name", "start", "reference", "ins_class", "leg"}
RAD_TO_DEG = 180.0 / math.pi


@dataclass(frozen=True, slots=True)
class Reference:
    """The reference receiver: output rate [Hz] and stated 1σ accuracies."""

    rate_hz: float = 5.0
    sigma_h_m: float = 0.5  # per horizontal axis
    sigma_v_m: float = 1.0
    sigma_vel_mps: float = 0.05  # per axis


@dataclass(frozen=True, slots=True)
class FlightPlan:
    """A parsed plan: start, pieces to fly (``sim.config.Segment``, relative), reference,
    INS-class overrides (criteria ``[ins_class]`` key → 1σ in SI)."""

    path: str
    name: str
    lat_deg: float = 50.0
    lon_deg: float = 30.0
    time_utc: str = "2026-06-15T08:00:00"
    heading_deg: float = 0.0
    alt_m: float = 10_600.0
    speed_mps: float = 230.0
    turn_rate_deg_s: float = 1.5
    reference: Reference = field(default_factory=Reference)
    ins_class_si: Mapping[str, float] = field(default_factory=dict)
    segments: tuple[Segment, ...] = ()


def _fail(path: str, key: str, why: str) -> PlanError:
    return PlanError(f"{path}: key '{key}': {why}")


def _check_keys(path: str, where: str, t: Mapping[str, Any], allowed: set[str]) -> None:
    for k in t:
        if k not in allowed:
            name = f"{where}.{k}" if where else k
            raise _fail(path, name, f"unknown key; allowed here: {', '.join(sorted(allowed))}")


def _si(path: str, key: str, value: Any, dimension: str) -> float:
    try:
        return quantity_of(value, dimension).si
    except UnitError as err:
        raise _fail(path, key, str(err)) from None


def _positive(path: str, key: str, x: float) -> float:
    if not (math.isfinite(x) and x > 0.0):
        raise _fail(path, key, f"must be positive, got {x:g} (SI)")
    return x


def _count(path: str, key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise _fail(path, key, f"expected a whole number ≥ 1, got {value!r}")
    return value


def _table(path: str, key: str, value: Any) -> Mapping[str, Any]:
    if not isinstance(value, dict):
        raise _fail(path, key, "expected a table")
    return value


def _turn_kw(path: str, where: str, leg: Mapping[str, Any]) -> tuple[float | None, float | None]:
    if "rate" in leg and "bank" in leg:
        raise _fail(path, f"{where}.bank", "give a turn's rate or its bank, not both")
    rate = bank = None
    if "rate" in leg:
        rate = _positive(
            path, f"{where}.rate", _si(path, f"{where}.rate", leg["rate"], "angular_rate")
        )
        rate *= RAD_TO_DEG
    if "bank" in leg:
        bank = _si(path, f"{where}.bank", leg["bank"], "angle") * RAD_TO_DEG
        if not 0.0 < bank < 60.0:
            raise _fail(path, f"{where}.bank", f"must be in (0, 60) deg, got {bank:g} deg")
    return rate, bank


def _wrap_deg(x: float) -> float:
    return (x + 180.0) % 360.0 - 180.0


def _leg(
    path: str, i: int, leg: Mapping[str, Any], heading_deg: float
) -> tuple[list[Segment], float]:
    """The pieces of leg ``i`` and the heading after it [deg]."""
    where = f"leg[{i}]"
    kind = leg.get("type")
    if kind not in LEG_KEYS:
        raise _fail(path, f"{where}.type", f"expected one of {', '.join(LEG_KEYS)}, got {kind!r}")
    _check_keys(path, where, leg, LEG_KEYS[kind] | {"type"})
    need = {
        "straight": ("duration",),
        "turn": ("angle",),
        "climb": ("altitude_change", "duration"),
        "racetrack": ("laps", "leg"),
        "s_turns": ("count", "angle", "leg"),
    }[kind]
    for k in need:
        if k not in leg:
            raise _fail(path, f"{where}.{k}", "missing")

    def dur(k: str) -> float:
        return _positive(path, f"{where}.{k}", _si(path, f"{where}.{k}", leg[k], "time"))

    out: list[Segment] = []
    if kind == "straight":
        if "heading" in leg:
            target = _si(path, f"{where}.heading", leg["heading"], "angle") * RAD_TO_DEG
            change = _wrap_deg(target - heading_deg)
            if abs(change) > 1e-9:
                out.append(Segment("turn", turn_deg=change))
                heading_deg += change
        out.append(Segment("straight", duration_s=dur("duration")))
        return out, heading_deg
    if kind == "climb":
        dh = _si(path, f"{where}.altitude_change", leg["altitude_change"], "length")
        return [Segment("climb", duration_s=dur("duration"), climb_m=dh)], heading_deg
    rate, bank = _turn_kw(path, where, leg)
    if kind == "turn":
        angle = _si(path, f"{where}.angle", leg["angle"], "angle") * RAD_TO_DEG
        if angle == 0.0 or abs(angle) > 720.0:
            raise _fail(
                path, f"{where}.angle", f"must be non-zero and within ±720 deg, got {angle:g}"
            )
        return [Segment("turn", turn_deg=angle, turn_rate_deg_s=rate, bank_deg=bank)], _wrap_deg(
            heading_deg + angle
        )
    leg_s = dur("leg")
    if kind == "racetrack":
        laps = _count(path, f"{where}.laps", leg["laps"])
        direction = leg.get("direction", "right")
        if direction not in ("right", "left"):
            raise _fail(path, f"{where}.direction", f"expected right or left, got {direction!r}")
        sign = 1.0 if direction == "right" else -1.0
        for _ in range(laps):
            for _ in range(2):
                out.append(Segment("straight", duration_s=leg_s))
                out.append(
                    Segment("turn", turn_deg=sign * 180.0, turn_rate_deg_s=rate, bank_deg=bank)
                )
        return out, heading_deg
    count = _count(path, f"{where}.count", leg["count"])
    angle = _si(path, f"{where}.angle", leg["angle"], "angle") * RAD_TO_DEG
    if not 0.0 < angle <= 180.0:
        raise _fail(path, f"{where}.angle", f"must be in (0, 180] deg, got {angle:g}")
    out.append(Segment("turn", turn_deg=angle / 2.0, turn_rate_deg_s=rate, bank_deg=bank))
    sign = -1.0
    for _ in range(count):
        out.append(Segment("straight", duration_s=leg_s))
        out.append(Segment("turn", turn_deg=sign * angle, turn_rate_deg_s=rate, bank_deg=bank))
        sign = -sign
    out.append(Segment("straight", duration_s=leg_s))
    out.append(Segment("turn", turn_deg=sign * angle / 2.0, turn_rate_deg_s=rate, bank_deg=bank))
    return out, heading_deg


def parse_plan(doc: Mapping[str, Any], path: str = "<plan>") -> FlightPlan:
    """Check and convert a parsed TOML document (see the module docstring)."""
    _check_keys(path, "", doc, TOP_KEYS)
    name = doc.get("name", Path(path).stem)
    if not isinstance(name, str):
        raise _fail(path, "name", f"expected a string, got {name!r}")
    start = _table(path, "start", doc.get("start", {}))
    _check_keys(path, "start", start, START_KEYS)
    kw: dict[str, Any] = {}
    for key, dim, attr, scale in (
        ("latitude", "angle", "lat_deg", RAD_TO_DEG),
        ("longitude", "angle", "lon_deg", RAD_TO_DEG),
        ("heading", "angle", "heading_deg", RAD_TO_DEG),
        ("altitude", "length", "alt_m", 1.0),
        ("speed", "speed", "speed_mps", 1.0),
        ("turn_rate", "angular_rate", "turn_rate_deg_s", RAD_TO_DEG),
    ):
        if key in start:
            kw[attr] = _si(path, f"start.{key}", start[key], dim) * scale
    if abs(kw.get("lat_deg", 50.0)) > 80.0:
        raise _fail(path, "start.latitude", "must be within ±80 deg (no polar navigation)")
    for key in ("speed", "turn_rate"):
        attr = "speed_mps" if key == "speed" else "turn_rate_deg_s"
        if attr in kw:
            _positive(path, f"start.{key}", kw[attr])
    if "time_utc" in start:
        if not isinstance(start["time_utc"], str):
            raise _fail(path, "start.time_utc", "expected an ISO time string")
        kw["time_utc"] = start["time_utc"]
    ref_t = _table(path, "reference", doc.get("reference", {}))
    _check_keys(path, "reference", ref_t, REFERENCE_KEYS)
    ref = Reference()
    rate = ref_t.get("rate_hz", ref.rate_hz)
    if isinstance(rate, bool) or not isinstance(rate, int | float) or not 0.0 < rate <= 100.0:
        raise _fail(path, "reference.rate_hz", f"expected a number in (0, 100] Hz, got {rate!r}")
    sig = {}
    for key, dim in (
        ("sigma_horizontal", "length"),
        ("sigma_vertical", "length"),
        ("sigma_velocity", "speed"),
    ):
        if key in ref_t:
            sig[key] = _positive(
                path, f"reference.{key}", _si(path, f"reference.{key}", ref_t[key], dim)
            )
    ref = Reference(
        float(rate),
        sig.get("sigma_horizontal", ref.sigma_h_m),
        sig.get("sigma_vertical", ref.sigma_v_m),
        sig.get("sigma_velocity", ref.sigma_vel_mps),
    )
    cls = _table(path, "ins_class", doc.get("ins_class", {}))
    _check_keys(path, "ins_class", cls, set(INS_CLASS_KEYS))
    ins_class = {
        k: _positive(path, f"ins_class.{k}", _si(path, f"ins_class.{k}", v, INS_CLASS_KEYS[k]))
        for k, v in cls.items()
    }
    legs = doc.get("leg")
    if not isinstance(legs, list) or not legs:
        raise _fail(path, "leg", "the plan needs at least one [[leg]]")
    heading = kw.get("heading_deg", 0.0)
    segments: list[Segment] = []
    for i, leg in enumerate(legs):
        pieces, heading = _leg(path, i, _table(path, f"leg[{i}]", leg), heading)
        segments += pieces
    return FlightPlan(
        path, name, reference=ref, ins_class_si=ins_class, segments=tuple(segments), **kw
    )


def load_plan(path: Path | str) -> FlightPlan:
    """Read and check a plan file."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise PlanError(f"{p}: cannot read the plan file ({err.strerror})") from err
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise PlanError(f"{p}: not valid TOML ({err})") from err
    return parse_plan(doc, str(p))
