"""Small dense solves in plain floats.

The planner solves many systems of a few unknowns (a settle's contact rows, a push's
cone corrections, a contact normal's part within the object's motions). At that size
`np.linalg.lstsq` costs about 14 microseconds a call on this project's machine, nearly
all of it in its wrapper; a Cholesky factorisation in Python floats costs 5.5 at two
unknowns and 8 at three (a 3 x 3 with a zero row).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["solve_psd"]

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
