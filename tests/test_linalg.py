"""Tests of the small solves in plain floats (stratcli.linalg)."""

from __future__ import annotations

import numpy as np

from stratcli import linalg
from stratcli.linalg import solve3, solve_psd


def _system(rng: np.random.Generator, n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows A (n, k) and weights W (k,): M = A W A^T, some rows zero or repeated."""
    A = rng.normal(size=(n, k))
    if n > 1 and rng.random() < 0.4:
        A[int(rng.integers(n))] = 0.0  # a row nothing moves (a planar object's z)
    if n > 1 and rng.random() < 0.4:
        A[-1] = A[0] * rng.normal()  # two rows that say the same
    return A, rng.uniform(0.5, 2.0, size=k)


def test_the_step_is_the_least_squares_one_where_the_system_is_solvable() -> None:
    """For M = A W A^T and b in M's range (as a settle's or a push's rows give) the step
    W A^T y equals the one np.linalg.lstsq gives, rank deficient or not."""
    rng = np.random.default_rng(0)
    plain = 0
    for _ in range(2000):
        n, k = int(rng.integers(1, 7)), int(rng.integers(1, 8))
        A, w = _system(rng, n, k)
        M = (A * w) @ A.T
        b = M @ rng.normal(size=n)
        y = solve_psd(M, b)
        ref = np.linalg.lstsq(M, b, rcond=1e-9)[0]
        assert np.allclose((A * w).T @ y, (A * w).T @ ref, rtol=1e-7, atol=1e-9)
        plain += n <= linalg._MAX_PLAIN
    assert plain > 500  # the plain-float path, not only the fallback, was tested


def test_an_unsolvable_system_is_solved_in_the_least_squares_sense() -> None:
    """Where b is not in M's range the factorisation cannot solve the dropped rows and
    the least squares solve answers instead."""
    M = np.array([[1.0, 1.0], [1.0, 1.0]])  # two contact rows that say the same
    b = np.array([1.0, 3.0])  # ... asking for different things
    y = solve_psd(M, b)
    assert np.allclose(y, np.linalg.lstsq(M, b, rcond=1e-9)[0])
    assert linalg._plain(M.tolist(), b.tolist(), 1e-9) is None


def test_a_solvable_rank_deficient_system_takes_the_plain_path() -> None:
    """A planar object's contact rows: the z row is zero, and it is dropped, not a
    reason to fall back."""
    M = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.0], [0.0, 0.0, 0.0]])
    b = np.array([1.0, -1.0, 0.0])
    y = linalg._plain(M.tolist(), b.tolist(), 1e-9)
    assert y is not None
    assert y[2] == 0.0
    assert np.allclose(M @ np.array(y), b)


def test_the_point_pin_solve_matches_numpy() -> None:
    """`solve3` (the point pin's 3 x 3 solve in plain floats) gives what
    np.linalg.solve gives for (A + 1e-9 I) y = b, and None where that is not positive
    definite."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        J = rng.normal(size=(3, 7)) * rng.uniform(0.01, 1.0)
        A = J @ J.T
        b = rng.normal(size=3)
        y = solve3(A, *b.tolist())
        assert y is not None
        assert np.allclose(y, np.linalg.solve(A + 1e-9 * np.eye(3), b), rtol=1e-9, atol=1e-12)
    assert solve3(-np.eye(3), 1.0, 0.0, 0.0) is None
    assert solve3(np.diag([1.0, -1.0, 1.0]), 1.0, 0.0, 0.0) is None
