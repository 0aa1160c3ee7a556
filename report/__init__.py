"""report — rank observed error contributions against the sensitivity predictions, judge
acceptance criteria, and write HTML/PDF/JSON reports. Imports ``estimate``, ``align``, ``ingest``.
"""

from report.errors import ConfigError, ReportError

__all__ = ["ConfigError", "ReportError"]
