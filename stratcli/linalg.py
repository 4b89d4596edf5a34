"""Small dense solves in plain floats.

The planner solves many systems of a few unknowns (a point pin's 3 x 3, a settle's
contact rows, a push's cone corrections, a contact normal's part within the object's
motions). At that size nearly all of `np.linalg.lstsq`'s cost is its wrapper, and a
Cholesky factorisation in Python floats is cheaper (docs/experiments/2026-12-22-small-solves.md).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["solve3", "solve_psd"]

_MAX_PLAIN = 4  # unknowns up to which the plain-float factorisation is the quicker


def solve_psd(M: np.ndarray, b: np.ndarray | list[float], rtol: float = 1e-9) -> np.ndarray:
    """A solution y (n,) of M y = b for a symmetric positive semi-definite M (n, n), in
    the least squares sense where there is none.

    Up to `_MAX_PLAIN` unknowns: Cholesky factors of M in plain floats, a pivot below
    `rtol` times M's largest diagonal entry dropped (its entry of y is 0), so that the
    factors are those of the largest positive definite principal block, taken greedily.
    Where M = A W A^T every solution y gives the same A^T y: for the least W-norm step
    W A^T y it is what `np.linalg.lstsq(M, b, rcond=rtol)` gives. Where the dropped rows
    are not solved too (b is not in M's range), and above `_MAX_PLAIN` unknowns, it is
    that least squares solve.
    """
    n = len(M)
    if n > _MAX_PLAIN:
        return np.linalg.lstsq(M, b, rcond=rtol)[0]
    y = _plain(M.tolist(), np.asarray(b, dtype=float).ravel().tolist(), rtol)
    if y is None:
        return np.linalg.lstsq(M, b, rcond=rtol)[0]
    return np.array(y)


def _plain(A: list[list[float]], bb: list[float], rtol: float) -> list[float] | None:
    """`solve_psd`'s factorisation on lists; None where b is not in the range of A."""
    n = len(A)
    dmax = 0.0
    for i in range(n):
        dmax = max(dmax, A[i][i])
    tol = rtol * dmax
    L = [[0.0] * n for _ in range(n)]
    kept: list[int] = []
    for j in range(n):
        Lj = L[j]
        s = A[j][j]
        for k in kept:
            s -= Lj[k] * Lj[k]
        if s <= tol or s <= 0.0:
            continue
        ljj = math.sqrt(s)
        Lj[j] = ljj
        for i in range(j + 1, n):
            Li = L[i]
            v = A[i][j]
            for k in kept:
                v -= Li[k] * Lj[k]
            Li[j] = v / ljj
        kept.append(j)
    z = [0.0] * n
    for t, j in enumerate(kept):
        Lj = L[j]
        v = bb[j]
        for k in kept[:t]:
            v -= Lj[k] * z[k]
        z[j] = v / Lj[j]
    y = [0.0] * n
    for t in range(len(kept) - 1, -1, -1):
        j = kept[t]
        v = z[j]
        for i in kept[t + 1 :]:
            v -= L[i][j] * y[i]
        y[j] = v / L[j][j]
    if len(kept) < n:
        scale = max(abs(v) for v in bb) + dmax * max(abs(v) for v in y)
        for j in range(n):
            if j not in kept:
                r = -bb[j]
                for k in kept:
                    r += A[j][k] * y[k]
                if abs(r) > 1e-7 * scale:
                    return None
    return y


def solve3(A: np.ndarray, b0: float, b1: float, b2: float) -> np.ndarray | None:
    """The solution of (A + 1e-9 I) y = b for a symmetric positive semi-definite 3 x 3 A,
    by its Cholesky factors in plain floats (np.linalg.solve costs tens of microseconds
    at this size); None where A + 1e-9 I is not positive definite."""
    (a00, a01, a02), (_a10, a11, a12), (_a20, _a21, a22) = A.tolist()
    a00 += 1e-9
    a11 += 1e-9
    a22 += 1e-9
    if a00 <= 0.0:
        return None
    l00 = math.sqrt(a00)
    l10, l20 = a01 / l00, a02 / l00
    d1 = a11 - l10 * l10
    if d1 <= 0.0:
        return None
    l11 = math.sqrt(d1)
    l21 = (a12 - l20 * l10) / l11
    d2 = a22 - l20 * l20 - l21 * l21
    if d2 <= 0.0:
        return None
    l22 = math.sqrt(d2)
    z0 = b0 / l00
    z1 = (b1 - l10 * z0) / l11
    z2 = (b2 - l20 * z0 - l21 * z1) / l22
    y2 = z2 / l22
    y1 = (z1 - l21 * y2) / l11
    y0 = (z0 - l10 * y1 - l20 * y2) / l00
    return np.array([y0, y1, y2])
