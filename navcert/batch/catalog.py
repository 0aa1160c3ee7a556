"""The campaign catalog: one DuckDB file in the results folder, queryable with SQL.

Tables (one row per flight found in ``flights``, failed ones included; the other tables are
keyed by ``flight_id`` and hold the latest result of each flight):

``runs``      run_id, started_utc, finished_utc, navcert_version, config_sha256, archive,
              workers, scheduler, n_found, n_processed, n_skipped, n_failed, status
``flights``   flight_id, status ('ok' | 'failed'), last_action ('processed' | 'skipped' |
              'failed'), overall ('pass' | 'fail' | 'inconclusive' | 'not_applicable'),
              exit_code, error, job_key, ins_path, gnss_path, config_sha256,
              navcert_version, start_gps_s, duration_s, model, processed_utc, last_run_id,
              output_dir, wall_s, solution_kind ('free' | 'corrected' | 'fused'),
              solution_decided_by, overall_reason
``inputs``    flight_id, role, path, sha256, format
``estimates`` flight_id, name, value, sigma, unit     (units as in report.json)
``verdicts``  flight_id, criterion, value, sigma, limit_value, unit, result, reason,
              sigma_stated (sigma is the judged σ: sigma_stated × the model fit's scale)
``warnings``  flight_id, stage, kind, message
``timings``   flight_id, stage, seconds

Only the batch's parent process writes; each flight's rows are replaced in one transaction,
so a run killed at any moment leaves either the old or the new rows of a flight, never a mix.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import duckdb

from navbase.errors import NavcertError, one_line

CATALOG_NAME = "catalog.duckdb"

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id VARCHAR PRIMARY KEY, started_utc TIMESTAMP, finished_utc TIMESTAMP,
    navcert_version VARCHAR, config_sha256 VARCHAR, archive VARCHAR, workers INTEGER,
    scheduler VARCHAR, n_found INTEGER, n_processed INTEGER, n_skipped INTEGER,
    n_failed INTEGER, status VARCHAR);
CREATE TABLE IF NOT EXISTS flights (
    flight_id VARCHAR PRIMARY KEY, status VARCHAR, last_action VARCHAR, overall VARCHAR,
    exit_code INTEGER, error VARCHAR, job_key VARCHAR, ins_path VARCHAR, gnss_path VARCHAR,
    config_sha256 VARCHAR, navcert_version VARCHAR, start_gps_s DOUBLE, duration_s DOUBLE,
    model VARCHAR, processed_utc TIMESTAMP, last_run_id VARCHAR, output_dir VARCHAR,
    wall_s DOUBLE);
CREATE TABLE IF NOT EXISTS inputs (
    flight_id VARCHAR, role VARCHAR, path VARCHAR, sha256 VARCHAR, format VARCHAR);
CREATE TABLE IF NOT EXISTS estimates (
    flight_id VARCHAR, name VARCHAR, value DOUBLE, sigma DOUBLE, unit VARCHAR);
CREATE TABLE IF NOT EXISTS verdicts (
    flight_id VARCHAR, criterion VARCHAR, value DOUBLE, sigma DOUBLE, limit_value DOUBLE,
    unit VARCHAR, result VARCHAR);
CREATE TABLE IF NOT EXISTS warnings (
    flight_id VARCHAR, stage VARCHAR, kind VARCHAR, message VARCHAR);
CREATE TABLE IF NOT EXISTS timings (flight_id VARCHAR, stage VARCHAR, seconds DOUBLE);
ALTER TABLE flights ADD COLUMN IF NOT EXISTS solution_kind VARCHAR;
ALTER TABLE flights ADD COLUMN IF NOT EXISTS solution_decided_by VARCHAR;
ALTER TABLE flights ADD COLUMN IF NOT EXISTS overall_reason VARCHAR;
ALTER TABLE verdicts ADD COLUMN IF NOT EXISTS reason VARCHAR;
ALTER TABLE verdicts ADD COLUMN IF NOT EXISTS sigma_stated DOUBLE;
"""
#: the columns of each row inserted (catalogs of earlier versions gain the new ones, last)
FLIGHT_COLUMNS = (
    "flight_id, status, last_action, overall, exit_code, error, job_key, ins_path, gnss_path, "
    "config_sha256, navcert_version, start_gps_s, duration_s, model, processed_utc, "
    "last_run_id, output_dir, wall_s, solution_kind, solution_decided_by, overall_reason"
)
VERDICT_COLUMNS = (
    "flight_id, criterion, value, sigma, limit_value, unit, result, reason, sigma_stated"
)

