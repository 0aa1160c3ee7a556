"""The package's C extensions, built with it (everything else is in ``pyproject.toml``):

- ``ingest.ardupilot._walk``: the DataFlash reader's fast paths (the record walk and the header
  search; see ``ingest/ardupilot/walk.py`` and ``native.py``);
- ``estimate._kernels``: the Kalman engine's kernels (see ``estimate/kernels.py``).

Both are optional: where one cannot be compiled the package installs without it, and the NumPy
scanner reads every log, numba's kernels run every filter. The kernels are compiled for this
machine's CPU (``-march=native``: the package is built where it runs, by ``setup.sh``); set
``NAVCERT_PORTABLE_BUILD`` to build for any CPU of the architecture (a wheel for other
machines), and where the compiler refuses the option the build falls back to it. Neither changes
a number: no fused multiply-add (``-ffp-contract=off``) and no reordered sums (no fast-math), so
wider vectors give the same results."""

import os
import platform

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

PORTABLE = ["-O3", "-ffp-contract=off"]
NATIVE = ["-march=native"]
if platform.machine().lower() in ("x86_64", "amd64"):
    NATIVE.append("-mprefer-vector-width=256")  # AVX-512 clocks down; 256-bit was faster here


class BuildExt(build_ext):
    """Builds the kernels for this CPU, and again portably where the compiler refuses that."""

    def build_extension(self, ext: Extension) -> None:
        native = ext.name == "estimate._kernels" and not os.environ.get("NAVCERT_PORTABLE_BUILD")
        if native:
            ext.extra_compile_args = PORTABLE + NATIVE
            try:
                return super().build_extension(ext)
            except Exception as exc:
                print(f"estimate._kernels: {exc}; building without {' '.join(NATIVE)}")
                ext.extra_compile_args = list(PORTABLE)
        return super().build_extension(ext)


setup(
    cmdclass={"build_ext": BuildExt},
    ext_modules=[
        Extension(
            "ingest.ardupilot._walk",
            ["ingest/ardupilot/_walk.c"],
            optional=True,
            extra_compile_args=["-O2"],
        ),
        Extension(
            "estimate._kernels",
            ["estimate/_kernels.c"],
            depends=["estimate/_kernels_linalg.h"],
            optional=True,
            extra_compile_args=list(PORTABLE),
        ),
    ],
)
