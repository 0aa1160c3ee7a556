"""The criteria file's sections of a resolved run configuration, in the file's own form.

:func:`criteria_document` writes a parsed :class:`~report.criteria.Criteria` back as the
TOML tables it came from (``name``, ``[decision]``, ``[ins_class]``, ``[loop]``,
``[criteria]``, ``[solution]``, ``[vertical]``), every quantity normalised to one unit per
dimension (``"15 min"`` and ``"900 s"`` give the same document, hence the same hash) and the
vertical channel as the estimator will use it. Read back with
:func:`report.criteria.parse_criteria`, the document gives the same criteria.
"""

from __future__ import annotations

from typing import Any

from estimate import SmootherOptions
from navcert.config.values import rounded
from report import INS_CLASS_KEYS, RADIAL_ERROR_RATE, Criteria, to_unit

#: dimension -> the unit a normalised quantity is written in
UNIT_OF: dict[str, str] = {
    "angle": "arcsec",
    "angular_rate": "deg/h",
    "acceleration": "ug",
    "length": "m",
    "speed": "m/s",
    "time": "s",
}


def quantity(value_si: float, unit: str) -> str:
    """An SI value as the file's ``"<number> <unit>"`` string, 12 significant digits."""
    return f"{rounded(to_unit(value_si, unit))} {unit}"


def criteria_document(c: Criteria, estimator: SmootherOptions) -> dict[str, Any]:
    """The criteria sections of ``c`` as TOML tables; ``[vertical]`` from ``estimator``."""
    crit: dict[str, Any] = {}
    for cr in c.criteria:
        limit = quantity(cr.limit_si, cr.spec.unit)
        if cr.key == RADIAL_ERROR_RATE:
            crit[cr.key] = {
                "limit": limit,
                "percentile": rounded(cr.percentile),
                "min_time": quantity(cr.min_time_s, "s"),
            }
        else:
            crit[cr.key] = limit
    sol = c.solution
    solution: dict[str, Any] = {} if sol.stated is None else {"kind": sol.stated}
    solution |= {
        "min_duration": quantity(sol.min_duration_s, "s"),
        "window": quantity(sol.window_s, "s"),
        "bounded_rms_ratio": rounded(sol.bounded_rms_ratio),
        "bounded_window_ratio": rounded(sol.bounded_window_ratio),
        "unaided_rms_ratio": rounded(sol.unaided_rms_ratio),
        "unaided_growth_ratio": rounded(sol.unaided_growth_ratio),
    }
    vertical: dict[str, Any] = {"model": str(estimator.vertical)}  # plain strings: a file's form
    if estimator.vertical_gains is not None:
        k1, k2, k3 = estimator.vertical_gains
        vertical |= {"k1_per_s": rounded(k1), "k2_per_s2": rounded(k2), "k3_per_s3": rounded(k3)}
    if estimator.baro_time_constant_s is not None:
        vertical["baro_time_constant"] = quantity(estimator.baro_time_constant_s, "s")
    loop = c.loop
    return {
        "name": c.name,
        "decision": {"confidence": c.confidence, "require_consistent": c.require_consistent},
        "ins_class": {
            str(key): quantity(c.ins_sigmas_si[key], UNIT_OF[dim])
            for key, dim in INS_CLASS_KEYS.items()
            if key in c.ins_sigmas_si
        },
        "loop": {
            "kind": loop.kind,
            "omega0_fraction": rounded(loop.omega0_fraction),
            "K1_per_s": rounded(loop.K1_per_s),
            "K2_per_m": rounded(loop.K2_per_m),
            "K3_per_s": rounded(loop.K3_per_s),
        },
        "criteria": crit,
        "solution": solution,
        "vertical": vertical,
    }