CHILD_TABLES = ("inputs", "estimates", "verdicts", "warnings", "timings")


class CatalogError(NavcertError):
    """The catalog cannot be opened or queried (names the file)."""


@contextmanager
def open_catalog(results: Path, *, read_only: bool = False) -> Iterator[duckdb.DuckDBPyConnection]:
    """Open (creating when writable) the catalog of a results folder."""
    path = results / CATALOG_NAME
    if read_only and not path.is_file():
        raise CatalogError(f"{path}: no catalog here (run `navcert batch` first)")
    try:
        con = duckdb.connect(str(path), read_only=read_only)
    except duckdb.Error as err:
        raise CatalogError(f"{path}: cannot open catalog: {err}") from err
    try:
        if not read_only:
            con.execute(SCHEMA)
        yield con
    finally:
        con.close()


def _num(x: Any) -> float | None:
    try:
        return None if x is None else float(x)
    except (TypeError, ValueError):
        return None


def upsert_flight(con: duckdb.DuckDBPyConnection, record: Mapping[str, Any]) -> None:
    """Replace every row of one flight with ``record`` (a batch outcome, see runner)."""
    fid = record["flight_id"]
    report: Mapping[str, Any] = record.get("report") or {}
    flight = report.get("flight") or {}
    solution = report.get("solution") or {}
    con.execute("BEGIN TRANSACTION")
    try:
        con.execute("DELETE FROM flights WHERE flight_id = ?", [fid])
        for table in CHILD_TABLES:
            con.execute(f"DELETE FROM {table} WHERE flight_id = ?", [fid])
        con.execute(
            f"INSERT INTO flights ({FLIGHT_COLUMNS}) VALUES ({', '.join('?' * 21)})",
            [
                fid,
                record["status"],
                record.get("last_action", record["status"]),
                report.get("overall"),
                record.get("exit_code"),
                record.get("error"),
                record.get("job_key"),
                record.get("ins_path"),
                record.get("gnss_path"),
                record.get("config_sha256"),
                record.get("navcert_version"),
                _num(flight.get("start_gps_s")),
                _num(flight.get("duration_s")),
                report.get("model"),
                record.get("processed_utc"),
                record.get("run_id"),
                record.get("output_dir"),
                _num(record.get("wall_s")),
                solution.get("kind"),
                solution.get("decided_by"),
                report.get("overall_reason"),
            ],
        )
        _insert_many(
            con,
            "inputs",
            [
                [fid, i.get("role"), i.get("path"), i.get("sha256"), i.get("format")]
                for i in (report.get("inputs") or record.get("inputs") or [])
            ],
        )
        _insert_many(
            con,
            "estimates",
            [
                [fid, name, _num(e.get("value")), _num(e.get("sigma")), e.get("unit")]
                for name, e in (report.get("estimates") or {}).items()
            ],
        )
        _insert_many(
            con,
            f"verdicts ({VERDICT_COLUMNS})",
            [
                [
                    fid,
                    v.get("criterion"),
                    _num(v.get("value")),
                    _num(v.get("sigma")),
                    _num(v.get("limit")),
                    v.get("unit"),
                    v.get("result"),
                    v.get("reason"),
                    _num(v.get("sigma_stated")),
                ]
                for v in (report.get("verdicts") or [])
            ],
        )
        _insert_many(con, "warnings", [[fid, *_warning(w)] for w in (report.get("warnings") or [])])
        _insert_many(
            con,
            "timings",
            [[fid, k, _num(v)] for k, v in (record.get("timings_s") or {}).items()],
        )
        con.execute("COMMIT")
    except Exception:
        con.execute("ROLLBACK")
        raise


