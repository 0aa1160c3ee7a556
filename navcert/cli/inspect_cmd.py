"""``navcert inspect`` (what is in these logs?) and ``navcert export`` (canonical streams out).

Both work for every format through :func:`ingest.read_log`. ``inspect`` never stops at a bad
file: it prints one error line naming it, shows the others, and exits 2 if any failed.
``export`` writes ``ins.parquet``, ``gnss.parquet``, ``imu.parquet`` (present streams only),
``clock_links.parquet`` and ``source.json`` (inventory, stream clocks, warnings), and CSV
copies with ``--csv``; each file is written under a temporary name and renamed into place.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import click
import numpy as np
import pandas as pd

from ingest import FlightLog, NavcertError, Role, RoleOverrides, Stream, read_log
from navbase.errors import escape_controls, one_line
from navbase.files import atomic_write
from navcert.cli import EXIT_ERROR


def _names(values: Sequence[str]) -> tuple[str, ...] | None:
    """Repeated and/or comma-separated names → one tuple (None: the format default), as
    ``navcert process`` takes them."""
    return tuple(n.strip() for v in values for n in v.split(",") if n.strip()) or None


def _roles(ins: Sequence[str], gnss: Sequence[str], imu: Sequence[str]) -> RoleOverrides:
    return RoleOverrides(ins=_names(ins), gnss=_names(gnss), imu=_names(imu))


def _role_options(f: Callable[..., Any]) -> Callable[..., Any]:
    for role in ("imu", "gnss", "ins"):
        f = click.option(
            f"--{role}-topic",
            f"{role}_topic",
            multiple=True,
            metavar="NAME",
            help=f"Message type or topic for the {role.upper()} role (repeatable or "
            "comma-separated; overrides the format's default).",
        )(f)
    return f


def _stream_summary(s: Stream | None) -> dict[str, Any]:
    if s is None:
        return {"present": False, "count": 0, "rate_hz": 0.0, "duration_s": 0.0}
    return {
        "present": True,
        "count": len(s),
        "rate_hz": round(s.rate_hz, 6),
        "duration_s": round(s.duration_s, 6),
        "clock": str(s.clock),
        "clock_id": s.clock_id,
        "source": s.source,
        "alt_datum": str(s.alt_datum),
        "columns": list(map(str, s.data.columns)),
    }


def summarise(log: FlightLog, path: Path) -> dict[str, Any]:
    """The JSON-able summary of one read file (the ``inspect --json`` entry)."""
    src = log.sources[0]
    return {
        "path": str(path),
        "format": src.format,
        "size_bytes": src.size_bytes,
        "duration_s": round(src.duration_s, 6),
        "sha256": src.sha256,
        "messages": dict(sorted(src.messages.items())),
        "roles": dict(src.roles),
        "ignored": list(src.ignored),
        "details": dict(src.details),
        "streams": {str(r): _stream_summary(log.stream(r)) for r in Role},
        "clock_links": [
            {
                "from": lk.from_id,
                "from_clock": str(lk.from_clock),
                "to": lk.to_id,
                "to_clock": str(lk.to_clock),
                "pairs": len(lk.t_from_ns),
                "source": lk.source,
            }
            for lk in log.clock_links
        ],
        "warnings": [
            {
                "kind": str(w.kind),
                "message": w.message,
                "offset": w.offset,
                "index": w.index,
                "count": w.count,
            }
            for w in log.warnings
        ],
        "error": None,
    }


def _text(summary: dict[str, Any]) -> str:
    lines = [
        f"{summary['path']}",
        f"  format {summary['format']}, {summary['size_bytes']:,} bytes, "
        f"{summary['duration_s']:.1f} s",
    ]
    for k, v in summary["details"].items():
        lines.append(f"  {k}: {v}")
    lines.append("  streams:")
    for role, s in summary["streams"].items():
        if s["present"]:
            lines.append(
                f"    {role:<5}{s['count']:>9,} samples {s['rate_hz']:>9.2f} Hz "
                f"{s['duration_s']:>9.1f} s  clock {s['clock']} ({s['clock_id']})  "
                f"from {s['source']}"
            )
        else:
            chosen = summary["roles"].get(role)
            why = f"{chosen} present but no usable samples" if chosen else "not found"
            lines.append(f"    {role:<5}        - ({why})")
    for lk in summary["clock_links"]:
        lines.append(
            f"  clock link: {lk['from_clock']} -> {lk['to_clock']} "
            f"({lk['pairs']:,} pairs, {lk['source']})"
        )
    msgs = summary["messages"]
    lines.append(f"  messages ({len(msgs)} types, {sum(msgs.values()):,} in all):")
    items = [f"{k} {v:,}" for k, v in msgs.items()]
    for i in range(0, len(items), 5):
        lines.append("    " + ", ".join(items[i : i + 5]))
    if summary["ignored"]:
        lines.append(f"  ignored: {', '.join(summary['ignored'])}")
    warnings = summary["warnings"]
    lines.append(f"  warnings ({len(warnings)}):" if warnings else "  warnings: none")
    for w in warnings:
        where = [f"{k} {w[k]}" for k in ("offset", "index") if w[k] is not None]
        loc = f" ({', '.join(where)})" if where else ""
        lines.append(f"    [{w['kind']}] {w['message']}{loc}")
    return "\n".join(lines)


def _read(path: Path, roles: RoleOverrides) -> tuple[FlightLog | None, str | None]:
    """Read one file; on failure return the one-line error naming it."""
    try:
        return read_log(path, roles), None
    except NavcertError as err:
        msg = one_line(err, limit=2000)
        return None, msg if msg.startswith(escape_controls(str(path))) else f"{path}: {msg}"
    except Exception as err:  # a reader bug must not hide the other files
        return (
            None,
            f"{path}: unexpected {type(err).__name__}: {one_line(err)} (a navcert bug; "
            "please report)",
        )


@click.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document instead of text.")
@_role_options
def inspect(
    files: tuple[Path, ...],
    as_json: bool,
    ins_topic: tuple[str, ...],
    gnss_topic: tuple[str, ...],
    imu_topic: tuple[str, ...],
) -> None:
    """Summarise each log FILE: format, duration, streams, chosen and ignored messages, warnings."""
    roles = _roles(ins_topic, gnss_topic, imu_topic)
    out: list[dict[str, Any]] = []
    failed = False
    for path in files:
        log, error = _read(path, roles)
        if log is None:
            failed = True
            click.echo(f"navcert: error: {error}", err=True)
            out.append({"path": str(path), "error": error})
            continue
        summary = summarise(log, path)
        out.append(summary)
        if not as_json:  # names from the file never reach the terminal raw
            click.echo("\n".join(escape_controls(line) for line in _text(summary).split("\n")))
    if as_json:
        click.echo(json.dumps({"files": out}, indent=2, default=_jsonable))
    if failed:
        sys.exit(EXIT_ERROR)


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    return str(x)


def _parquet_writer(df: pd.DataFrame) -> Callable[[Path], None]:
    def write(tmp: Path) -> None:
        df.to_parquet(tmp, index=False)

    return write


def _csv_writer(df: pd.DataFrame) -> Callable[[Path], None]:
    def write(tmp: Path) -> None:
        df.to_csv(tmp, index=False)

    return write


def export_log(log: FlightLog, path: Path, out: Path, csv: bool = False) -> list[Path]:
    """Write ``log``'s streams, clock links and inventory into folder ``out``; returns files."""
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for role in Role:
        s = log.stream(role)
        if s is None:
            continue
        df = s.data
        target = out / f"{role}.parquet"
        atomic_write(target, _parquet_writer(df))
        written.append(target)
        if csv:
            target = out / f"{role}.csv"
            atomic_write(target, _csv_writer(df))
            written.append(target)
    if log.clock_links:
        links = pd.concat(
            [
                pd.DataFrame({"link": i, "t_from_ns": lk.t_from_ns, "t_to_ns": lk.t_to_ns})
                for i, lk in enumerate(log.clock_links)
            ],
            ignore_index=True,
        )
        target = out / "clock_links.parquet"
        atomic_write(target, _parquet_writer(links))
        written.append(target)
    summary = summarise(log, path)
    for i, lk in enumerate(summary["clock_links"]):
        lk["link"] = i
    target = out / "source.json"
    text = json.dumps(summary, indent=2, default=_jsonable)

    def write_json(tmp: Path) -> None:
        tmp.write_text(text + "\n", encoding="utf-8")

    atomic_write(target, write_json)
    written.append(target)
    return written


@click.command()
@click.argument("file", type=click.Path(path_type=Path))
@click.option(
    "--out", "out_dir", required=True, type=click.Path(path_type=Path), help="Output folder."
)
@click.option("--csv", is_flag=True, help="Also write each stream as CSV.")
@_role_options
def export(
    file: Path,
    out_dir: Path,
    csv: bool,
    ins_topic: tuple[str, ...],
    gnss_topic: tuple[str, ...],
    imu_topic: tuple[str, ...],
) -> None:
    """Write FILE's canonical streams as Parquet (ins/gnss/imu.parquet) plus source.json."""
    log = read_log(file, _roles(ins_topic, gnss_topic, imu_topic))
    try:
        written = export_log(log, file, out_dir, csv)
    except OSError as err:
        click.echo(
            f"navcert: error: cannot write the export of {file} to {out_dir}: {err}", err=True
        )
        sys.exit(EXIT_ERROR)
    for p in written:
        click.echo(str(p))
