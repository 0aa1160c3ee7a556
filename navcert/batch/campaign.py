"""The campaign report: trends of the estimated error sources across the flights of a catalog.

``write_campaign(results)`` reads the catalog and writes ``RESULTS/campaign.html``
(self-contained: plots as inline SVG), with per-estimate trend plots (value ± σ per flight,
in flight-start order), pass/fail counts and the outliers: flights whose estimate lies more
than 3 combined σ from the campaign's robust centre (median, with the spread taken as the
larger of the flight's σ and 1.4826·MAD). Flights whose INS solution was judged GNSS-fused
(``flights.solution_kind = 'fused'``, overall ``not_applicable``) are counted but left out of
the trends and outliers: their estimates are not the INS's error sources.
"""

from __future__ import annotations

import html
import io
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from estimate import SolutionKind, Source
from navcert.batch.catalog import open_catalog

#: the estimates whose trends the page plots, in this order
TREND_ESTIMATES: tuple[Source, ...] = (
    Source.GYRO_DRIFT_N,
    Source.GYRO_DRIFT_E,
    Source.ACCEL_BIAS_N,
    Source.ACCEL_BIAS_E,
    Source.TILT_N_FINAL,
    Source.TILT_E_FINAL,
    Source.GYRO_BIAS_X,
    Source.GYRO_BIAS_Y,
    Source.GYRO_BIAS_Z,
    Source.ACCEL_BIAS_X,
    Source.ACCEL_BIAS_Y,
    Source.ACCEL_BIAS_Z,
)
OUTLIER_SIGMAS = 3.0


@dataclass(frozen=True, slots=True)
class Outlier:
    flight_id: str
    estimate: str
    value: float
    sigma: float
    centre: float
    unit: str


def _svg_trend(name: str, unit: str, ids: list[str], vals: np.ndarray, sig: np.ndarray) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 2.8))
    x = np.arange(len(ids))
    ax.errorbar(x, vals, yerr=sig, fmt="o", capsize=3)
    ax.axhline(float(np.median(vals)), color="0.5", lw=0.8, ls="--")
    ax.set_xticks(x, ids, rotation=30, ha="right", fontsize=7)
    ax.set_ylabel(unit)
    ax.set_title(f"{name} (± 1σ)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.StringIO()
    fig.savefig(buf, format="svg")
    plt.close(fig)
    svg = buf.getvalue()
    return svg[svg.find("<svg") :]


def find_outliers(
    ids: list[str], vals: np.ndarray, sig: np.ndarray, name: str, unit: str
) -> list[Outlier]:
    """Flights more than 3 combined σ from the robust centre (needs ≥ 3 flights)."""
    if len(vals) < 3:
        return []
    centre = float(np.median(vals))
    mad = 1.4826 * float(np.median(np.abs(vals - centre)))
    spread = np.maximum(np.nan_to_num(sig, nan=0.0), mad)
    out = []
    for fid, v, s, sp in zip(ids, vals, sig, spread, strict=True):
        if sp > 0 and abs(v - centre) > OUTLIER_SIGMAS * sp:
            out.append(Outlier(fid, name, float(v), float(s), centre, unit))
    return out


def write_campaign(results: Path) -> Path:
    """Write ``results/campaign.html`` from the catalog; returns its path."""
    with open_catalog(results, read_only=True) as con:
        flights = con.execute(
            "SELECT flight_id, status, overall, error, start_gps_s FROM flights "
            "ORDER BY start_gps_s NULLS LAST, flight_id"
        ).fetchall()
        est = con.execute(
            "SELECT e.flight_id, e.name, e.value, e.sigma, e.unit FROM estimates e "
            "JOIN flights f USING (flight_id) WHERE f.status = 'ok' "
            "AND f.solution_kind IS DISTINCT FROM ? "
            "ORDER BY f.start_gps_s NULLS LAST, f.flight_id",
            [SolutionKind.FUSED.value],
        ).fetchall()
        (n_fused,) = con.execute(
            "SELECT count(*) FROM flights WHERE status = 'ok' AND solution_kind = ?",
            [SolutionKind.FUSED.value],
        ).fetchone() or (0,)
    counts: dict[str, int] = {}
    for _, status, overall, _, _ in flights:
        k = str(overall) if status == "ok" else "processing failed"
        counts[k] = counts.get(k, 0) + 1
    sections: list[str] = []
    outliers: list[Outlier] = []
    for name in TREND_ESTIMATES:
        rows = [r for r in est if r[1] == name and r[2] is not None]
        if not rows:
            continue
        ids = [str(r[0]) for r in rows]
        vals = np.array([r[2] for r in rows], dtype=float)
        sig = np.array([np.nan if r[3] is None else r[3] for r in rows], dtype=float)
        unit = str(rows[0][4] or "")
        outliers += find_outliers(ids, vals, sig, name, unit)
        sections.append(f"<h3>{html.escape(name)}</h3>{_svg_trend(name, unit, ids, vals, sig)}")
    e = html.escape
    count_rows = "".join(f"<tr><td>{e(k)}</td><td>{v}</td></tr>" for k, v in sorted(counts.items()))
    flight_rows = "".join(
        f"<tr><td>{e(str(fid))}</td><td>{e(str(st))}</td><td>{e(str(ov or ''))}</td>"
        f"<td>{e(str(err or ''))}</td></tr>"
        for fid, st, ov, err, _ in flights
    )
    out_rows = (
        "".join(
            f"<tr><td>{e(o.flight_id)}</td><td>{e(o.estimate)}</td><td>{o.value:.4g}</td>"
            f"<td>{o.sigma:.2g}</td><td>{o.centre:.4g}</td><td>{e(o.unit)}</td></tr>"
            for o in outliers
        )
        or "<tr><td colspan=6>none</td></tr>"
    )
    fused_note = (
        f"<p>{n_fused} flight(s) with a GNSS-fused INS solution (not applicable) are left out "
        "of the trends and outliers: their estimates are not the INS's error sources.</p>"
        if n_fused
        else ""
    )
    doc = f"""<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">
<title>navcert campaign</title><style>
body{{font-family:sans-serif;margin:2em;max-width:70em}} table{{border-collapse:collapse}}
td,th{{border:1px solid #bbb;padding:2px 8px;text-align:left}}</style></head><body>
<h1>Campaign summary</h1><p>{len(flights)} flights in the catalog.</p>
<h2>Outcomes</h2><table><tr><th>outcome</th><th>flights</th></tr>{count_rows}</table>
<h2>Outliers (more than {OUTLIER_SIGMAS:g} σ from the campaign median)</h2>
<table><tr><th>flight</th><th>estimate</th><th>value</th><th>σ</th><th>median</th><th>unit</th></tr>
{out_rows}</table>
<h2>Trends</h2>{fused_note}{"".join(sections) or "<p>No successful flights yet.</p>"}
<h2>Flights</h2><table><tr><th>flight</th><th>status</th><th>overall</th><th>error</th></tr>
{flight_rows}</table></body></html>
"""
    path = results / "campaign.html"
    tmp = path.with_name(f".campaign.{uuid.uuid4().hex}.tmp")
    tmp.write_text(doc, encoding="utf-8")
    tmp.replace(path)
    return path
