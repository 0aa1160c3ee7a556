"""``python -m navcert`` runs the command line."""

from navcert.cli import run

run()
