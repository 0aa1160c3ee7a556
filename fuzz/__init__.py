"""fuzz — mutation fuzzing of :func:`ingest.read_log`, structure-aware per format.

:mod:`fuzz.seeds` writes small seed logs in the five formats (from :mod:`sim`, with the
compression variants the readers support); :mod:`fuzz.mutators` derives mutants from them
(generic byte edits plus mutators that know each format's length/size fields, chunk
compression, FMT records, MAVLink frames and ``metadata.yaml`` types); :mod:`fuzz.runner`
reads each mutant in a child process under a timeout and an address-space limit and
classifies the outcome (:class:`fuzz.runner.Outcome`). The CI subset is
``tests/test_fuzz_ingest.py``; long runs are ``python -m fuzz`` (see :mod:`fuzz.__main__`).
"""

from fuzz.mutators import MUTATORS, Mutant, mutants
from fuzz.runner import Outcome, Result, run_mutant
from fuzz.seeds import Seed, write_seeds

__all__ = [
    "MUTATORS",
    "Mutant",
    "Outcome",
    "Result",
    "Seed",
    "mutants",
    "run_mutant",
    "write_seeds",
]
