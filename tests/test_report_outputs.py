"""report.json keys (a contract), HTML escaping and self-containment, PDF pages and text,
estimate.parquet columns — on objects built in the test (no upstream stage runs)."""

from __future__ import annotations

import base64
import io
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pypdf
import pytest
from test_report_factory import make_estimate, make_ingest_warnings, make_pair, make_sources

from report.build import Report, build_report, inputs_from_sources
from report.criteria import load_criteria
from report.jsonout import REQUIRED_KEYS, SCHEMA, report_dict
from report.outputs import PARQUET_REQUIRED, render_outputs
from report.plots import PLOT_IDS

EVIL = "<script>alert('x')</script>"


def _report(evil: str = "", duration_s: float = 1200.0) -> Report:
    pair = make_pair(duration_s=duration_s, warning_text=f"gap {evil}")
    est = make_estimate(pair, warning_text=f"note {evil}")
    chan = make_estimate(pair, model="channel")
    return build_report(
        pair,
        est,
        {"3d": est, "channel": chan},
        load_criteria(),
        headline_reason=f"attitude present {evil}",
        inputs=inputs_from_sources(make_sources(f"/data/fl{evil}.bin")),
        ingest_warnings=make_ingest_warnings(f"CRC {evil}"),
        navcert_version="9.9.9",
    )


@pytest.fixture(scope="module")
def outputs() -> dict[str, bytes]:
    return render_outputs(_report(EVIL))


def test_json_has_exactly_the_contract_keys(outputs: dict[str, bytes]) -> None:
    d = json.loads(outputs["report.json"])
    for key in REQUIRED_KEYS:
        assert key in d, key
    assert d["schema"] == SCHEMA == "navcert.report/1"
    assert d["navcert_version"] == "9.9.9"
    assert re.fullmatch(r"[0-9a-f]{64}", d["config_sha256"])
    assert d["inputs"][0].keys() >= {"path", "sha256", "format", "role"}
    assert d["inputs"][0]["role"] == "gnss+ins" and d["inputs"][0]["format"] == "dataflash"
    assert d["flight"]["start_gps_s"] == pytest.approx(1.4e9)
    assert d["flight"]["duration_s"] == pytest.approx(1200.0)
    assert d["alignment"].keys() >= {"ins_to_reference_offset_s", "sigma_s", "drift_ppm"}
    assert d["alignment"]["ins_to_reference_offset_s"] == pytest.approx(0.25)
    units = {n: e["unit"] for n, e in d["estimates"].items()}
    assert units["gyro_drift_n"] == units["gyro_drift_e"] == "deg/h"
    assert units["accel_bias_n"] == units["accel_bias_e"] == "ug"
    assert units["tilt_n_final"] == units["tilt_e_final"] == "arcsec"
    assert d["estimates"]["gyro_drift_e"]["value"] == pytest.approx(0.008)
    assert d["estimates"]["accel_bias_n"]["value"] == pytest.approx(40.0)
    for e in d["estimates"].values():
        assert e.keys() >= {"value", "sigma", "unit"}
    for out in ("position", "tilt"):
        rows = d["contributions"][out]
        assert rows and all(
            r.keys()
            >= {"source", "predicted", "observed", "unit", "rank_predicted", "rank_observed"}
            for r in rows
        )
    assert {r["unit"] for r in d["contributions"]["tilt"]} == {"arcsec"}
    for v in d["verdicts"]:
        assert v.keys() >= {"criterion", "value", "sigma", "limit", "unit", "result"}
    assert d["overall"] in ("pass", "fail", "inconclusive")
    stages = {w["stage"] for w in d["warnings"]}
    assert {"ingest", "align", "estimate"} <= stages
    assert "channel_model" in d and "gyro_drift_n" in d["channel_model"]["estimates"]
    assert d["consistency"]["verdict"] == "consistent"


def test_json_is_strict_with_nan_as_null() -> None:
    pair = make_pair(duration_s=600.0)
    est = make_estimate(pair, values={"gyro_drift_n": (float("nan"), float("nan"), "rad/s")})
    d = report_dict(build_report(pair, est, {}, load_criteria()))
    assert d["estimates"]["gyro_drift_n"]["value"] is None
    json.dumps(d, allow_nan=False)  # raises on NaN/inf
    assert d["overall"] == "inconclusive"  # missing estimates cannot pass


def test_html_escapes_log_strings_and_is_self_contained(outputs: dict[str, bytes]) -> None:
    html = outputs["report.html"].decode("utf-8")
    assert "<script" not in html.lower()  # no script of ours, none injected
    assert "&lt;script&gt;" in html  # the log text is shown, escaped
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//|file:)""", html)
    assert "@import" not in html and "url(" not in html
    for pid in PLOT_IDS:
        m = re.search(
            rf'id="plot-{pid}".*?src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html, re.S
        )
        assert m, pid
        png = base64.b64decode(m.group(1))
        assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 5000
    assert "ab" * 32 in html
    assert "9.9.9" in html


def test_pdf_pages_and_text(outputs: dict[str, bytes]) -> None:
    reader = pypdf.PdfReader(io.BytesIO(outputs["report.pdf"]))
    assert len(reader.pages) >= 5
    text = "\n".join(p.extract_text() for p in reader.pages)
    first = reader.pages[0].extract_text()
    assert "INS acceptance report" in first and "Verdicts" in first
    for needle in (
        "gyro_drift_n",
        "radial_error_rate",
        "predicted vs observed",
        "Traceability",
        "ab" * 32,
    ):
        assert needle in text.replace("\n", ""), needle
    assert EVIL in text.replace("\n", "")  # shown literally, not interpreted as markup
    n_images = sum(len(p.images) for p in reader.pages)
    assert n_images == len(PLOT_IDS)
    pages = [p.extract_text() for p in reader.pages]

    def page_of(needle: str) -> int:
        return next(i for i, t in enumerate(pages) if needle in t)

    # page order: verdicts and estimates, then contributions and evidence, figures, traceability
    assert page_of("Verdicts") == 0 and page_of("Estimates (3d model)") == 0
    assert 0 < page_of("Error-source contributions") < page_of("Figures")
    assert page_of("Figures") < page_of("Traceability") == len(pages) - 1
    assert "Warnings (" in pages[-1]


