"""Errors of the ``estimate`` stage."""

from __future__ import annotations

from navbase.errors import NavcertError


class EstimationError(NavcertError):
    """The estimator cannot produce a trustworthy answer (e.g. covariance lost definiteness)."""

    def __init__(self, reason: str, *, epoch: int | None = None, t_gps_s: float | None = None):
        self.epoch = epoch
        self.t_gps_s = t_gps_s
        where = ""
        if epoch is not None:
            where = f" at epoch {epoch}"
            if t_gps_s is not None:
                where += f" (GPS time {t_gps_s:.3f} s)"
        super().__init__(f"{reason}{where}")


class ModelError(NavcertError):
    """Invalid parameters for the paper's error model (e.g. an unstable gain set)."""
