"""``report.html``: one self-contained page (inline CSS, PNG figures as base64 data URIs, no script,
no external resource), rendered by jinja2 with autoescaping so that every string that came
from a log (file names, topic names, warning texts) is HTML-escaped.
"""

from __future__ import annotations

import base64
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import jinja2

from navbase.units import RAD_TO_ARCSEC
from report.build import Report
from report.plots import Plot
from report.sections import (
    OBSERVABILITY_HEADER,
    fit_rows,
    observability_rows,
    solution_rows,
    vertical_rows,
)

TEMPLATE = "report.html.j2"


@dataclass(frozen=True, slots=True)
class _ShownPlot:
    id: str
    title: str
    caption: str
    png_b64: str


def num(x: float | None, digits: int = 4) -> str:
    """A number for people: ``digits`` significant figures, "—" when missing or not finite."""
    if x is None:
        return "—"
    x = float(x)
    if not math.isfinite(x):
        return "—"
    return f"{x:.{digits}g}"


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        autoescape=True, undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True
    )


@functools.cache
def page_template() -> jinja2.Template:
    """The page's template, compiled once per process (~0.1 s: ``report.preload`` compiles it
    while the log is read, so that a report does not wait for it)."""
    text = Path(__file__).with_name(TEMPLATE).read_text(encoding="utf-8")
    return _environment().from_string(text)


def render_html(r: Report, plots: Sequence[Plot]) -> str:
    """The report page as a string (UTF-8 when written)."""
    template = page_template()
    shown = [
        _ShownPlot(p.id, p.title, p.caption, base64.b64encode(p.png).decode("ascii")) for p in plots
    ]
    title_input = Path(r.inputs[0].path).name if r.inputs else "flight"
    return template.render(
        r=r,
        plots=shown,
        num=num,
        title_input=title_input,
        contrib_tables=[
            ("Position error", r.ranking.position, "m", 1.0),
            ("Tilt", r.ranking.tilt, "arcsec", RAD_TO_ARCSEC),
        ],
        solution_rows=solution_rows(r.solution),
        fit_rows=fit_rows(r.fit, r.fit_source) if r.fit is not None else [],
        vertical_rows=vertical_rows(r.vertical),
        observability_header=OBSERVABILITY_HEADER,
        observability_rows=observability_rows(r.observability, verdict_results(r)),
    )


def verdict_results(r: Report) -> dict[str, str]:
    """Estimate name → the results of the verdicts on it ("inconclusive", "pass, fail" …)."""
    out: dict[str, list[str]] = {}
    for v in r.verdicts:
        out.setdefault(v.criterion, []).append(v.result)
    return {k: ", ".join(v) for k, v in out.items()}