def test_estimate_parquet_columns(outputs: dict[str, bytes], tmp_path: Path) -> None:
    df = pd.read_parquet(io.BytesIO(outputs["estimate.parquet"]))
    for c in PARQUET_REQUIRED:
        assert c in df.columns
    assert len(df) == 1201


def test_verdicts_follow_the_estimates() -> None:
    pair = make_pair(duration_s=600.0)
    u = 4.84813681109536e-09  # 0.001 °/h in rad/s
    est = make_estimate(
        pair,
        values={
            "gyro_drift_n": (0.05 * u * 1000, 1 * u, "rad/s"),  # 0.05 °/h: fails 0.01 °/h
            "gyro_drift_e": (0.0, 1 * u, "rad/s"),
        },
    )
    d = report_dict(build_report(pair, est, {}, load_criteria()))
    res = {v["criterion"]: v["result"] for v in d["verdicts"]}
    assert res["gyro_drift_n"] == "fail" and res["gyro_drift_e"] == "pass"
    assert res["accel_bias_n"] == "inconclusive"  # not estimated here
    assert res["radial_error_rate"] == "inconclusive"  # 10-min flight < 15-min min_time
    assert d["overall"] == "fail"
    assert any(w["kind"] == "short_flight" for w in d["warnings"])


def test_clock_uncertainty_beyond_reference_accuracy_is_warned() -> None:
    from dataclasses import replace

    from report.build import clock_warning

    pair = make_pair(duration_s=1800.0)  # 200 m/s, reference σ 0.5 m, offset σ 1 ms
    assert clock_warning(pair) is None  # drift σ 0.2 ppm: 0.2 m at the ends
    loose = replace(pair, clock=replace(pair.clock, sigma_drift_ppm=20.0))
    w = clock_warning(loose)  # 20 ppm × 900 s = 18 ms → 3.6 m along track
    assert w is not None and w.kind == "clock_uncertainty" and "3.6 m" in w.message
    # align's per-epoch clock σ is used when present
    per_epoch = replace(pair, sigma_time_s=np.full(len(pair), 0.01))  # 10 ms × 200 m/s = 2 m
    w2 = clock_warning(per_epoch)
    assert w2 is not None and "2 m" in w2.message
    given = replace(loose, clock=replace(loose.clock, method="given"))
    assert clock_warning(given) is None
    d = report_dict(build_report(loose, make_estimate(loose), {}, load_criteria()))
    assert any(x["kind"] == "clock_uncertainty" for x in d["warnings"])


def test_the_preload_compiles_the_page_template_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """``report.preload`` compiles the HTML template (~0.1 s) while the log is read; a report
    rendered afterwards compiles nothing (and is the page it was)."""
    import jinja2

    from report.html import page_template, render_html
    from report.outputs import preload

    r = _report()
    want = render_html(r, [])
    page_template.cache_clear()
    preload(pdf=False)

    def no_compile(*args: object, **kwargs: object) -> None:
        raise AssertionError("the template was loaded after the preload")

    monkeypatch.setattr(jinja2.Environment, "get_template", no_compile)
    monkeypatch.setattr(jinja2.Environment, "compile", no_compile)
    assert render_html(r, []) == want


def test_the_page_template_is_kept_compiled_between_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """jinja2's bytecode cache in the folder NAVCERT_TEMPLATE_CACHE names: the first load
    compiles and stores the template, a later process's load compiles nothing, and the page is
    the same either way; a damaged cache file, an unusable folder or no cache (set but empty)
    cost a compile, never the page."""
    import jinja2

    from report.html import TEMPLATE_CACHE_ENV, page_template, render_html

    r = _report()
    monkeypatch.setenv(TEMPLATE_CACHE_ENV, "")
    page_template.cache_clear()
    want = render_html(r, [])  # compiled, no cache
    folder = tmp_path / "templates"
    folder.mkdir()
    monkeypatch.setenv(TEMPLATE_CACHE_ENV, str(folder))
    page_template.cache_clear()
    assert render_html(r, []) == want
    (stored,) = folder.iterdir()  # compiled and stored
    compiles: list[object] = []
    real_compile = jinja2.Environment.compile

    def counted(self: jinja2.Environment, *args: object, **kwargs: object) -> object:
        compiles.append(args)
        return real_compile(self, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(jinja2.Environment, "compile", counted)
    page_template.cache_clear()
    assert render_html(r, []) == want and not compiles  # loaded from the cache
    stored.write_bytes(b"j2\x00damaged" + bytes(range(256)))
    page_template.cache_clear()
    assert render_html(r, []) == want and len(compiles) == 1  # compiled again (and re-stored)
    page_template.cache_clear()
    assert render_html(r, []) == want and len(compiles) == 1
    monkeypatch.setenv(TEMPLATE_CACHE_ENV, str(tmp_path / "a file, not a folder"))
    (tmp_path / "a file, not a folder").write_text("x")
    page_template.cache_clear()
    assert render_html(r, []) == want and len(compiles) == 2
    page_template.cache_clear()
