"""report — rank observed error contributions against the sensitivity predictions, judge
acceptance criteria, and write HTML/PDF/JSON reports. Imports ``estimate``, ``align``, ``ingest``.

Public face: :func:`load_criteria` (TOML with units → :class:`Criteria`), :func:`build_report`
(stages' results → :class:`Report`), :func:`write_outputs` (Report → ``report.html``,
``report.pdf``, ``report.json``, ``estimate.parquet``, written atomically),
:func:`report_dict` (the report.json content), :func:`rank_contributions`, :func:`judge`.
"""

from typing import TYPE_CHECKING

from ingest.lazy import lazy_face

if TYPE_CHECKING:
    from report.atomic import atomic_write_bytes, atomic_write_dir
    from report.build import InputFile, Report, ReportWarning, build_report, inputs_from_sources
    from report.criteria import Criteria, Criterion, default_criteria_path, load_criteria
    from report.errors import ConfigError, ReportError
    from report.jsonout import SCHEMA, report_dict
    from report.outputs import render_outputs, write_outputs
    from report.ranking import Contribution, Ranking, rank_contributions
    from report.verdicts import (
        EXIT_CODES,
        NOT_APPLICABLE,
        Verdict,
        evaluate,
        judge,
        overall,
        overall_reason,
    )

#: public name -> the module that defines it (imported on first use: ingest.lazy)
_WHERE = {
    "atomic_write_bytes": "report.atomic",
    "atomic_write_dir": "report.atomic",
    "InputFile": "report.build",
    "Report": "report.build",
    "ReportWarning": "report.build",
    "build_report": "report.build",
    "inputs_from_sources": "report.build",
    "Criteria": "report.criteria",
    "Criterion": "report.criteria",
    "default_criteria_path": "report.criteria",
    "load_criteria": "report.criteria",
    "ConfigError": "report.errors",
    "ReportError": "report.errors",
    "SCHEMA": "report.jsonout",
    "report_dict": "report.jsonout",
    "render_outputs": "report.outputs",
    "write_outputs": "report.outputs",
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
}
__getattr__, __dir__ = lazy_face("report", _WHERE, globals())

__all__ = [
    "EXIT_CODES",
    "NOT_APPLICABLE",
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
    "Verdict",
    "atomic_write_bytes",
    "atomic_write_dir",
    "build_report",
    "default_criteria_path",
    "evaluate",
    "inputs_from_sources",
    "judge",
    "load_criteria",
    "overall",
    "overall_reason",
    "rank_contributions",
    "render_outputs",
    "report_dict",
    "write_outputs",
]
