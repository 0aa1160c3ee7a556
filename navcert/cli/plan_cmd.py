"""``navcert plan``: before the flight, which verdicts can it decide?

Example::

    navcert plan sample_logs/plans/straight_north.toml --out plan_demo
    navcert plan --from-log sample_logs/an148_20min/flight.bin --out plan_log

Writes ``plan.json`` and ``plan.html`` into DIR (atomically) and prints a summary. Exit status
0 when every criterion is predicted decidable, 1 when some are not, 2 on an error.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import click

from navcert import __version__

if TYPE_CHECKING:
    from plan import Outcome

PLAN_OUTPUTS = ("plan.json", "plan.html")
#: the alternatives' name of the straight leg equivalent to a log (``--from-log``)
EQUIV = "straight_equivalent"


@click.command(name="plan")
@click.argument(
    "plan_file", required=False, type=click.Path(exists=True, dir_okay=False, path_type=Path)
)
@click.option(
    "--out", "out_dir", required=True, type=click.Path(path_type=Path), help="output folder"
)
@click.option(
    "--config",
    "config",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="acceptance-criteria file (default: navigation-grade INS)",
)
@click.option(
    "--from-log",
    "from_log",
    type=click.Path(exists=True, path_type=Path),
    help="take the trajectory and the reference from a recorded flight",
)
@click.option(
    "--gnss",
    "gnss",
    type=click.Path(exists=True, path_type=Path),
    help="the reference log of --from-log, when a separate recorder made it",
)
@click.option(
    "--probability",
    default=0.9,
    show_default=True,
    type=click.FloatRange(0.0, 1.0),
    help="a criterion is decidable when its verdict is decided with this probability",
)
@click.option("--no-advice", is_flag=True, help="skip the alternatives and the addition search")
@click.option("--quiet", is_flag=True, help="no summary on stdout")
def plan(
    plan_file: Path | None,
    out_dir: Path,
    config: Path | None,
    from_log: Path | None,
    gnss: Path | None,
    probability: float,
    no_advice: bool,
    quiet: bool,
) -> None:
    """Predict, before the flight, the σ of every estimate and criterion and whether each
    verdict will be decidable; compare standard alternatives and find the shortest addition."""
    from navcert.config import load_run_config
    from plan import (
        PlanResult,
        compare,
        equivalent_plan,
        load_plan,
        nominal_pair,
        pair_from_log,
        plan_html,
        plan_json_bytes,
        predict,
        run_priors,
        shortest_addition,
        summary_text,
    )
    from report import atomic_write_dir

    if (plan_file is None) == (from_log is None):
        raise click.UsageError("give a PLAN_FILE or --from-log FILE (one of the two)")
    if gnss is not None and from_log is None:
        raise click.UsageError("--gnss goes with --from-log")
    t0 = time.perf_counter()
    run_config = load_run_config(config)  # a run configuration or a criteria-only file
    criteria, options = run_config.criteria, run_config.estimator
    notes = [
        "σ are the estimator's (3-D model, the configuration's vertical channel; an identified "
        "loop's gain uncertainty, which widens accel_bias_z, is not predicted) with the model "
        "fitting the flight (σ scale 1).",
    ]
    alternatives: tuple[Outcome, ...] = ()
    addition = None
    if plan_file is not None:
        fp = load_plan(plan_file)
        pri = run_priors(criteria, options, fp.ins_class_si)
        pred = predict(nominal_pair(fp), pri.options, criteria, pri.ins_class_si, probability)
        if not no_advice:
            alternatives = tuple(compare(fp, pri.options, criteria, pri.ins_class_si, probability))
            addition = shortest_addition(fp, pri.options, criteria, pri.ins_class_si, probability)
            notes.append(
                "Alternatives and additions are evaluated at 1 Hz (slightly conservative σ)."
            )
        name, path, source, rate = fp.name, str(plan_file), "plan", fp.reference.rate_hz
    else:
        assert from_log is not None
        pri = run_priors(criteria, options)
        pair = pair_from_log(from_log, gnss, eval_rate_hz=None)
        pred = predict(pair, pri.options, criteria, pri.ins_class_si, probability)
        eq, eq_notes = equivalent_plan(pair, from_log.name, str(from_log))
        name, path, source, rate = from_log.name, str(from_log), "log", eq.reference.rate_hz
        notes += [
            "Trajectory, reference epochs and stated accuracies from the logs. The prediction is "
            "for a free INS of the class flying this trajectory: the recorded INS solution's "
            "own kind (free, corrected or GNSS-fused) is not judged here.",
            *eq_notes,
        ]
        if not no_advice:
            alternatives = tuple(
                compare(eq, pri.options, criteria, pri.ins_class_si, probability, with_plan=EQUIV)
            )
            notes.append(
                f"Alternatives of the same duration ({EQUIV}: {eq.name}, and the standard "
                "patterns built from it) are simulated from the log's start at its median "
                "ground speed and reference accuracy, evaluated at 1 Hz (slightly conservative "
                "σ); no addition is searched after a recorded trajectory."
            )
    cfg = {
        "path": criteria.path,
        "sha256": criteria.sha256,
        "name": criteria.name,
        "confidence": criteria.confidence,
        "k": criteria.k,
        "probability": probability,
        "ins_class": {k: float(v) for k, v in pri.ins_class_si.items()},
        "vertical": options.vertical,
        "elapsed_s": round(time.perf_counter() - t0, 3),
    }
    result = PlanResult(
        name, path, source, rate, pred, alternatives, addition, cfg, tuple(notes), __version__
    )
    files = {"plan.json": plan_json_bytes(result), "plan.html": plan_html(result).encode("utf-8")}
    atomic_write_dir(out_dir, files, allowed_existing=PLAN_OUTPUTS)
    if not quiet:
        click.echo(summary_text(result))
    sys.exit(0 if pred.all_decidable else 1)
