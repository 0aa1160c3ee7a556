"""The one C extension, built with the package (everything else is in ``pyproject.toml``):
the DataFlash reader's fast paths, ``ingest.ardupilot._walk`` (the record walk and the header
search; see ``ingest/ardupilot/walk.py`` and ``native.py``).
Optional: where it cannot be compiled the package installs without it, and the NumPy scanner
reads every log."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "ingest.ardupilot._walk",
            ["ingest/ardupilot/_walk.c"],
            optional=True,
            extra_compile_args=["-O2"],
        )
    ]
)
