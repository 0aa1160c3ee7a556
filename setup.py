"""The package's C extensions, built with it (everything else is in ``pyproject.toml``):

- ``ingest.ardupilot._walk``: the DataFlash reader's fast paths (the record walk and the header
  search; see ``ingest/ardupilot/walk.py`` and ``native.py``);
- ``estimate._kernels``: the Kalman engine's kernels (see ``estimate/kernels.py``).

Both are optional: where one cannot be compiled the package installs without it, and the NumPy
scanner reads every log, numba's kernels run every filter. On an x86-64 machine with AVX2 (the
package is built where it runs, by ``setup.sh``) the kernels are compiled for x86-64-v3
(AVX2), ~1.2-1.5x faster on the 16-state products than for the baseline x86-64 (SSE2); set
``NAVCERT_PORTABLE_BUILD`` to build for any CPU of the architecture (a wheel for other
machines), and where the compiler refuses the option the build falls back to it. Neither
changes a number: no fused multiply-add (``-ffp-contract=off``) and no reordered sums (no
fast-math), so wider vectors give the same results. Not ``-march=native``: GCC 12 at -O3 with
this machine's AVX-512 miscompiled the 16-state Cholesky solve (wrong gains; caught by
``tests/test_kernels_c.py``), and ``estimate.kernels`` checks the built kernels against the
NumPy engine when it loads them for the same reason."""

import os
import platform
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

PORTABLE = ["-O3", "-ffp-contract=off"]


def _wider() -> list[str]:
    """x86-64-v3 where this machine has AVX2, FMA and BMI2 (Linux: /proc/cpuinfo), else none."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return []
    try:
        flags = set(Path("/proc/cpuinfo").read_text().split())
    except OSError:
        return []
    return ["-march=x86-64-v3"] if {"avx2", "fma", "bmi2"} <= flags else []


WIDER = _wider()


class BuildExt(build_ext):
    """Builds the kernels for x86-64-v3 where the CPU has it, portably where it has not or the
    compiler refuses."""

    def build_extension(self, ext: Extension) -> None:
        wider = ext.name == "estimate._kernels" and not os.environ.get("NAVCERT_PORTABLE_BUILD")
        if wider and WIDER:
            ext.extra_compile_args = PORTABLE + WIDER
            try:
                return super().build_extension(ext)
            except Exception as exc:  # any compiler failure: build portably
                print(f"estimate._kernels: {exc}; building without {' '.join(WIDER)}")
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
            depends=[f"estimate/_kernels_{h}.h" for h in ("filter", "linalg", "model", "smooth")],
            optional=True,
            extra_compile_args=list(PORTABLE),
        ),
    ],
)
