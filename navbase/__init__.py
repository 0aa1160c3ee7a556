"""navbase — the ground floor every navcert stage stands on; it imports nothing of the project.

Modules:

- :mod:`navbase.units` — named unit conversions, WGS-84 and the seed paper's constants;
- :mod:`navbase.errors` — :class:`NavcertError`, the root of every error navcert raises, and
  the helpers that fold a library's message into one printable line;
- :mod:`navbase.earth` — the WGS-84 Earth model: radii of curvature (with and without the
  height), the named normal-gravity models, Earth and transport rates, curvilinear offsets;
- :mod:`navbase.rotation` — scalar-first unit quaternions (Hamilton product, DCM, 3-2-1 Euler
  angles, rotation vectors, SLERP) and skew matrices, vectorised over (..., 4) / (..., 3);
- :mod:`navbase.files` — atomic file writes and the sha256 of inputs;
- :mod:`navbase.lazy` — the lazy package faces (PEP 562) every stage's ``__init__`` is built with;
- :mod:`navbase.cores` — how many cores one flight may use (``NAVCERT_CORES``, a batch worker's
  share) and the malloc-arena limit for its threads;
- :mod:`navbase.forked` — a function run in a forked child, its pickled result taken back (the
  caller keeps the fallback of doing the work itself).

Unlike the stages, navbase is a library of modules: other packages import its modules directly
(``from navbase.earth import radii_m``); its ``__init__`` is not a face.

Frames and units: NED navigation frame n, body FRD frame b, ``C_nb`` maps body to navigation;
SI units and radians inside, names carry the unit (``lat_rad``, ``h_m``, ``vel_ned_mps``).
"""

from navbase.errors import NavcertError

__all__ = ["NavcertError"]
