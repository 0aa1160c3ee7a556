"""Imported first by the benchmarks that import navcert's packages: run as scripts, their own
folder is ``sys.path[0]`` and holds ``ingest.py``, ``align.py``, ``estimate.py``, ``plan.py``
(other benchmarks), which would shadow the packages of the same names. This takes that folder
off the path and puts the repository first."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != HERE]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
