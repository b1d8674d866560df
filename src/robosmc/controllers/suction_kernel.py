"""The suction law's arithmetic in one compiled function (the 1 kHz fast path).

:class:`~robosmc.controllers.SuctionController` computes, every tick, the
rigorous bounds of :meth:`robosmc.uncertainty.ModelUncertainty.closed_loop`,
the margins of :func:`robosmc.design.gain_margins`, the exact gains (A5)
and the torque (35), (49). Written with NumPy they cost
~60 small array operations (~250 µs in Python for 7 joints); this module
does the same arithmetic in one Numba-compiled loop. The NumPy version
stays the reference: ``tests/test_suction.py`` checks that both give the
same torque, gains and margins, and the controller falls back to it
whenever the kernel reports a state it does not handle (status != 0).

Status codes: 0 done; 1 ``ρ(P) >= 1``; 2 some ``β_min <= 0``; 3 the gain
system (A5) not admissible. The caller then takes the NumPy path, which
raises or marks the certificate void as documented there.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _mm(A, B):
    """``A @ B`` by plain loops (faster than BLAS for the 3-7 dimensional matrices here)."""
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
def _mv(A, x):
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
def _perron_bound(B):
    """Smaller of the max row and column sums of a nonnegative matrix (>= its spectral radius)."""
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
    return min(r, c)


@njit(cache=True)
def _perron_upper(B):
    """An upper bound of the spectral radius of a nonnegative matrix, tightened by power iteration.

    Collatz-Wielandt: for any positive x, ``ρ(B) <= max_i (B x)_i / x_i``; the
    iteration drives the bound towards ρ. Stops as soon as it is below 1.
    """
    ub = _perron_bound(B)
    if ub < 1.0:
        return ub
    n = B.shape[0]
    x = np.ones(n)
    for _ in range(60):
        y = _mv(B, x) + 1e-300
        cur = 0.0
        for i in range(n):
            cur = max(cur, y[i] / x[i])
        ub = min(ub, cur)
        if ub < 1.0:
            return ub
        x = y / y.max() + 1e-12  # keep x positive
    return ub


@njit(cache=True)
def suction_law(M, M_used, h, R_d, h_d, w, d_max, first_order, u0, s, phi, kd, lam, eta, rho, dynamic):
    """Torque and exact gains (A3)-(A5) of one tick; see the module docstring for the status code.

    Returns ``(status, tau, k, kbar, beta, G, beta_min, perron)``.
    """
    n = M.shape[0]
    m = w.shape[0]
    Linv = np.ascontiguousarray(np.linalg.inv(M_used))
    Labs = np.abs(Linv)
    P = np.zeros((n, n))
    hsum = np.zeros(n)
    if first_order:
        dR = np.zeros((n, n))
        for d in range(m):
            dR += w[d] * np.abs(R_d[d])
            hsum += w[d] * np.abs(h_d[d])
        dR += np.abs(M_used - M)
        Q = _mm(Labs, dR)
        dh = _mv(Labs, hsum + d_max)
        perron_P = np.nan
    else:
        for d in range(m):
            P += w[d] * np.abs(_mm(Linv, R_d[d]))
            hsum += w[d] * np.abs(_mv(Linv, h_d[d]))
        P += np.abs(_mm(Linv, M_used - M))
        return _finish(M_used, h, Linv, P, hsum, d_max, u0, s, phi, kd, lam, eta, rho, dynamic)
    return _gains(M_used, h, Q, dh, perron_P, u0, s, phi, kd, lam, eta, rho, dynamic)


@njit(cache=True)
def _finish(M_used, h, Linv, P, hsum, d_max, u0, s, phi, kd, lam, eta, rho, dynamic):
    """The rigorous bounds from ``P``: ``Q = P (I - P)⁻¹``, ``dh = (I + Q)(hsum + |R̂⁻¹| d_max)``; then the gains."""
    n = P.shape[0]
    perron_P = _perron_upper(P)
    if perron_P >= 1.0:
        return 1, np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), perron_P
    Q = _mm(P, np.ascontiguousarray(np.linalg.inv(np.eye(n) - P)))
    v = hsum + _mv(np.abs(Linv), d_max)
    dh = v + _mv(Q, v)
    return _gains(M_used, h, Q, dh, perron_P, u0, s, phi, kd, lam, eta, rho, dynamic)


@njit(cache=True)
def _gains(M_used, h, Q, dh, perron_P, u0, s, phi, kd, lam, eta, rho, dynamic):
    """Margins (46)-(48) from ``Q``, the exact gains (A3)-(A5) and the torque."""
    n = Q.shape[0]
    bmin = np.empty(n)
    for i in range(n):
        bmin[i] = 1.0 - Q[i, i]
        if bmin[i] <= 0.0:
            return 2, np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), bmin, perron_P
    bmax = 2.0 - bmin
    beta = np.sqrt(bmax / bmin)
    G = 1.0 / np.sqrt(bmin * bmax)
    c = 2.0 / (beta + 1.0 / beta)
    zeta = (beta - 1.0 / beta) / (beta + 1.0 / beta)
    sat = np.empty(n)
    shift = np.zeros(n)
    for i in range(n):
        sat[i] = min(1.0, max(-1.0, s[i] / phi[i]))
        if dynamic:
            shift[i] = lam[i] * phi[i] / beta[i] - kd[i]
    kp = np.empty(n)
    B = np.zeros((n, n))
    for i in range(n):
        acc = zeta[i] * abs(u0[i]) + dh[i] + eta[i]
        for j in range(n):
            if j != i:
                acc += G[j] * Q[i, j] * abs(c[j] * u0[j] + shift[j] * sat[j])
                wa = min(1.0, max(-1.0, rho * s[j] / phi[j])) / rho  # ρ⁻¹ sat(ρ s/Φ)
                B[i, j] = beta[i] * Q[i, j] * G[j] * abs(wa)
        kp[i] = rho * beta[i] * acc
    perron = _perron_upper(B)
    if perron >= 1.0:
        return 3, np.zeros(n), np.zeros(n), np.zeros(n), beta, G, bmin, perron
    k = np.linalg.solve(np.eye(n) - B, kp)
    kbar = k + shift
    u = -G * (c * u0 + kbar * sat)
    tau = _mv(M_used, u) + h
    return 0, tau, k, kbar, beta, G, bmin, perron


@njit(cache=True)
def direction_matrices(J, I6, bodies, arm):
    """``R_d = J_lᵀ I_d J_l + arm_d`` for every direction d on body ``l = bodies[d]``."""
    m = I6.shape[0]
    n = J.shape[2]
    R_d = np.empty((m, n, n))
    for d in range(m):
        Jl = J[bodies[d]]
        R_d[d] = _mm(np.ascontiguousarray(Jl.T), _mm(I6[d], Jl)) + arm[d]
    return R_d


@njit(cache=True)
def _rigorous_P(Linv, J, I6, bodies, arm, h_d, w):
    """``P = Σ_d w_d |R̂⁻¹ R_d|`` and ``Σ_d w_d |R̂⁻¹ h_d|`` with ``R_d = J_lᵀ I_d J_l + diag(arm_d)``.

    ``R̂⁻¹ R_d = (R̂⁻¹ J_lᵀ)(I_d J_l) + R̂⁻¹ diag(arm_d)``: products of 7x6 and
    6x7 blocks, no ``R_d`` stored.
    """
    n = Linv.shape[0]
    m = w.shape[0]
    P = np.zeros((n, n))
    hsum = np.zeros(n)
    X = np.empty((n, 6))
    Y = np.empty((6, n))
    for d in range(m):
        Jl = J[bodies[d]]
        for i in range(n):
            for a in range(6):
                acc = 0.0
                for k in range(n):
                    acc += Linv[i, k] * Jl[a, k]
                X[i, a] = acc
        for a in range(6):
            for j in range(n):
                acc = 0.0
                for b in range(6):
                    acc += I6[d, a, b] * Jl[b, j]
                Y[a, j] = acc
        for i in range(n):
            acc_h = 0.0
            for j in range(n):
                acc = Linv[i, j] * arm[d, j, j]
                for a in range(6):
                    acc += X[i, a] * Y[a, j]
                P[i, j] += w[d] * abs(acc)
                acc_h += Linv[i, j] * h_d[d, j]
            hsum[i] += w[d] * abs(acc_h)
    return P, hsum


@njit(cache=True)
def suction_law_jacobians(M, M_used, h, J, I6, bodies, arm, h_d, w, d_max, first_order, u0, s, phi, kd, lam, eta,
                          rho, dynamic):
    """:func:`suction_law` with the direction matrices built from the body Jacobians here."""
    if first_order:
        return suction_law(M, M_used, h, direction_matrices(J, I6, bodies, arm), h_d, w, d_max, first_order, u0, s,
                           phi, kd, lam, eta, rho, dynamic)
    Linv = np.ascontiguousarray(np.linalg.inv(M_used))
    P, hsum = _rigorous_P(Linv, J, I6, bodies, arm, h_d, w)
    P += np.abs(_mm(Linv, M_used - M))  # the simplified (e.g. block-diagonal) model's known part of ΔR
    return _finish(M_used, h, Linv, P, hsum, d_max, u0, s, phi, kd, lam, eta, rho, dynamic)


@njit(cache=True)
def simplified_law(M_used, h, u0, s, phi, kd, lam, G, beta, c, zeta, rate_fb, rho, dynamic):
    """Torque and gains of the simplified law from the desired state's margins; ``(tau, k, kbar)``."""
    n = M_used.shape[0]
    u = np.empty(n)
    k = np.empty(n)
    kbar = np.empty(n)
    for i in range(n):
        k[i] = kd[i] + rho * beta[i] * zeta[i] * abs(rate_fb[i])
        kbar[i] = k[i] + (lam[i] * phi[i] / beta[i] - kd[i] if dynamic else 0.0)
        sat = min(1.0, max(-1.0, s[i] / phi[i]))
        u[i] = -G[i] * (c[i] * u0[i] + kbar[i] * sat)
    return _mv(M_used, u) + h, k, kbar


