"""Click callbacks that parse the option values ``navcert process`` and ``navcert batch`` share."""

from __future__ import annotations

import click


def parse_lever_arm(
    ctx: click.Context, param: click.Parameter, value: str | None
) -> tuple[float, ...] | None:
    """``--lever-arm X,Y,Z`` [m, body FRD] → (x, y, z); None: the configuration's value."""
    if value is None:
        return None  # the configuration's ([alignment] lever_arm_b_m)
    parts = value.split(",")
    try:
        xyz = tuple(float(p) for p in parts)
    except ValueError:
        xyz = ()
    if len(xyz) != 3:
        raise click.BadParameter(f"expected X,Y,Z in metres (body FRD), got {value!r}")
    return xyz


def parse_gains(
    ctx: click.Context, param: click.Parameter, value: str | None
) -> tuple[float, float, float] | None:
    """``--vertical-gains K1,K2,K3`` (k1 [1/s], k2 [1/s²], k3 [1/s³], each ≥ 0) → a tuple;
    None: identified or the configuration's."""
    if value is None:
        return None
    try:
        k = tuple(float(p) for p in value.split(","))
    except ValueError:
        k = ()
    if len(k) != 3 or min(k) < 0.0:
        raise click.BadParameter(
            f"expected K1,K2,K3 (k1 [1/s], k2 [1/s²], k3 [1/s³], each ≥ 0), got {value!r}"
        )
    return (k[0], k[1], k[2])


__all__ = ["parse_gains", "parse_lever_arm"]
