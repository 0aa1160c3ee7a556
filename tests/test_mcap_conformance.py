"""The official MCAP conformance corpus: every file gives the messages its JSON lists.

Read in place (fixture ``mcap_conformance``). The corpus's channels carry made-up schema
encodings, so their topics are inventoried (and ignored as roles): the per-topic counts of
``SourceInfo.messages`` and the time span must equal what the expected JSON lists. Among
them are files whose summary has Statistics but no Channel records (the inventory must then
come from the data, not be 0).
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from ingest import read_log


def _expected(path: Path) -> tuple[Counter[str], list[int]]:
    """(messages per topic, log times) listed by the JSON next to ``path``."""
    doc = json.loads(path.with_suffix(".json").read_text(encoding="utf-8"))
    topic_of: dict[str, str] = {}
    per_topic: Counter[str] = Counter()
    times: list[int] = []
    for rec in doc["records"]:
        fields = dict(rec["fields"])
        if rec["type"] == "Channel":
            topic_of[fields["id"]] = fields["topic"]
        elif rec["type"] == "Message":
            per_topic[topic_of[fields["channel_id"]]] += 1
            times.append(int(fields["log_time"]))
    return per_topic, times


def test_every_conformance_file_gives_its_expected_message_counts(mcap_conformance: Path) -> None:
    files = sorted(mcap_conformance.glob("*.mcap"))
    assert len(files) >= 484, f"{mcap_conformance}: {len(files)} .mcap files, expected 484"
    wrong: list[str] = []
    for f in files:
        per_topic, times = _expected(f)
        src = read_log(f).sources[0]
        got = Counter({t: n for t, n in src.messages.items() if n})
        span = (max(times) - min(times)) / 1e9 if times else 0.0
        if got != per_topic or abs(src.duration_s - span) > 1e-9:
            wrong.append(
                f"{f.name}: expected {dict(per_topic)} over {span} s, got "
                f"{dict(got)} over {src.duration_s} s"
            )
    assert not wrong, f"{len(wrong)} of {len(files)} files wrong:\n" + "\n".join(wrong[:20])
