"""navcert — flight-log post-processing for INS acceptance (command line, batch, catalog).

The pipeline stages are the top-level packages ``ingest`` → ``align`` → ``estimate`` →
``report``; this package sits above them and holds the command line and the batch runner.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("navcert")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
