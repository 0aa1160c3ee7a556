"""report.html in a real headless browser (Debian's chromium): it loads offline with no console
messages at all, and every figure decodes (checked by a probe script added to a COPY of the
page; the report itself carries no script). Skipped when chromium is not installed
(CI installs it through ``setup.sh --with-browser``)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from test_report_factory import make_estimate, make_pair, make_sources

from report.build import build_report, inputs_from_sources
from report.criteria import load_criteria
from report.outputs import write_outputs
from report.plots import PLOT_IDS

pytestmark = pytest.mark.browser

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-logging=stderr",
    "--v=0",
    "--virtual-time-budget=10000",
]
PROBE = """<script>
window.addEventListener("error", e => document.body.setAttribute("data-js-err", e.message));
window.addEventListener("load", () => {
  const imgs = [...document.querySelectorAll("figure.plot img")];
  const ok = imgs.filter(i => i.complete && i.naturalWidth > 0 && i.naturalHeight > 0);
  document.body.setAttribute("data-probe", `figures=${imgs.length} decoded=${ok.length}`);
});
</script>
"""


def _chromium(url: str, profile: Path) -> tuple[str, str]:
    assert CHROMIUM is not None
    proc = subprocess.run(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--dump-dom", url],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout, proc.stderr


@pytest.fixture(scope="module")
def report_html(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (setup.sh --with-browser)")
    pair = make_pair(duration_s=900.0, warning_text="<script>alert(1)</script> gap")
    est = make_estimate(pair, warning_text="<img src=x onerror=alert(2)>")
    r = build_report(
        pair, est, {"3d": est}, load_criteria(), inputs=inputs_from_sources(make_sources())
    )
    out = tmp_path_factory.mktemp("browser") / "out"
    write_outputs(r, out, pdf=False)
    return out / "report.html"


def test_renders_offline_without_console_messages(report_html: Path, tmp_path: Path) -> None:
    dom, log = _chromium(report_html.as_uri(), tmp_path / "profile")
    console = [line for line in log.splitlines() if ":CONSOLE" in line]
    assert console == []
    assert 'id="overall"' in dom and "Verdicts" in dom
    for pid in PLOT_IDS:
        assert f'id="plot-{pid}"' in dom
    # the injected markup stayed text: no element was created from it
    assert "<img src=x" not in dom and "&lt;img src=x onerror=alert(2)&gt;" in dom


def test_every_figure_decodes(report_html: Path, tmp_path: Path) -> None:
    page = report_html.read_text(encoding="utf-8")
    probed = tmp_path / "probed.html"
    probed.write_text(page.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    dom, _ = _chromium(probed.as_uri(), tmp_path / "p1")
    m = re.search(r'data-probe="figures=(\d+) decoded=(\d+)"', dom)
    assert m, dom[:500]
    assert int(m.group(1)) == len(PLOT_IDS)
    assert int(m.group(2)) == len(PLOT_IDS)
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
    assert m and int(m.group(2)) == len(PLOT_IDS) - 1
