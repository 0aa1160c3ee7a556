"""``navcert batch``, ``navcert catalog`` and ``navcert campaign``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from navcert.batch.campaign import write_campaign
from navcert.batch.catalog import query
from navcert.batch.runner import BatchOptions, run_batch
from navcert.cli.values import parse_gains, parse_lever_arm
from navcert.pipeline import INS_KINDS, MODELS, VERTICAL_MODELS


@click.command()
@click.argument("archive", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option(
    "--out",
    "results",
    required=True,
    type=click.Path(path_type=Path),
    help="Results folder (per-flight outputs, catalog.duckdb, summary.json).",
)
@click.option(
    "--config",
    "config_path",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Run configuration TOML of the whole archive (criteria, estimator, alignment, …; "
    "default: navigation grade, built-in settings). A flights.toml entry's own settings win.",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Parallel worker processes (default: number of CPUs).",
)
@click.option(
    "--scheduler",
    default=None,
    metavar="tcp://HOST:PORT",
    help="Run on an existing Dask distributed scheduler instead of local processes.",
)
@click.option(
    "--model",
    type=click.Choice(MODELS),
    default=None,
    help="Error model of every flight (default: [estimator] model, auto).",
)
@click.option(
    "--offset",
    type=float,
    default=None,
    help="Given INS → reference clock offset [s] of every flight ([alignment] given_offset_s).",
)
@click.option(
    "--lever-arm",
    callback=parse_lever_arm,
    default=None,
    help="INS → GNSS antenna lever arm X,Y,Z [m], body FRD, of every flight (a manifest "
    "entry's [flight.alignment] lever_arm_b_m wins).",
)
@click.option(
    "--ins-kind",
    type=click.Choice(INS_KINDS),
    default=None,
    help="State the INS solution kind of every flight (a manifest entry's ins_kind wins). "
    "Default: judged per flight from provenance and data.",
)
@click.option(
    "--vertical",
    type=click.Choice(VERTICAL_MODELS),
    default=None,
    help="Every flight's INS vertical channel, as for process (a manifest entry's vertical "
    "wins). Default: the criteria file's [vertical], else identified per flight.",
)
@click.option(
    "--vertical-gains",
    callback=parse_gains,
    default=None,
    help="Stated vertical-loop gains K1,K2,K3 of every flight, as for process (a manifest "
    "entry's vertical_gains wins).",
)
@click.option(
    "--allow-outside",
    is_flag=True,
    help="Let flights.toml name files outside ARCHIVE (refused by default).",
)
@click.option("--no-pdf", is_flag=True, help="Skip the PDF reports (faster).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def batch(
    archive: Path,
    results: Path,
    config_path: Path | None,
    workers: int | None,
    scheduler: str | None,
    model: str | None,
    offset: float | None,
    lever_arm: tuple[float, float, float] | None,
    ins_kind: str | None,
    vertical: str | None,
    vertical_gains: tuple[float, float, float] | None,
    allow_outside: bool,
    no_pdf: bool,
    quiet: bool,
) -> None:
    """Process every flight in ARCHIVE (a folder tree) in parallel, resumably.

    Flights come from ARCHIVE/flights.toml when present, else from the naming rule
    (<name>_ins.* + <name>_gnss.* pairs; any other log file is one flight). Flights whose
    inputs, configuration and navcert version are unchanged are skipped; a killed run can be
    rerun and finishes the rest. A bad flight fails alone, with its reason recorded.

    Exit status: 0 = every flight processed or skipped, 1 = at least one flight failed,
    2 = the batch itself could not run. (A flight's own result, pass / fail / inconclusive /
    not_applicable, is in the catalog and summary.json, not in the exit status.)
    """
    from navcert.cli.bars import Bar

    opts = BatchOptions(
        workers=workers or BatchOptions().workers,
        config_path=config_path,
        scheduler=scheduler,
        model=model,
        pdf=not no_pdf,
        progress=not quiet,
        ins_kind=ins_kind,
        vertical=vertical,
        vertical_gains=vertical_gains,
        allow_outside=allow_outside,
        lever_arm_b_m=lever_arm,
        offset_s=offset,
    )
    bar = Bar(total=0, unit="flight", disable=quiet, file=sys.stderr, desc="batch")

    def on_record(rec: dict[str, Any], done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.set_postfix_str(f"{rec['flight_id']}: {rec.get('last_action', rec['status'])}")
        bar.refresh()

    summary = run_batch(archive, results, opts, on_record=on_record)
    bar.close()
    click.echo(
        f"{summary.found} flights: {len(summary.processed)} processed, "
        f"{len(summary.skipped)} skipped, {len(summary.failed)} failed "
        f"({summary.wall_s:.1f} s)"
    )
    for fid in sorted(summary.overall):
        click.echo(f"  {fid}: {summary.overall[fid]}")
    for fid, why in sorted(summary.failed.items()):
        click.echo(f"  FAILED {fid}: {why}")
    click.echo(f"catalog: {results / 'catalog.duckdb'}   summary: {results / 'summary.json'}")
    sys.exit(summary.exit_code)


@click.command()
@click.argument("results", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.argument("sql")
@click.option("--csv", "as_csv", is_flag=True, help="Comma-separated output.")
def catalog(results: Path, sql: str, as_csv: bool) -> None:
    """Run one read-only query against the catalog of RESULTS (tables: runs, flights,
    inputs, estimates, verdicts, warnings, timings), e.g. navcert catalog out "SELECT
    flight_id, overall FROM flights". Only one SELECT, WITH ... SELECT, DESCRIBE or SHOW
    statement runs, and it can read no file but the catalog (no COPY, ATTACH, INSTALL...).
    """
    cols, rows = query(results, sql)
    if as_csv:
        import csv

        w = csv.writer(sys.stdout)
        w.writerow(cols)
        w.writerows(rows)
        return
    table = [[str(c) for c in cols], *[["" if v is None else str(v) for v in r] for r in rows]]
    widths = [max(len(row[i]) for row in table) for i in range(len(cols))]
    for j, row in enumerate(table):
        click.echo("  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)).rstrip())
        if j == 0:
            click.echo("  ".join("-" * w for w in widths))
    click.echo(f"({len(rows)} rows)")


@click.command()
@click.argument("results", type=click.Path(exists=True, file_okay=False, path_type=Path))
def campaign(results: Path) -> None:
    """Write RESULTS/campaign.html: trends of the estimates across flights, outcomes, outliers."""
    path = write_campaign(results)
    click.echo(f"wrote {path}")
