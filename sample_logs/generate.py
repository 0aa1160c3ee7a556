"""Regenerate sample_logs/ (same as ``.venv/bin/python -m sim.samples``).

Run from the repository root: ``.venv/bin/python sample_logs/generate.py [NAMES...]``.
The sample definitions live in :mod:`sim.samples`.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.samples import main  # noqa: E402 - after the path set-up

if __name__ == "__main__":
    main()
