"""``navcert align``: put an INS and its GNSS reference on one time base and frame.

Reads the INS (and IMU) from ``--ins`` and the reference from ``--gnss`` (or from the same
file), runs :func:`align.align`, writes ``differences.parquet`` and ``alignment.json`` into
``--out`` and prints a short summary (clock relation, epochs, gaps, warnings).
"""

from __future__ import annotations

from pathlib import Path

import click

from align import AlignOptions, write_alignment
from align import align as run_align
from ingest import RoleOverrides, load_flight


def _lever(text: str | None) -> tuple[float, float, float]:
    if not text:
        return (0.0, 0.0, 0.0)
    parts = text.replace(" ", "").split(",")
    try:
        x, y, z = (float(p) for p in parts)
    except ValueError:
        raise click.BadParameter(
            f"expected three numbers X,Y,Z in metres (body FRD), got {text!r}",
            param_hint="--lever-arm",
        ) from None
    return (x, y, z)


@click.command("align")
@click.option(
    "--ins",
    "ins_path",
    required=True,
    type=click.Path(exists=True, path_type=Path),
    help="Log holding the INS solution (any supported format).",
)
@click.option(
    "--gnss",
    "gnss_path",
    type=click.Path(exists=True, path_type=Path),
    help="Log holding the GNSS reference, when it is another file.",
)
@click.option(
    "--offset",
    "offset_s",
    type=float,
    default=None,
    metavar="S",
    help="Clock offset INS → reference in s (skips the estimation; reported as given).",
)
@click.option(
    "--drift-ppm",
    type=float,
    default=None,
    metavar="PPM",
    help="Clock drift INS → reference in ppm (fixed; the offset is still estimated "
    "unless --offset is given).",
)
@click.option(
    "--lever-arm",
    "lever_arm",
    default=None,
    metavar="X,Y,Z",
    help="INS reference point → GNSS antenna in body FRD, metres.",
)
@click.option(
    "--max-gap",
    "max_gap_s",
    type=float,
    default=1.0,
    show_default=True,
    metavar="S",
    help="No INS interpolation across longer INS gaps.",
)
@click.option(
    "--min-fix",
    "min_fix",
    type=int,
    default=3,
    show_default=True,
    help="Lowest usable fix type (MAVLink numbering: 3 = 3D, 6 = RTK fixed).",
)
@click.option(
    "--max-sigma-h",
    "max_sigma_h_m",
    type=float,
    default=50.0,
    show_default=True,
    metavar="M",
    help="Reject reference epochs whose stated accuracy is worse.",
)
@click.option(
    "--search",
    "search_s",
    type=float,
    default=10.0,
    show_default=True,
    metavar="S",
    help="Half-width of the clock-offset search around the nominal clocks.",
)
@click.option(
    "--ins-topic",
    multiple=True,
    metavar="NAME",
    help="Message type / topic for the INS role (repeatable).",
)
@click.option(
    "--gnss-topic",
    multiple=True,
    metavar="NAME",
    help="Message type / topic for the GNSS role (repeatable).",
)
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(path_type=Path),
    help="Folder for differences.parquet and alignment.json.",
)
def align_cmd(
    ins_path: Path,
    gnss_path: Path | None,
    offset_s: float | None,
    drift_ppm: float | None,
    lever_arm: str | None,
    max_gap_s: float,
    min_fix: int,
    max_sigma_h_m: float,
    search_s: float,
    ins_topic: tuple[str, ...],
    gnss_topic: tuple[str, ...],
    out_dir: Path,
) -> None:
    """Align an INS with its GNSS reference: INS − GNSS differences in NED on GPS time."""
    opts = AlignOptions(
        given_offset_s=offset_s,
        given_drift_ppm=drift_ppm,
        lever_arm_b_m=_lever(lever_arm),
        max_interp_gap_s=max_gap_s,
        min_fix_type=min_fix,
        max_sigma_h_m=max_sigma_h_m,
        max_offset_search_s=search_s,
    )
    gnss_names = tuple(gnss_topic) or None
    ins_roles = RoleOverrides(
        ins=tuple(ins_topic) or None, gnss=gnss_names if gnss_path is None else None
    )
    gnss_roles = RoleOverrides(gnss=gnss_names)
    log = load_flight(ins_path, gnss_path, ins_roles=ins_roles, gnss_roles=gnss_roles)
    pair = run_align(log, opts)
    pq, js = write_alignment(pair, out_dir)
    c = pair.clock
    click.echo(
        f"clock: offset {c.offset_s:+.4f} s ± {c.sigma_offset_s * 1e3:.2f} ms, drift "
        f"{c.drift_ppm:+.2f} ± {c.sigma_drift_ppm:.2f} ppm ({c.method}"
        + (f", ambiguity {c.ambiguity:.2f})" if c.method == "estimated" else ")")
    )
    click.echo(
        f"epochs: {int(pair.valid.sum())} valid of {len(pair)} over {pair.duration_s:.1f} s; "
        f"gaps: {len(pair.gaps)}; rejected: "
        + (", ".join(f"{k} {v}" for k, v in pair.rejected.items()) or "none")
    )
    for w in pair.warnings:
        click.echo(f"warning: {w}")
    click.echo(f"wrote {pq}")
    click.echo(f"wrote {js}")


align = align_cmd  # the name navcert.cli.COMMANDS points at
