"""plan.html in a real headless browser (Debian's chromium), as the report's
(tests/test_report_browser.py): it loads offline with no console messages, shows the σ(t)
figure, the ground track and the comparison table, and both figures decode (a probe script
added to a COPY of the page; plan.html itself carries no script). Skipped without chromium."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from test_report_browser import CHROMIUM, PROBE, _chromium

from navcert.cli import main

pytestmark = pytest.mark.browser

PLAN = """name = "browser <b>test</b> plan"
[reference]
rate_hz = 1
[[leg]]
type = "straight"
duration = "12 min"
"""
FIGURES = ("plot-sigma", "plot-track")


@pytest.fixture(scope="module")
def plan_html(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (setup.sh --with-browser)")
    d = tmp_path_factory.mktemp("plan_browser")
    (d / "p.toml").write_text(PLAN, encoding="utf-8")
    with pytest.raises(SystemExit):
        main(["plan", str(d / "p.toml"), "--out", str(d / "out"), "--quiet"])
    return d / "out" / "plan.html"


def test_plan_renders_offline_without_console_messages(plan_html: Path, tmp_path: Path) -> None:
    dom, log = _chromium(plan_html.as_uri(), tmp_path / "profile")
    console = [line for line in log.splitlines() if ":CONSOLE" in line]
    assert console == []
    for fid in FIGURES:
        assert f'id="{fid}"' in dom
    assert 'id="criteria"' in dom and 'id="estimates"' in dom
    # the comparison table: this plan, the alternatives and the addition, one column per verdict
    table = re.search(r'<table id="alternatives">(.*?)</table>', dom, re.S)
    assert table, dom[:500]
    rows = re.findall(r"<tr>(.*?)</tr>", table.group(1), re.S)
    names = [re.sub(r"<[^>]+>", " ", r).split()[0] for r in rows[1:]]
    assert names[:1] == ["this"] and {"racetrack", "add_180_turns"} <= set(names)
    n_crit = len(re.findall(r"<tr><td>", re.search(r'id="criteria">(.*?)</table>', dom, re.S)[1]))
    assert all(r.count('class="yes"') + r.count('class="no"') == n_crit for r in rows[1:])
    # the plan's name stayed text
    assert "<b>test</b>" not in dom and "&lt;b&gt;test&lt;/b&gt;" in dom


def test_plan_figures_decode(plan_html: Path, tmp_path: Path) -> None:
    page = plan_html.read_text(encoding="utf-8")
    assert "<script" not in page and "http://" not in page and "https://" not in page
    probed = tmp_path / "probed.html"
    probed.write_text(page.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    dom, _ = _chromium(probed.as_uri(), tmp_path / "p1")
    m = re.search(r'data-probe="figures=(\d+) decoded=(\d+)"', dom)
    assert m, dom[:500]
    assert (int(m.group(1)), int(m.group(2))) == (len(FIGURES), len(FIGURES))
    assert 'data-js-err="' not in dom
    # the probe does detect a broken figure
    broken = tmp_path / "broken.html"
    broken.write_text(
        re.sub(r"base64,[A-Za-z0-9+/=]{100}", "base64,AAAA", page, count=1).replace(
            "</body>", PROBE + "</body>"
        ),
        encoding="utf-8",
    )
    dom, _ = _chromium(broken.as_uri(), tmp_path / "p2")
    m = re.search(r'data-probe="figures=(\d+) decoded=(\d+)"', dom)
    assert m and int(m.group(2)) == len(FIGURES) - 1
