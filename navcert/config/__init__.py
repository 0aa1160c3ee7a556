"""The run configuration: one TOML file of every assumption, resolved, recorded, hashed.

``load_run_config(path, patches)`` → :class:`RunConfig` (:mod:`navcert.config.run`);
:func:`flag_patch` turns the command line's flags into a patch; ``navcert config show`` /
``navcert config init`` print the resolved configuration and write a commented default file
(:mod:`navcert.config.template`). Units: see :mod:`navcert.config.schema`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from navcert.config.run import (
    Patch,
    RunConfig,
    apply_patches,
    canonical_sha256,
    check_patch,
    default_document,
    load_run_config,
    merge,
    read_document,
    resolve,
)


def flag_patch(
    *,
    model: str | None = None,
    offset_s: float | None = None,
    lever_arm_b_m: Sequence[float] | None = None,
    ins_topics: Sequence[str] | None = None,
    gnss_topics: Sequence[str] | None = None,
    ins_kind: str | None = None,
    vertical: str | None = None,
    vertical_gains: Sequence[float] | None = None,
) -> dict[str, Any]:
    """The flags of ``navcert process`` / ``batch`` as a partial document (None: not given).

    ``lever_arm_b_m`` [m] body FRD, ``offset_s`` [s], ``vertical_gains`` (k1 [1/s],
    k2 [1/s²], k3 [1/s³]).
    """
    patch: dict[str, dict[str, Any]] = {}

    def put(section: str, key: str, value: Any) -> None:
        patch.setdefault(section, {})[key] = value

    if model is not None:
        put("estimator", "model", model)
    if offset_s is not None:
        put("alignment", "given_offset_s", float(offset_s))
    if lever_arm_b_m is not None:
        put("alignment", "lever_arm_b_m", [float(x) for x in lever_arm_b_m])
    if ins_topics:
        put("roles", "ins_topic", list(ins_topics))
    if gnss_topics:
        put("roles", "gnss_topic", list(gnss_topics))
    if ins_kind is not None:
        put("solution", "kind", ins_kind)
    if vertical is not None:
        put("vertical", "model", vertical)
    if vertical_gains is not None:
        k1, k2, k3 = (float(k) for k in vertical_gains)
        patch.setdefault("vertical", {}).update(k1_per_s=k1, k2_per_s2=k2, k3_per_s3=k3)
    return patch


__all__ = [
    "Patch",
    "RunConfig",
    "apply_patches",
    "canonical_sha256",
    "check_patch",
    "default_document",
    "flag_patch",
    "load_run_config",
    "merge",
    "read_document",
    "resolve",
]
