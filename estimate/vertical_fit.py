"""Maximum-likelihood fit of a few parameters with batched likelihood evaluations.

Each step evaluates a small design around the current point in one batched pass (centre, ±h on
each axis, +h on each pair: 1 + 2p + p(p−1)/2 points), fits the quadratic through them
(gradient and Hessian by finite differences) and takes a trust-region Newton step (the exact
maximiser of the quadratic within the radius; the radius grows after good steps and shrinks
after poor or rejected ones). Several model orders advance in lock-step in the same passes; an
order whose optimistic maximum cannot come within :data:`MODEL_MARGIN` of the best BIC score
is stopped early. Used by ``estimate.vertical`` for the INS's vertical loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

#: largest and smallest finite-difference step of the quadratic fit [ln units, i.e. relative];
#: between them the step follows the current curvature, one σ per parameter (1/√−H_ii), so that
#: the fit stays inside the quadratic region of a sharp likelihood
FD_STEP = 0.05
FD_STEP_MIN = 1e-3
#: trust-region radius of the first Newton step [ln units]
RADIUS0 = 0.7
#: batched passes of the Newton iteration at most
MAX_PASSES = 12
#: stop when the quadratic model predicts less than this gain in ln L
PRED_TOL = 0.02
#: models this far below the best BIC score (ln units; weight e^−3 = 5 %) are left out
MODEL_MARGIN = 3.0


def design(theta: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Centre, ±h_i on each axis, +(h_i, h_j) on each pair: (1 + 2p + p(p−1)/2, p) points."""
    p = theta.size
    pts = [theta.copy()]
    for i in range(p):
        for s in (1.0, -1.0):
            q = theta.copy()
            q[i] += s * h[i]
            pts.append(q)
    for i in range(p):
        for j in range(i + 1, p):
            q = theta.copy()
            q[i] += h[i]
            q[j] += h[j]
            pts.append(q)
    return np.array(pts)


