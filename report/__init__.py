"""report — rank observed error contributions against the sensitivity predictions, judge
acceptance criteria, and write HTML/PDF/JSON reports. Imports ``estimate``, ``align``, ``ingest``.

Public face: :func:`load_criteria` (TOML with units → :class:`Criteria`), :func:`build_report`
(stages' results → :class:`Report`), :func:`write_outputs` (Report → ``report.html``,
``report.pdf``, ``report.json``, ``estimate.parquet``, written atomically; :func:`preload`
imports what writing needs ahead of it),
:func:`report_dict` (the report.json content), :func:`rank_contributions`, :func:`judge`;
what ``navcert plan`` and the configuration share with the report: estimates in report units
(:func:`shown`), the observability table's rows (:func:`observability_rows`,
:func:`observability_json`), quantities with units (:func:`quantity_of`, :func:`to_unit`) and
the criteria file's vocabulary (:data:`INS_CLASS_KEYS`, :data:`RADIAL_ERROR_RATE`,
:func:`parse_criteria`).
"""

from typing import TYPE_CHECKING

from navbase.lazy import lazy_face

if TYPE_CHECKING:
    from report.atomic import atomic_write_bytes, atomic_write_dir
    from report.build import (
        InputFile,
        Report,
        ReportWarning,
        ShownEstimate,
        build_report,
        inputs_from_sources,
        shown,
    )
    from report.criteria import (
        INS_CLASS_KEYS,
        RADIAL_ERROR_RATE,
        Criteria,
        Criterion,
        VerticalSpec,
        default_criteria_path,
        load_criteria,
        parse_criteria,
    )
    from report.errors import ConfigError, ReportError
    from report.jsonout import SCHEMA, observability_json, report_dict, report_json_bytes
    from report.outputs import preload, render_outputs, write_outputs
    from report.quantity import UnitError, quantity_of, to_unit
    from report.ranking import Contribution, Ranking, rank_contributions
    from report.sections import OBSERVABILITY_HEADER, observability_rows
    from report.verdicts import (
        EXIT_CODES,
        NOT_APPLICABLE,
        Verdict,
        evaluate,
        judge,
        overall,
        overall_reason,
    )

#: public name -> the module that defines it (imported on first use: navbase.lazy)
_WHERE = {
    # the report and its outputs
    "InputFile": "report.build",
    "Report": "report.build",
    "ReportWarning": "report.build",
    "ShownEstimate": "report.build",
    "build_report": "report.build",
    "inputs_from_sources": "report.build",
    "shown": "report.build",
    "SCHEMA": "report.jsonout",
    "observability_json": "report.jsonout",
    "report_dict": "report.jsonout",
    "report_json_bytes": "report.jsonout",
    "render_outputs": "report.outputs",
    "write_outputs": "report.outputs",
    "preload": "report.outputs",
    "atomic_write_bytes": "report.atomic",
    "atomic_write_dir": "report.atomic",
    "OBSERVABILITY_HEADER": "report.sections",
    "observability_rows": "report.sections",
    # criteria, ranking and verdicts
    "INS_CLASS_KEYS": "report.criteria",
    "RADIAL_ERROR_RATE": "report.criteria",
    "Criteria": "report.criteria",
    "Criterion": "report.criteria",
    "VerticalSpec": "report.criteria",
    "default_criteria_path": "report.criteria",
    "load_criteria": "report.criteria",
    "parse_criteria": "report.criteria",
    "Contribution": "report.ranking",
    "Ranking": "report.ranking",
    "rank_contributions": "report.ranking",
    "EXIT_CODES": "report.verdicts",
    "NOT_APPLICABLE": "report.verdicts",
    "Verdict": "report.verdicts",
    "evaluate": "report.verdicts",
    "judge": "report.verdicts",
    "overall": "report.verdicts",
    "overall_reason": "report.verdicts",
    "UnitError": "report.quantity",
    "quantity_of": "report.quantity",
    "to_unit": "report.quantity",
    "ConfigError": "report.errors",
    "ReportError": "report.errors",
}
__getattr__, __dir__ = lazy_face("report", _WHERE, globals())

__all__ = [
    "EXIT_CODES",
    "INS_CLASS_KEYS",
    "NOT_APPLICABLE",
    "OBSERVABILITY_HEADER",
    "RADIAL_ERROR_RATE",
    "SCHEMA",
    "ConfigError",
    "Contribution",
    "Criteria",
    "Criterion",
    "InputFile",
    "Ranking",
    "Report",
    "ReportError",
    "ReportWarning",
    "ShownEstimate",
    "UnitError",
    "Verdict",
    "VerticalSpec",
    "atomic_write_bytes",
    "atomic_write_dir",
    "build_report",
    "default_criteria_path",
    "evaluate",
    "inputs_from_sources",
    "judge",
    "load_criteria",
    "observability_json",
    "observability_rows",
    "overall",
    "overall_reason",
    "parse_criteria",
    "preload",
    "quantity_of",
    "rank_contributions",
    "render_outputs",
    "report_dict",
    "report_json_bytes",
    "shown",
    "to_unit",
    "write_outputs",
]
