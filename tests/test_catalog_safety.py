"""``navcert catalog RESULTS SQL`` runs one read-only query and can touch nothing else.

Each dangerous statement found when the catalog was attacked is refused with a clear error,
and afterwards nothing was written: no file appeared, the catalog's bytes are unchanged.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from navcert.batch.catalog import CATALOG_NAME, CatalogError, open_catalog, query, upsert_flight
from navcert.cli import main


@pytest.fixture()
def results(tmp_path: Path) -> Path:
    out = tmp_path / "results"
    out.mkdir()
    with open_catalog(out) as con:
        upsert_flight(con, {"flight_id": "F1", "status": "ok", "report": {"overall": "pass"}})
    return out


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


DANGEROUS = [
    "COPY flights TO '{out}/copy.csv'",
    "COPY (SELECT * FROM flights) TO '{out}/copy.parquet' (FORMAT parquet)",
    "EXPORT DATABASE '{out}/export'",
    "ATTACH '{out}/other.duckdb' AS o (READ_ONLY false)",
    "ATTACH '{out}/other.duckdb' AS o (READ_ONLY false); CREATE TABLE o.t (a INTEGER)",
    "SELECT 1; DROP TABLE flights",
    "INSTALL httpfs",
    "LOAD httpfs",
    "SET enable_external_access = true",
    "PRAGMA database_list",
    "CALL pragma_version()",
    "CHECKPOINT",
    "DELETE FROM flights",
    "WITH x AS (SELECT 1) INSERT INTO flights (flight_id) SELECT * FROM x",
    "CREATE TABLE t AS SELECT 1",
    "EXPLAIN SELECT 1",
    "",
]


@pytest.mark.parametrize("sql", DANGEROUS)
def test_dangerous_statement_is_refused_and_nothing_is_written(
    sql: str, results: Path, tmp_path: Path
) -> None:
    out = tmp_path / "elsewhere"
    out.mkdir()
    before = _sha(results / CATALOG_NAME)
    with pytest.raises(CatalogError, match=r"one read-only|exactly one"):
        query(results, sql.format(out=out))
    assert list(out.iterdir()) == []
    assert sorted(p.name for p in results.iterdir()) == [CATALOG_NAME]
    assert _sha(results / CATALOG_NAME) == before


@pytest.mark.parametrize(
    "sql",
    [
        "SELECT * FROM read_text('/etc/hostname')",
        "SELECT * FROM read_csv('/etc/passwd')",
        "SELECT * FROM glob('/etc/*')",
        "SELECT * FROM 'https://example.com/x.parquet'",
    ],
)
def test_a_select_cannot_read_files_or_the_network(sql: str, results: Path) -> None:
    with pytest.raises(CatalogError, match="query failed"):
        query(results, sql)


@pytest.mark.parametrize(
    "sql",
    [
        "SELECT flight_id, overall FROM flights",
        "  -- a comment\n  WITH f AS (SELECT * FROM flights) SELECT flight_id FROM f",
        "DESCRIBE flights",
        "SHOW TABLES",
        "(SELECT flight_id FROM flights)",
    ],
)
def test_read_only_queries_run(sql: str, results: Path) -> None:
    _, rows = query(results, sql)
    assert rows


def test_cli_refuses_with_one_line(
    results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "x.csv"
    with pytest.raises(SystemExit) as exit_info:
        main(["catalog", str(results), f"COPY flights TO '{target}'"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith(f"navcert: error: {results}")
    assert "COPY" in err and not target.exists()
