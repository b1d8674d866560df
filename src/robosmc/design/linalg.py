"""Small dense linear algebra in plain loops, compiled: the suction law's 2-12 dimensional matrices.

At these sizes a LAPACK or BLAS call costs more in overhead than the
arithmetic, so the compiled tick does its products, solves and inverses
here; each is tested against NumPy's (``tests/test_suction_core.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def matmul(A, B):
    """``A @ B`` by plain loops (faster than BLAS for the 2-12 dimensional matrices here)."""
    n, k = A.shape
    m = B.shape[1]
    C = np.zeros((n, m))
    for i in range(n):
        for p in range(k):
            a = A[i, p]
            if a != 0.0:
                for j in range(m):
                    C[i, j] += a * B[p, j]
    return C


@njit(cache=True)
def matvec(A, x):
    """``A @ x`` by plain loops."""
    n, k = A.shape
    y = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for p in range(k):
            acc += A[i, p] * x[p]
        y[i] = acc
    return y


@njit(cache=True)
def solve_small(A, B):
    """``X`` with ``A X = B`` (``B``: (n, m)) by Gaussian elimination with partial pivoting, in plain loops: at
    the 2-12 dimensions here a LAPACK call costs more in overhead than the arithmetic. A zero pivot raises
    ``ZeroDivisionError`` (the simulator ends such a run as diverged)."""
    n, m = B.shape
    U = A.copy()
    X = B.copy()
    for c in range(n):
        p = c
        big = abs(U[c, c])
        for r in range(c + 1, n):
            if abs(U[r, c]) > big:
                big = abs(U[r, c])
                p = r
        if big == 0.0:
            raise ZeroDivisionError("singular matrix")
        if p != c:
            for j in range(n):
                U[c, j], U[p, j] = U[p, j], U[c, j]
            for j in range(m):
                X[c, j], X[p, j] = X[p, j], X[c, j]
        piv = U[c, c]
        for r in range(c + 1, n):
            f = U[r, c] / piv
            if f != 0.0:
                for j in range(c + 1, n):
                    U[r, j] -= f * U[c, j]
                for j in range(m):
                    X[r, j] -= f * X[c, j]
    for c in range(n - 1, -1, -1):
        for j in range(m):
            acc = X[c, j]
            for k in range(c + 1, n):
                acc -= U[c, k] * X[k, j]
            X[c, j] = acc / U[c, c]
    return X


@njit(cache=True)
def perron_bound(B):
    """An upper bound of the spectral radius ρ(B) of a nonnegative matrix, exact whenever it is >= 1.

    First the smaller of the largest row and column sums, then the
    Collatz-Wielandt bound ``max_i (B x)_i / x_i`` along a power iteration
    (each >= ρ(B) for ``x > 0``), stopping as soon as the bound is below 1;
    if it never gets there, the exact ρ(B) from the eigenvalues. So
    ``perron_bound(B) < 1`` exactly when ``ρ(B) < 1``: the test every
    caller makes, at the cost of a few row sums in the common case.
    """
    n = B.shape[0]
    r = 0.0
    c = 0.0
    for i in range(n):
        ri = 0.0
        ci = 0.0
        for j in range(n):
            ri += B[i, j]
            ci += B[j, i]
        r = max(r, ri)
        c = max(c, ci)
    ub = min(r, c)
    if ub < 1.0:
        return ub
    x = np.ones(n)
    for _ in range(60):
        y = matvec(B, x) + 1e-300
        cur = 0.0
        for i in range(n):
            cur = max(cur, y[i] / x[i])
        ub = min(ub, cur)
        if ub < 1.0:
            return ub
        x = y / y.max() + 1e-12  # keep x positive
    return np.abs(np.linalg.eigvals(B.astype(np.complex128))).max()


@njit(cache=True)
def cholesky(A):
    """The lower factor ``L`` of ``A = L Lᵀ`` for a symmetric positive-definite ``A`` (an inertia matrix), in
    plain loops; a NaN on the diagonal where ``A`` is not positive definite."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        d = A[j, j]
        for p in range(j):
            d -= L[j, p] * L[j, p]
        L[j, j] = np.sqrt(d) if d > 0.0 else np.nan
        for i in range(j + 1, n):
            v = A[i, j]
            for p in range(j):
                v -= L[i, p] * L[j, p]
            L[i, j] = v / L[j, j]
    return L


@njit(cache=True)
def spd_solve(A, b):
    """``A⁻¹ b`` for a symmetric positive-definite ``A`` (an inertia matrix) by Cholesky, in plain loops (no
    LAPACK call: faster for the 2-12 dimensional matrices here)."""
    n = A.shape[0]
    L = cholesky(A)
    y = np.empty(n)
    for i in range(n):
        v = b[i]
        for p in range(i):
            v -= L[i, p] * y[p]
        y[i] = v / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        v = y[i]
        for p in range(i + 1, n):
            v -= L[p, i] * x[p]
        x[i] = v / L[i, i]
    return x


@njit(cache=True)
def spd_inverse(A):
    """``A⁻¹`` of a symmetric positive-definite ``A`` as ``L⁻ᵀ L⁻¹`` from its Cholesky factor (half the work of
    :func:`solve_small` on the identity; exactly symmetric); :func:`solve_small` where the factor fails."""
    n = A.shape[0]
    L = cholesky(A)
    for i in range(n):
        if not L[i, i] > 0.0:
            return solve_small(A, np.eye(n))
    X = np.zeros((n, n))  # L⁻¹, lower triangular
    for j in range(n):
        X[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            v = 0.0
            for k in range(j, i):
                v -= L[i, k] * X[k, j]
            X[i, j] = v / L[i, i]
    out = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            v = 0.0
            for k in range(j, n):
                v += X[k, i] * X[k, j]
            out[i, j] = v
            out[j, i] = v
    return out
