"""Check one section of the run configuration against its :mod:`navcert.config.schema` keys.

:func:`parse_section` turns a TOML table into dataclass field values in SI (raising a
:class:`~report.errors.ConfigError` that names the file and the key); :func:`render_section`
turns the fields back into the file's units, rounded to 12 significant digits so that a
value read and written again is the same number (the canonical form the hash is taken of).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from typing import Any

from navcert.config.schema import Key
from report import ConfigError

#: significant digits of a rendered number (enough for every float the file can state)
DIGITS = 12


def fail(path: str, key: str, why: str) -> ConfigError:
    """The error every configuration check raises: ``<file>: key '<section.key>': <why>``."""
    return ConfigError(f"{path}: key '{key}': {why}")


def check_keys(path: str, section: str, table: Mapping[str, Any], keys: tuple[Key, ...]) -> None:
    """Raise for the first key of ``table`` that ``keys`` does not list, naming the nearest."""
    allowed = [k.key for k in keys]
    for name in table:
        if name in allowed:
            continue
        near = difflib.get_close_matches(name, allowed, n=1, cutoff=0.6)
        hint = f"; did you mean '{near[0]}' (the unit is part of the name)?" if near else ""
        raise fail(
            path, f"{section}.{name}", f"unknown key{hint} allowed here: {', '.join(allowed)}"
        )


def _number(path: str, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise fail(path, where, f"expected a finite number, got {value!r}")
    return float(value)


def _bounded(path: str, where: str, key: Key, x: float) -> float:
    if key.positive and not x > 0.0:
        raise fail(path, where, f"must be positive, got {x:g}")
    if key.minimum is not None and x < key.minimum:
        raise fail(path, where, f"must be at least {key.minimum:g}, got {x:g}")
    return x


def parse_value(path: str, section: str, key: Key, value: Any) -> Any:
    """One TOML value → the field's value (SI for numbers)."""
    where = f"{section}.{key.key}"
    if value is None and key.optional:  # (a JSON document's null: the key is absent)
        return None
    if key.kind == "bool":
        if not isinstance(value, bool):
            raise fail(path, where, f"expected true or false, got {value!r}")
        return value
    if key.kind == "str":
        if value not in key.choices:
            raise fail(path, where, f"{value!r} is not one of {', '.join(key.choices)}")
        return str(value)
    if key.kind == "names":
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise fail(path, where, f"expected a list of names, got {value!r}")
        return tuple(value) or None
    if key.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail(path, where, f"expected an integer, got {value!r}")
        return int(_bounded(path, where, key, float(value)))
    if key.kind == "vec3":
        if not isinstance(value, list) or len(value) != 3:
            raise fail(path, where, f"expected three numbers [x, y, z], got {value!r}")
        xyz = [key.to_si(_number(path, where, v)) for v in value]
        return (xyz[0], xyz[1], xyz[2])
    return key.to_si(_bounded(path, where, key, _number(path, where, value)))


def parse_section(
    path: str, section: str, table: Mapping[str, Any], keys: tuple[Key, ...]
) -> dict[str, Any]:
    """The field values a TOML table sets (only the keys it has), checked and in SI."""
    check_keys(path, section, table, keys)
    by_name = {k.key: k for k in keys}
    return {by_name[n].field: parse_value(path, section, by_name[n], v) for n, v in table.items()}


def rounded(x: float) -> float | int:
    """``x`` to :data:`DIGITS` significant digits (an integral value as an int)."""
    r = float(f"{x:.{DIGITS}g}")
    return int(r) if r.is_integer() and abs(r) < 1e15 else r


def render_value(key: Key, value: Any) -> Any:
    """A field's value in the file's unit (None stays None: the key is absent)."""
    if value is None:
        return [] if key.kind == "names" else None
    if key.kind in ("bool", "str", "int"):
        return value
    if key.kind == "names":
        return list(value)
    if key.kind == "vec3":
        return [float(rounded(key.from_si(float(v)))) for v in value]
    return rounded(key.from_si(float(value)))


def render_section(obj: Any, keys: tuple[Key, ...], extra: Mapping[str, Any]) -> dict[str, Any]:
    """Every key of a section from the dataclass ``obj`` (fields it lacks from ``extra``)."""
    out: dict[str, Any] = {}
    for k in keys:
        value = extra[k.field] if k.field in extra else getattr(obj, k.field)
        out[k.key] = render_value(k, value)
    return out