def quadratic(f: np.ndarray, p: int, h: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(f0, gradient, Hessian) from the values at :func:`_design`'s points."""
    f0 = float(f[0])
    plus, minus = f[1 : 1 + 2 * p : 2], f[2 : 2 + 2 * p : 2]
    g = (plus - minus) / (2.0 * h)
    H = np.diag((plus - 2.0 * f0 + minus) / h**2)
    q = 1 + 2 * p
    for i in range(p):
        for j in range(i + 1, p):
            H[i, j] = H[j, i] = (f[q] - plus[i] - plus[j] + f0) / (h[i] * h[j])
            q += 1
    return f0, g, H


def tr_step(g: np.ndarray, H: np.ndarray, radius: float) -> np.ndarray:
    """Maximiser of gᵀs + ½ sᵀHs with |s| ≤ radius (eigen-decomposition, bisection on λ)."""
    e, V = np.linalg.eigh(-H)
    gv = V.T @ g

    def step(lam: float) -> np.ndarray:
        s: np.ndarray = V @ (gv / (e + lam))
        return s

    lo = max(0.0, -float(e.min())) + 1e-12 * max(1.0, float(np.abs(e).max()))
    if float(e.min()) > 0.0 and np.linalg.norm(step(0.0)) <= radius:
        return step(0.0)
    hi = lo + float(np.linalg.norm(g)) / radius + 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if np.linalg.norm(step(mid)) > radius:
            lo = mid
        else:
            hi = mid
    return step(hi)


@dataclass
class Track:
    """One model order's trust-region Newton iteration: ``theta`` the accepted point with
    ln L ``L``, gradient ``g`` and Hessian ``H`` there; ``trial`` the next point to evaluate."""

    order: int
    trial: np.ndarray
    theta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    L: float = -math.inf
    g: np.ndarray = field(default_factory=lambda: np.zeros(0))
    H: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    radius: float = RADIUS0
    pred: float = 0.0
    done: bool = False
    at_bound: bool = False
    passes: int = 0
    h: np.ndarray = field(default_factory=lambda: np.zeros(0))  # finite-difference steps
    lo: np.ndarray = field(default_factory=lambda: np.zeros(0))  # bounds [ln units]
    hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    newton: bool = False  # the last proposed step was the full Newton step (model's maximum)
    dominated: bool = False  # stopped: even its predicted maximum cannot win the order choice


def advance(t: Track, f: np.ndarray) -> None:
    """Take the design values at ``t.trial``; accept or shrink; propose the next trial."""
    p = t.trial.size
    f0, g, H = quadratic(f, p, t.h)
    if not np.all(np.isfinite(f)):
        f0 = -math.inf
    if f0 >= t.L:
        if math.isfinite(t.L) and t.pred > 0.0:
            ratio = (f0 - t.L) / t.pred
            step = float(np.linalg.norm(t.trial - t.theta))
            if ratio > 0.75 and step > 0.9 * t.radius:
                t.radius *= 2.0
            elif ratio < 0.25:
                t.radius = max(0.25 * step, 1e-3)
        t.theta, t.L, t.g, t.H = t.trial, f0, g, H
        curv = np.maximum(-np.diag(H), 1e-12)
        t.h = np.clip(1.0 / np.sqrt(curv), FD_STEP_MIN, FD_STEP)
    else:
        t.radius = max(0.25 * float(np.linalg.norm(t.trial - t.theta)), 1e-3)
    if not math.isfinite(t.L):
        t.done = True
        return
    s = tr_step(t.g, t.H, t.radius)
    t.newton = (
        bool(np.all(np.linalg.eigvalsh(-t.H) > 0.0)) and float(np.linalg.norm(s)) < 0.99 * t.radius
    )
    lo, hi = t.lo, t.hi
    trial = np.clip(t.theta + s, lo + FD_STEP, hi - FD_STEP)
    s = trial - t.theta
    t.pred = float(t.g @ s + 0.5 * s @ t.H @ s)
    if t.pred < PRED_TOL or float(np.linalg.norm(s)) < 1e-4:
        t.done = True
        t.at_bound = bool(np.any(np.abs(t.theta - lo) < 2 * FD_STEP + 1e-9)) or bool(
            np.any(np.abs(t.theta - hi) < 2 * FD_STEP + 1e-9)
        )
        return
    t.trial = trial


def _stop_dominated(tracks: list[Track], free: float, penalty: float) -> None:
    """Stop a track whose optimistic maximum (ln L + 2× the Newton step's predicted gain, BIC
    penalised) is :data:`MODEL_MARGIN` below another candidate's current score: it can neither
    be chosen nor weigh in the model average."""
    best = max([free] + [t.L - penalty * t.theta.size for t in tracks if t.theta.size])
    for t in tracks:
        if t.done or not t.newton:
            continue
        if t.L + 2.0 * t.pred - penalty * t.theta.size < best - MODEL_MARGIN:
            t.done = t.dominated = True


def optimise(
    evaluate: Callable[[Sequence[tuple[int, np.ndarray]]], np.ndarray],
    grid: Sequence[tuple[int, np.ndarray]],
    bounds: Mapping[int, np.ndarray],
    penalty: float,
) -> tuple[np.ndarray, list[Track]]:
    """Maximise ln L over each order's θ, starting from the best grid point of that order.

    ``evaluate`` maps candidates (order, θ) to ln L (b,) in one batched pass; ``grid`` the
    starting candidates (order 0 = no parameters); ``bounds`` (p, 2) per order, ln units;
    ``penalty`` per parameter (BIC). Returns the grid's ln L and one :class:`Track` per order
    with parameters: converged, or stopped once it cannot come within :data:`MODEL_MARGIN` of
    the best score.
    """
    L = evaluate(grid)
    free = max([float(v) for (o, _), v in zip(grid, L, strict=True) if o == 0], default=-math.inf)
    tracks: list[Track] = []
    for order in sorted(bounds):
        idx = [i for i, (o, _) in enumerate(grid) if o == order]
        if not idx:
            continue
        best = max(idx, key=lambda i: L[i])
        lo, hi = bounds[order][:, 0], bounds[order][:, 1]
        start = np.clip(grid[best][1], lo + FD_STEP, hi - FD_STEP)
        tracks.append(Track(order, start, h=np.full(start.size, FD_STEP), lo=lo, hi=hi))
    for _ in range(MAX_PASSES):
        active = [t for t in tracks if not t.done]
        if not active:
            break
        designs = [design(t.trial, t.h) for t in active]
        cands = [(t.order, q) for t, d in zip(active, designs, strict=True) for q in d]
        f = evaluate(cands)
        i = 0
        for t, d in zip(active, designs, strict=True):
            advance(t, f[i : i + len(d)])
            t.passes += 1
            i += len(d)
        _stop_dominated(tracks, free, penalty)
    return L, tracks
