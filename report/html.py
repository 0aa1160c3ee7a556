"""``report.html``: one self-contained page (inline CSS, PNG figures as base64 data URIs, no script,
no external resource), rendered by jinja2 with autoescaping so that every string that came
from a log (file names, topic names, warning texts) is HTML-escaped.
"""

from __future__ import annotations

import base64
import functools
import hashlib
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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
#: the folder of compiled page templates kept between runs (see :func:`_bytecode_cache`)
TEMPLATE_CACHE_ENV = "NAVCERT_TEMPLATE_CACHE"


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


#: the environment's options (a compiled template is only valid for the options it was compiled
#: with: they name its files in the bytecode cache)
_OPTIONS: dict[str, Any] = {
    "autoescape": True,
    "undefined": jinja2.StrictUndefined,
    "trim_blocks": True,
    "lstrip_blocks": True,
}


def _environment(cache: jinja2.BytecodeCache | None) -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(Path(__file__).parent), bytecode_cache=cache, **_OPTIONS
    )


def _bytecode_cache() -> jinja2.BytecodeCache | None:
    """jinja2's own cache of compiled templates (``FileSystemBytecodeCache``): in the folder
    :data:`TEMPLATE_CACHE_ENV` names (set but empty: no cache; its files are code the report
    runs, so it must be writable by the user alone), else jinja2's per-user folder in the
    temporary directory (created private, refused when it is not). Its files are named by
    jinja2's version and these options, and checked against the template's source checksum, so
    an edited template or a changed environment is compiled again. None where it cannot be
    used."""
    folder = os.environ.get(TEMPLATE_CACHE_ENV)
    if folder == "":
        return None
    key = hashlib.sha256(f"{jinja2.__version__} {_OPTIONS}".encode()).hexdigest()[:16]
    try:
        return jinja2.FileSystemBytecodeCache(folder, pattern=f"navcert-{key}-%s.cache")
    except (OSError, RuntimeError):  # no private folder to be had: compiled every time
        return None


@functools.cache
def page_template() -> jinja2.Template:
    """The page's template, once per process (``report.preload`` loads it while the log is
    read, so that a report does not wait for it): from jinja2's bytecode cache
    (:func:`_bytecode_cache`; ~2 ms), else compiled (~50 ms) and stored there. A cache that
    cannot be read or written is passed over: the template is then compiled here."""
    cache = _bytecode_cache()
    if cache is not None:
        try:
            return _environment(cache).get_template(TEMPLATE)
        except jinja2.TemplateError:
            raise
        except Exception:  # (a damaged or unwritable cache file)
            pass
    return _environment(None).get_template(TEMPLATE)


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
