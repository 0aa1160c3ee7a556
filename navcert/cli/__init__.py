"""The ``navcert`` command line: one click group whose commands live in their own modules.

Commands are imported only when invoked (``LazyGroup``), so ``navcert inspect`` never pays
for importing the estimator or the report writer. Every :class:`~ingest.NavcertError` is
printed as one clear line on stderr, without a traceback, and exits with status 2.
"""

from __future__ import annotations

import atexit
import contextlib
import importlib
import os
import sys
from typing import Any, NoReturn

import click

from navbase.errors import NavcertError, one_line

#: command name -> "module:attribute" of its click command
COMMANDS: dict[str, str] = {
    "inspect": "navcert.cli.inspect_cmd:inspect",
    "export": "navcert.cli.inspect_cmd:export",
    "simulate": "navcert.cli.simulate_cmd:simulate",
    "plan": "navcert.cli.plan_cmd:plan",
    "sensitivity": "navcert.cli.sensitivity_cmd:sensitivity",
    "align": "navcert.cli.align_cmd:align",
    "process": "navcert.cli.process_cmd:process",
    "batch": "navcert.cli.batch_cmd:batch",
    "catalog": "navcert.cli.batch_cmd:catalog",
    "campaign": "navcert.cli.batch_cmd:campaign",
    "config": "navcert.cli.config_cmd:config",
}

#: command name -> its one-line summary for ``navcert --help`` (listing the commands imports
#: none of their modules; tests/test_startup.py checks these against the commands' own help)
SUMMARIES: dict[str, str] = {
    "align": "Align an INS with its GNSS reference: INS − GNSS differences in NED.",
    "batch": "Process every flight in ARCHIVE (a folder tree) in parallel, resumably.",
    "campaign": "Write RESULTS/campaign.html: trends of the estimates across flights.",
    "catalog": "Run one read-only query against the catalog of RESULTS.",
    "config": "The run configuration: show the resolved one, write a commented default.",
    "export": "Write FILE's canonical streams as Parquet (and CSV).",
    "inspect": "Summarise each log FILE: format, duration, streams, chosen roles.",
    "plan": "Predict, before the flight, the σ of every estimate and criterion.",
    "process": "Judge one flight's INS against a reference and write its report.",
    "sensitivity": "Sensitivity of position and tilt to each INS error source.",
    "simulate": "Simulate a flight and write its logs and truth files.",
}

#: exit status for "could not decide / unusable input / error"
EXIT_ERROR = 2


class LazyGroup(click.Group):
    """A click group that imports each command's module on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command list of ``--help`` from :data:`SUMMARIES`, without importing any."""
        rows = [(name, SUMMARIES.get(name, "")) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        return self._load(cmd_name)

    @staticmethod
    def _load(name: str) -> click.Command | None:
        target = COMMANDS.get(name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            if err.name == module_name:
                return None  # command not built in this version
            raise
        cmd = getattr(module, attr)
        assert isinstance(cmd, click.Command)
        return cmd


def _print_version(ctx: click.Context, param: click.Parameter, value: bool) -> None:
    """``--version``: click's own message, the version looked up only when asked."""
    if not value or ctx.resilient_parsing:
        return
    import navcert

    click.echo(f"navcert, version {navcert.__version__}")
    ctx.exit()


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option(
    "--version",
    is_flag=True,
    expose_value=False,
    is_eager=True,
    callback=_print_version,
    help="Show the version and exit.",
)
def cli() -> None:
    """navcert: how good is this INS, and which error source dominates?

    Reads INS and GNSS-reference recordings (.tlog, DataFlash .bin, MCAP, ROS 1/ROS 2 bags),
    aligns them, estimates tilt, gyro drift and accelerometer bias with a Kalman filter and
    RTS smoother, and writes acceptance reports.
    """


def main(argv: list[str] | None = None) -> Any:
    """Console entry point: run the group, turning navcert errors into one line and exit 2."""
    try:
        return cli.main(args=argv, prog_name="navcert", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("navcert: aborted", err=True)
        sys.exit(130)
    except click.ClickException as err:
        err.show()
        sys.exit(err.exit_code)
    except NavcertError as err:  # one line, control characters escaped
        click.echo(f"navcert: error: {one_line(err, limit=2000)}", err=True)
        sys.exit(EXIT_ERROR)
    except KeyboardInterrupt:
        click.echo("navcert: interrupted", err=True)
        sys.exit(130)


#: commands that leave nothing to tidy at exit (their outputs written atomically and fsync'ed,
#: no database, no child process): after them the console entry skips the interpreter's
#: teardown of its modules, ~0.4-0.7 s per process (numba's compiled kernels, matplotlib,
#: pandas), which a batch of hundreds of flights or a script calling navcert per flight pays
FAST_EXIT_COMMANDS = frozenset({"process", "inspect"})


def run() -> NoReturn:
    """The console entry point (``navcert``, ``python -m navcert``): :func:`main`, then exit
    with its status. After a command of :data:`FAST_EXIT_COMMANDS` the streams are flushed
    and the ``atexit`` handlers run, then the process leaves without tearing its modules down
    (``os._exit``). :func:`main` itself (what tests and scripts call) never does that.

    ``process`` starts with the garbage collector paused (:func:`navcert.stages.
    pause_collection`: its imports leave no garbage to find); the pipeline resumes it. Its
    process, which exits after its one flight, also keeps the memory it frees for reuse and
    gives NumPy ordinary pages (:mod:`navbase.pages`, as the forked workers do): a 3-hour
    flight's run spends ~0.45 s less in the kernel, for ~20 MiB more at its peak."""
    command = next((a for a in sys.argv[1:] if not a.startswith("-")), None)
    if command == "process":
        from navbase.pages import keep_freed_memory, small_pages
        from navcert.stages import pause_collection

        pause_collection()
        keep_freed_memory()
        small_pages()
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if not isinstance(exc.code, int | None):
            print(exc.code, file=sys.stderr)
    if command in FAST_EXIT_COMMANDS:
        _leave(code)
    sys.exit(code)


def _leave(code: int) -> NoReturn:
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    run_exitfuncs = getattr(atexit, "_run_exitfuncs", None)
    if run_exitfuncs is not None:
        run_exitfuncs()  # logging's flush, coverage's data, concurrent.futures' joins
    os._exit(code)


if __name__ == "__main__":
    run()