@njit(cache=True)
def layers_tick(cst, Ad, Bd, W, phi, kd, beta, lam, dt, dynamic):
    """The certificate now, then the certificate filter and Φ one sample on (λ constant).

    The same arithmetic as :class:`robosmc.design.BoundaryLayerBound` (``bound``
    then ``step``) and :func:`robosmc.design.dynamic_balance_step`. Returns
    ``(bounds (n, order), filter states, Φ)``.
    """
    n, m = cst.shape
    order = W.shape[1]
    bounds = np.empty((n, order))
    new_c = np.empty((n, m))
    new_phi = phi.copy()
    for j in range(n):
        for i in range(order):
            acc = W[j, i, 0] * phi[j]
            for q in range(m):
                acc += W[j, i, q + 1] * cst[j, q]
            bounds[j, i] = acc
        for a in range(m):
            acc = Bd[j, a] * phi[j]
            for b in range(m):
                acc += Ad[j, a, b] * cst[j, b]
            new_c[j, a] = acc
        if dynamic:
            target = beta[j] * kd[j] / lam[j]
            rate = lam[j] if phi[j] <= target else lam[j] / beta[j] ** 2
            new_phi[j] = target + (phi[j] - target) * np.exp(-rate * dt)
    return bounds, new_c, new_phi
