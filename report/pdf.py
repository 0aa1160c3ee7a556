"""``report.pdf``: the HTML report's content, printable (reportlab platypus, A4).

Page 1 holds the overall result, the verdicts and the estimates; then the contributions and
evidence; then one figure per page half; last the flight, traceability and warnings.
Every string is XML-escaped before reportlab's paragraph markup sees it.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import Any
from xml.sax.saxutils import escape

from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle, getSampleStyleSheet
from reportlab.lib.units import cm
from reportlab.platypus import (
    Image,
    KeepTogether,
    PageBreak,
    Paragraph,
    SimpleDocTemplate,
    Spacer,
    Table,
    TableStyle,
)

from navbase.units import RAD_TO_ARCSEC
from report.build import Report
from report.html import num, verdict_results
from report.plots import Plot
from report.sections import (
    OBSERVABILITY_HEADER,
    Rows,
    fit_rows,
    observability_rows,
    solution_rows,
    vertical_rows,
)

RESULT_COLOURS = {
    "pass": "#2e7d32",
    "fail": "#c62828",
    "inconclusive": "#ef6c00",
    "not_applicable": "#546e7a",
}
WIDTH = A4[0] - 3.6 * cm


def _p(text: str, style: ParagraphStyle) -> Paragraph:
    return Paragraph(escape(text), style)


def _table(
    rows: Sequence[Sequence[str]], small: ParagraphStyle, widths: Sequence[float] | None = None
) -> Table:
    data = [[_p(str(c), small) for c in row] for row in rows]
    t = Table(data, colWidths=widths, repeatRows=1)
    t.setStyle(
        TableStyle(
            [
                ("GRID", (0, 0), (-1, -1), 0.4, colors.grey),
                ("BACKGROUND", (0, 0), (-1, 0), colors.HexColor("#eeeeee")),
                ("VALIGN", (0, 0), (-1, -1), "TOP"),
            ]
        )
    )
    return t


def _contrib_rows(items: Sequence[Any], scale: float) -> list[list[str]]:
    rows = [["source", "predicted", "rank", "observed", "σ", "rank", "from"]]
    for c in items:
        rows.append(
            [
                c.source,
                num(c.predicted * scale),
                str(c.rank_predicted),
                num(None if c.observed is None else c.observed * scale),
                num(None if c.observed_sigma is None else c.observed_sigma * scale),
                "—" if c.rank_observed is None else str(c.rank_observed),
                c.observed_from or "not estimated",
            ]
        )
    return rows


def _kv(title: str, rows: Rows, h: ParagraphStyle, small: ParagraphStyle) -> list[Any]:
    """A heading and a two-column table of (label, text) rows; nothing when there are none."""
    if not rows:
        return []
    return [
        Paragraph(escape(title), h),
        _table([["", ""], *rows], small, [5.0 * cm, WIDTH - 5 * cm]),
    ]


def render_pdf(r: Report, plots: Sequence[Plot]) -> bytes:
    """The printable report as PDF bytes."""
    ss = getSampleStyleSheet()
    body, h1, h2 = ss["BodyText"], ss["Title"], ss["Heading2"]
    small = ParagraphStyle("small", parent=body, fontSize=7.5, leading=9)
    colour = RESULT_COLOURS.get(r.overall, "#000000")
    story: list[Any] = [
        Paragraph("INS acceptance report", h1),
        Paragraph(
            f'Overall: <font color="{colour}"><b>{escape(r.overall.upper())}</b></font>',
            ss["Heading1"],
        ),
        _p(
            f"navcert {r.navcert_version} · created {r.created_utc} · criteria "
            f"“{r.criteria.name}” · headline model {r.model} ({r.headline_reason})",
            body,
        ),
        _p(r.overall_reason, body),
        Spacer(1, 0.3 * cm),
        *_kv("INS solution", solution_rows(r.solution), h2, small),
        Paragraph("Verdicts", h2),
        _p(
            f"Pass when |value| + kσ ≤ limit, fail when |value| − kσ > limit, otherwise "
            f"inconclusive; k = {num(r.criteria.k)} "
            f"(one-sided {num(r.criteria.confidence * 100, 3)} %). σ is the stated σ × the "
            "model fit's scale max(1, √variance factor). Not applicable: the criterion assumes "
            "an unaided INS and the solution is fused.",
            small,
        ),
        _table(
            [["criterion", "value", "σ", "σ stated", "limit", "unit", "result", "evidence"]]
            + [
                [
                    v.criterion,
                    num(v.value),
                    num(v.sigma),
                    num(v.sigma_stated)
                    + (f" ×{num(v.sigma_scale, 3)}" if v.sigma_scale > 1 else ""),
                    num(v.limit),
                    v.unit,
                    v.result.upper().replace("_", " "),
                    v.reason,
                ]
                for v in r.verdicts
            ],
            small,
            [
                2.6 * cm,
                1.5 * cm,
                1.3 * cm,
                1.6 * cm,
                1.3 * cm,
                1.1 * cm,
                1.9 * cm,
                WIDTH - 11.3 * cm,
            ],
        ),
        Paragraph(f"Estimates ({r.model} model)", h2),
        _table(
            [["quantity", "value", "σ", "unit", "observability"]]
            + [
                [n, num(e.value), num(e.sigma), e.unit, num(e.observability, 3)]
                for n, e in r.estimates.items()
            ],
            small,
        ),
    ]
    if r.derived:
        story += [
            _p("Combinations the data determine:", small),
            _table(
                [["quantity", "value", "σ", "unit", "description"]]
                + [
                    [n, num(e.value), num(e.sigma), e.unit, e.description]
                    for n, e in r.derived.items()
                ],
                small,
            ),
        ]
    if r.residual_rms:
        rms = ", ".join(f"{k} = {num(v)}" for k, v in r.residual_rms.items())
        story.append(_p(f"Residual RMS after the fit: {rms}", small))
    for model, ests in r.other_models.items():
        story += [
            Paragraph(f"{model} model (beside the headline)", ss["Heading3"]),
            _table(
                [["quantity", "value", "σ", "unit"]]
                + [[n, num(e.value), num(e.sigma), e.unit] for n, e in ests.items()],
                small,
            ),
        ]
    story += [
        PageBreak(),
        Paragraph("Error-source contributions: predicted vs observed", h2),
        _p(r.ranking.statement, body),
        Paragraph("Position error [m]", ss["Heading3"]),
        _table(_contrib_rows(r.ranking.position, 1.0), small),
        Paragraph("Tilt [arcsec]", ss["Heading3"]),
        _table(_contrib_rows(r.ranking.tilt, RAD_TO_ARCSEC), small),
        Paragraph("Evidence", h2),
        *_kv(
            "Does the error model fit the flight?",
            fit_rows(r.fit, r.fit_source) if r.fit else [],
            ss["Heading3"],
            small,
        ),
        *_kv("Vertical channel model", vertical_rows(r.vertical), ss["Heading3"], small),
        _p(
            f"Mean NIS {num(r.consistency.nis_mean)} over {r.consistency.n_updates} updates "
            f"({r.consistency.dof} components); 95 % band [{num(r.consistency.lower)}, "
            f"{num(r.consistency.upper)}] → {r.consistency.verdict}; "
            f"{r.consistency.outliers_rejected} outliers rejected.",
            body,
        ),
    ]
    if r.confounds:
        story.append(
            _table(
                [["confounded", "with", "correlation", "why"]]
                + [[c.a, c.b, num(c.correlation, 3), c.explanation] for c in r.confounds],
                small,
            )
        )
    if r.observability:
        story += [
            Paragraph("Observability: why a verdict is inconclusive", ss["Heading3"]),
            _table(
                [list(OBSERVABILITY_HEADER)]
                + [list(x) for x in observability_rows(r.observability, verdict_results(r))],
                small,
                widths=[2.6 * cm, 2.0 * cm, 2.2 * cm, 4.2 * cm, 6.0 * cm],
            ),
        ]
    story += [PageBreak(), Paragraph("Figures", h2)]
    for p in plots:
        img = Image(io.BytesIO(p.png))
        img._restrictSize(WIDTH, 11.5 * cm)
        story.append(KeepTogether([_p(p.title, ss["Heading3"]), img, _p(p.caption, small)]))
    story += [
        PageBreak(),
        Paragraph("Flight and alignment", h2),
        _table(
            [
                ["quantity", "value"],
                ["start (GPS seconds)", num(r.flight_start_gps_s, 12)],
                ["duration [s]", num(r.duration_s, 6)],
                ["reference epochs (valid)", f"{r.n_epochs} ({r.n_valid})"],
                ["mean ground speed [m/s]", num(r.mean_speed_mps)],
                [
                    "INS → reference offset [s]",
                    f"{num(r.clock.offset_s, 6)} ± {num(r.clock.sigma_offset_s, 2)}",
                ],
                [
                    "clock drift [ppm]",
                    f"{num(r.clock.drift_ppm)} ± {num(r.clock.sigma_drift_ppm, 2)}",
                ],
                ["clock method", r.clock.method],
            ],
            small,
        ),
        *(
            [
                _table(
                    [["gap start (GPS s)", "end (GPS s)", "reason"]]
                    + [
                        [num(g.t_start_gps_ns / 1e9, 12), num(g.t_end_gps_ns / 1e9, 12), g.reason]
                        for g in r.gaps
                    ],
                    small,
                )
            ]
            if r.gaps
            else []
        ),
        Paragraph("Traceability", h2),
        _table(
            [["input", "role", "format", "sha256"]]
            + [[i.path, i.role, i.format, i.sha256] for i in r.inputs]
            + [[r.criteria.path, "criteria", "toml", r.criteria.sha256]]
            + [["resolved run configuration", "config", "json", r.config_sha256]]
            * bool(r.config_sha256),
            small,
            [6.0 * cm, 1.6 * cm, 1.6 * cm, WIDTH - 9.2 * cm],
        ),
        Paragraph(f"Warnings ({len(r.warnings)})", h2),
    ]
    story += [_p(str(w), small) for w in r.warnings] or [_p("none", small)]
    buf = io.BytesIO()
    doc = SimpleDocTemplate(
        buf,
        pagesize=A4,
        leftMargin=1.8 * cm,
        rightMargin=1.8 * cm,
        topMargin=1.5 * cm,
        bottomMargin=1.5 * cm,
        title="navcert INS acceptance report",
        author=f"navcert {r.navcert_version}",
        invariant=1,
    )
    doc.build(story)
    return buf.getvalue()
