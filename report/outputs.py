"""Write a :class:`~report.build.Report` as its output directory, all files or none.

``report.json`` (:mod:`report.jsonout`), ``report.html`` (:mod:`report.html`), ``report.pdf``
(:mod:`report.pdf`, optional) and ``estimate.parquet`` (the headline model's smoothed states:
``t_gps_s``, ``tilt_n_rad``, ``sigma_tilt_n_rad`` … one row per epoch).
"""

from __future__ import annotations

import io
from pathlib import Path

from report.atomic import atomic_write_dir
from report.build import Report
from report.errors import ReportError
from report.html import page_template, render_html
from report.jsonout import report_json_bytes
from report.plots import render_plots

#: columns estimate.parquet must have (a contract)
PARQUET_REQUIRED = ("t_gps_s", "tilt_n_rad", "tilt_e_rad", "sigma_tilt_n_rad", "sigma_tilt_e_rad")


def estimate_parquet_bytes(r: Report) -> bytes:
    """The headline model's smoothed states as Parquet bytes."""
    states = r.estimate.states
    missing = [c for c in PARQUET_REQUIRED if c not in states.columns]
    if missing:
        raise ReportError(
            f"the {r.model} model's states lack {', '.join(missing)}: cannot write estimate.parquet"
        )
    buf = io.BytesIO()
    # no dictionary encoding: the columns are floats that rarely repeat, and trying it costs
    # ~6x the time of the write (a 3-hour flight: 0.19 → 0.03 s) for a larger file
    states.reset_index(drop=True).to_parquet(buf, index=False, use_dictionary=False)
    return buf.getvalue()


def render_outputs(r: Report, *, pdf: bool = True) -> dict[str, bytes]:
    """Every output file's name and content, rendered in memory (the JSON and Parquet while
    the figures' child draws its share)."""
    files: dict[str, bytes] = {}

    def meanwhile() -> None:
        files["report.json"] = report_json_bytes(r)
        files["estimate.parquet"] = estimate_parquet_bytes(r)

    plots = render_plots(r, while_drawing=meanwhile)
    files["report.html"] = render_html(r, plots).encode("utf-8")
    if pdf:
        from report.pdf import render_pdf  # reportlab is imported only when a PDF is asked for

        files["report.pdf"] = render_pdf(r, plots)
    return files


def preload(pdf: bool = True) -> None:
    """Import what :func:`write_outputs` imports on first use (reportlab only with ``pdf``)
    and load the page's template (from jinja2's bytecode cache, or compiled:
    :func:`report.html.page_template`), so that writing pays none of it; the pipeline calls it
    while a forked child reads the log."""
    import pyarrow.parquet  # noqa: F401  (pandas imports it on the first to_parquet)

    page_template()

    if pdf:
        import report.pdf  # noqa: F401


def write_outputs(r: Report, out_dir: Path | str, *, pdf: bool = True) -> list[Path]:
    """Render and write the outputs into ``out_dir`` atomically; returns the paths written."""
    return atomic_write_dir(out_dir, render_outputs(r, pdf=pdf))