def _warning(w: Any) -> tuple[str | None, str | None, str]:
    """(stage, kind, message) of a report.json warning (a dict, or a plain string)."""
    if isinstance(w, Mapping):
        return w.get("stage"), w.get("kind"), str(w.get("message", ""))
    return None, None, str(w)


def _insert_many(con: duckdb.DuckDBPyConnection, table: str, rows: Sequence[Sequence[Any]]) -> None:
    if rows:
        marks = ", ".join("?" * len(rows[0]))
        con.executemany(f"INSERT INTO {table} VALUES ({marks})", rows)


#: what ``navcert catalog`` runs: one statement of DuckDB type SELECT starting with these
QUERY_KEYWORDS = ("SELECT", "WITH", "DESCRIBE", "SHOW")
#: the query connection cannot touch files, the network or extensions, nor change that
QUERY_CONFIG = {
    "enable_external_access": False,
    "autoinstall_known_extensions": False,
    "autoload_known_extensions": False,
    "allow_community_extensions": False,
    "lock_configuration": True,
}
_COMMENTS = re.compile(r"--[^\n]*|/\*.*?\*/", re.DOTALL)


def check_query(path: Path, sql: str) -> str:
    """``sql`` when it is exactly one read-only query (:data:`QUERY_KEYWORDS`), else
    :class:`CatalogError` saying what is allowed."""
    allowed = ", ".join(QUERY_KEYWORDS[:-1]) + f" or {QUERY_KEYWORDS[-1]}"
    try:
        statements = duckdb.extract_statements(sql)
    except duckdb.Error as err:
        raise CatalogError(f"{path}: query does not parse: {one_line(err)}") from err
    if len(statements) != 1:
        raise CatalogError(
            f"{path}: give exactly one statement ({len(statements)} given); "
            f"the catalog runs one read-only {allowed} query"
        )
    words = _COMMENTS.sub(" ", sql).lstrip(" \t\r\n(").split(None, 1)
    first = words[0].upper() if words else ""
    if statements[0].type != duckdb.StatementType.SELECT or first not in QUERY_KEYWORDS:
        kind = str(statements[0].type).rsplit(".", 1)[-1]
        raise CatalogError(
            f"{path}: {first or 'empty'} ({kind}) statements are not run; the catalog runs one "
            f"read-only {allowed} query (no COPY, EXPORT, ATTACH, INSTALL/LOAD, SET, PRAGMA)"
        )
    return sql


def query(results: Path, sql: str) -> tuple[list[str], list[tuple[Any, ...]]]:
    """Run one read-only query (:func:`check_query`) against the catalog, on a connection
    that can reach no file but the catalog, no network and no extension
    (:data:`QUERY_CONFIG`); returns column names and rows."""
    path = results / CATALOG_NAME
    check_query(path, sql)
    if not path.is_file():
        raise CatalogError(f"{path}: no catalog here (run `navcert batch` first)")
    try:
        con = duckdb.connect(str(path), read_only=True, config=QUERY_CONFIG)  # type: ignore[arg-type]
    except duckdb.Error as err:
        raise CatalogError(f"{path}: cannot open catalog: {one_line(err)}") from err
    try:
        cur = con.execute(sql)
        cols = [d[0] for d in (cur.description or [])]
        return cols, list(cur.fetchall())
    except duckdb.Error as err:
        raise CatalogError(f"{path}: query failed: {one_line(err)}") from err
    finally:
        con.close()
