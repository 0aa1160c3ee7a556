"""The command line faced with hostile names and library errors: one line, nothing raw."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.writer import Writer

from navcert.cli import main

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "an148_20min" / "flight.mcap"


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        main(argv)
        code = 0
    except SystemExit as e:
        code = int(e.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_inspect_escapes_control_characters_in_topic_names(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "evil.mcap"
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="test")
        sid = w.register_schema("x/Evil\x1b[2J", "jsonschema", b"{}")
        cid = w.register_channel("/evil\x1b]0;pwned\x07\x9b", "json", sid)
        w.add_message(cid, log_time=1, data=b"{}", publish_time=1)
        w.finish()
    code, out, err = _run(["inspect", str(path)], capsys)
    assert code == 0, err
    assert "/evil" in out
    assert not any(c in out for c in "\x1b\x07\x9b")
    assert "\\x1b" in out


def test_comma_separated_topics_work_in_inspect(capsys: pytest.CaptureFixture[str]) -> None:
    code1, out1, _ = _run(
        ["inspect", str(SAMPLE), "--gnss-topic", "/gnss/fix,/gnss/velocity"], capsys
    )
    code2, out2, _ = _run(
        ["inspect", str(SAMPLE), "--gnss-topic", "/gnss/fix", "--gnss-topic", "/gnss/velocity"],
        capsys,
    )
    assert code1 == code2 == 0
    assert out1 == out2


def test_broken_metadata_yaml_is_one_line_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: [\n  x: {\n")
    (bag / "bag_0.db3").write_bytes(b"SQLite format 3\x00")
    code, _, err = _run(["inspect", str(bag)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"navcert: error: {bag / 'metadata.yaml'}")


@pytest.mark.parametrize(
    ("raised", "says"),
    [
        ("estimation", "innovation covariance lost positive definiteness at epoch 7"),
        ("bug", "internal error in the estimate stage: ZeroDivisionError: boom"),
    ],
)
def test_an_estimator_error_line_starts_with_the_file(
    raised: str, says: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    """Every error line starts with the file it concerns, the estimator's too (it does not know
    the file: the pipeline names it), and nothing is written."""
    import estimate
    from estimate.errors import EstimationError

    def failing(*_a: object, **_k: object) -> None:
        if raised == "estimation":
            raise EstimationError("innovation covariance lost positive definiteness", epoch=7)
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(estimate, "run", failing)  # what the pipeline calls, through the face
    sample = str(SAMPLE)
    with pytest.raises(SystemExit) as exit_:
        main(["process", "--ins", sample, "--out", str(tmp_path / "out"), "--no-pdf"])
    assert exit_.value.code == 2
    line = capsys.readouterr().err.strip().splitlines()[-1].split("\r")[-1].strip()
    assert line == f"navcert: error: {sample}: {says}" + (
        "" if raised == "estimation" else
        " (set NAVCERT_DEBUG=1 for the traceback, and please report it)"
    )  # fmt: skip
    assert not (tmp_path / "out").exists()
