"""``navcert config show`` and ``navcert config init``: the run configuration."""

from __future__ import annotations

import json
from pathlib import Path

import click

from navcert.config import load_run_config
from report import ConfigError


@click.group("config")
def config() -> None:
    """The run configuration: one TOML file of every assumption behind a report (acceptance
    criteria, INS class, estimator priors, alignment, reference accuracy, roles)."""


@config.command("show")
@click.option(
    "--config",
    "config_path",
    type=click.Path(path_type=Path),
    default=None,
    help="Run configuration (or criteria) TOML; default: the built-in configuration.",
)
@click.option("--json", "as_json", is_flag=True, help="JSON, as report.json's config.resolved.")
def show(config_path: Path | None, as_json: bool) -> None:
    """Print the resolved configuration (the file over the built-in defaults) and its sha256.

    The TOML printed is itself a valid configuration file.
    """
    from navcert.config.template import to_toml

    cfg = load_run_config(config_path)
    if as_json:
        payload = {"path": cfg.path, "config_sha256": cfg.sha256, "config": cfg.document}
        click.echo(json.dumps(payload, indent=2, ensure_ascii=False))
        return
    click.echo(f"# resolved from {cfg.path}\n# config_sha256 = {cfg.sha256}")
    click.echo(to_toml(cfg.document), nl=False)


@config.command("init")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--force", is_flag=True, help="Overwrite FILE if it exists.")
def init(file: Path, force: bool) -> None:
    """Write a commented default configuration to FILE (refused if FILE exists)."""
    from navcert.config.template import init_text
    from report import atomic_write_bytes

    if file.exists() and not force:
        raise ConfigError(f"{file}: already exists; give --force to overwrite it")
    atomic_write_bytes(file, init_text().encode("utf-8"))
    click.echo(f"wrote {file}")
