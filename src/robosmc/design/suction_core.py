"""The suction law's arithmetic, each equation written once (S85 §3, Appendix; docs/theory.md §3).

Every per-tick quantity of suction control is one function here: the
rigorous closed-loop bounds ``Q``, ``dh`` (theory §3.2), the margins
(46)-(48), the gain numerator ``k'`` (A4), the gain matrix of (A5), the
exact gains ``A k = k'`` (A5), the simplified gains (corrected (50)), the
``k̄ - k`` shift of the dynamic balance (27), the torque (35), (49), the
dynamic balance update (28)-(29), the certificate filter and an upper
bound of a Perron root. :func:`simplified_tick` and :func:`rigorous_tick`
chain them into one whole tick (one compiled call at 1 kHz), recording
into one row (:data:`ROW_SIGNALS`).

They are Numba functions (the 1 kHz path of
:class:`~robosmc.controllers.SuctionController`), and they are also the
readable reference: the design functions of :mod:`robosmc.design.bounds`
and :mod:`robosmc.design.suction` call the same functions, and with
``NUMBA_DISABLE_JIT=1`` every one of them runs as plain Python
(``tests/test_suction_core.py`` checks that the interpreted and the
compiled controller give the same torques). Nothing here is derived twice.

Status codes returned by the law functions: 0 done; 1 ``ρ(P) >= 1`` (the
declared set cannot be bounded at that state); 2 some ``β_min <= 0``
(condition (45) fails); 3 the gain system (A5) is not admissible and
scaling was not allowed; 4 it was not admissible and was scaled at that
state alone (Remark 2 applied pointwise: no guarantee at that tick).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..uncertainty import friction_torque, torque_error
from .surface import surface_terms

DONE, UNBOUNDED, BETA_MIN, INADMISSIBLE, SCALED = 0, 1, 2, 3, 4

#: The tables a tick reads, in this order along the first axis of one ``(9, ticks, n)`` array: the desired state,
#: ``ρ k(X_d)`` and the margins of the desired state.
DESIRED_ROWS = ("q_d", "qd_d", "qdd_d", "kd", "G", "beta", "c", "zeta", "beta_min")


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


# ----- closed-loop bounds (theory §3.2) -------------------------------------------------
@njit(cache=True)
def direction_sums(Linv, R_d, h_d, w):
    """``P = Σ_d w_d |R̂⁻¹ R_d|`` and ``Σ_d w_d |R̂⁻¹ h_d|`` from the direction matrices ``R_d``."""
    n = Linv.shape[0]
    P = np.zeros((n, n))
    hsum = np.zeros(n)
    for d in range(w.shape[0]):
        P += w[d] * np.abs(matmul(Linv, R_d[d]))
        hsum += w[d] * np.abs(matvec(Linv, h_d[d]))
    return P, hsum


@njit(cache=True)
def direction_torques(Y, bodies, links):
    """``h_d = Y(q, q̇, 0) φ_d`` (m, n) of directions that each live on one body (``l = bodies[d]``, parameters
    ``links[10 l:10 l + 10, d]``), from Pinocchio's joint-torque regressor ``Y`` (n, 10 n): ten columns each."""
    n = Y.shape[0]
    m = bodies.shape[0]
    h_d = np.empty((m, n))
    for d in range(m):
        o = 10 * bodies[d]
        for i in range(n):
            acc = 0.0
            for k in range(10):
                acc += Y[i, o + k] * links[o + k, d]
            h_d[d, i] = acc
    return h_d


@njit(cache=True, inline="always")  # inlined: a call per body cost 0.14 µs a tick on the Panda
def body_columns(LT, Jl, Xt):
    """For one body's local Jacobian ``J_l``: the width of its support (``J_l[:, j] = 0`` for ``j >= width``; on
    a serial chain the joints from the base to ``l``) and ``Xt = (R̂⁻¹ J_lᵀ)ᵀ`` over it, written into ``Xt``
    (``LT = R̂⁻ᵀ``; accumulated along rows, so that the sums do not wait on each other)."""
    n = Jl.shape[1]
    width = 0
    for j in range(n - 1, -1, -1):
        for a in range(6):
            if Jl[a, j] != 0.0:
                width = j + 1
                break
        if width > 0:
            break
    Xt[:, :] = 0.0  # Xt[a, i] = Σ_k R̂⁻¹[i, k] J_l[a, k]
    for k in range(width):
        Lk = LT[k]
        for a in range(6):
            c = Jl[a, k]
            Xa = Xt[a]
            for i in range(n):
                Xa[i] += c * Lk[i]
    return width


@njit(cache=True)
def jacobian_sums(Linv, J, I6, bodies, arm, h_d, w):
    """:func:`direction_sums` with ``R_d = J_lᵀ I_d J_l + diag(arm_d)`` never formed.

    ``R̂⁻¹ R_d = (R̂⁻¹ J_lᵀ)(I_d J_l) + R̂⁻¹ diag(arm_d)``: products of
    ``n x 6`` and ``6 x n`` blocks, for directions that each live on one
    body ``l = bodies[d]`` with spatial inertia ``I6[d]``. ``R̂⁻¹ J_lᵀ`` is
    formed once per body, and only over the columns where ``J_l`` is not
    zero (:func:`body_columns`).
    """
    n = Linv.shape[0]
    P = np.zeros((n, n))
    hsum = np.zeros(n)
    LT = np.ascontiguousarray(Linv.T)
    Xt = np.empty((6, n))  # (R̂⁻¹ J_lᵀ)ᵀ
    Yt = np.empty((n, 6))  # (I_d J_l)ᵀ
    last = -1
    width = n
    for d in range(w.shape[0]):
        l = bodies[d]
        Jl = J[l]
        if l != last:
            width = body_columns(LT, Jl, Xt)
            last = l
        # the 6-term sums written out as pairs: shorter dependency chains than a loop (1.3x faster here)
        Id = I6[d]
        for j in range(width):
            j0, j1, j2, j3, j4, j5 = Jl[0, j], Jl[1, j], Jl[2, j], Jl[3, j], Jl[4, j], Jl[5, j]
            for a in range(6):
                Yt[j, a] = ((Id[a, 0] * j0 + Id[a, 1] * j1) + (Id[a, 2] * j2 + Id[a, 3] * j3)
                            + (Id[a, 4] * j4 + Id[a, 5] * j5))
        wd, ad = w[d], arm[d]
        cols = width  # the columns of R̂⁻¹ R_d that can be nonzero: J_l's, and any with armature
        for j in range(width, n):
            if ad[j, j] != 0.0:
                cols = n
                break
        for i in range(n):
            x0, x1, x2, x3, x4, x5 = Xt[0, i], Xt[1, i], Xt[2, i], Xt[3, i], Xt[4, i], Xt[5, i]
            for j in range(cols):
                acc = Linv[i, j] * ad[j, j]
                if j < width:
                    y = Yt[j]
                    acc += (x0 * y[0] + x1 * y[1]) + (x2 * y[2] + x3 * y[3]) + (x4 * y[4] + x5 * y[5])
                P[i, j] += wd * abs(acc)
            acc_h = 0.0
            for j in range(n):
                acc_h += Linv[i, j] * h_d[d, j]
            hsum[i] += wd * abs(acc_h)
    return P, hsum


@njit(cache=True)
def rigorous_bounds(P, hsum, Linv, d_max):
    """``(status, ρ bound, Q, dh)``: ``Q = P (I - P)⁻¹ = (I - P)⁻¹ - I``, ``dh = (I + Q)(hsum + |R̂⁻¹| d_max)``
    (theory §3.2).

    Valid when ``ρ(P) < 1``; otherwise status 1 and zeros.
    """
    n = P.shape[0]
    rho = perron_bound(P)
    if rho >= 1.0:
        return UNBOUNDED, rho, np.zeros((n, n)), np.zeros(n)
    S = solve_small(np.eye(n) - P, np.eye(n))  # (I - P)⁻¹ = I + Q
    v = hsum + matvec(np.abs(Linv), d_max)
    dh = matvec(S, v)
    for i in range(n):
        S[i, i] -= 1.0
    return DONE, rho, S, dh


@njit(cache=True)
def first_order_bounds(Linv, dR, dh_plus):
    """The paper's §3.3 practice: ``L_i`` from ``R̂⁻¹``, ``Q = |R̂⁻¹| ΔR⁺``, ``dh = |R̂⁻¹| Δh⁺`` (not rigorous)."""
    Labs = np.abs(Linv)
    return matmul(Labs, dR), matvec(Labs, dh_plus)


# ----- margins and gains (S85 (46)-(48), (A1)-(A5)) -----------------------------------------
@njit(cache=True)
def margins(Q):
    """``(status, β_min, β, G, c, ζ)`` from ``|R⁻¹R̂ - I| <= Q`` (46)-(48); status 2 if some ``β_min <= 0``.

    ``β_i^min = 1 - Q_ii``, ``β_i^max = 1 + Q_ii`` (46), ``G_i = (β_min β_max)^(-1/2)`` (47),
    ``β_i = (β_max/β_min)^(1/2)`` (48), ``c_i = 2/(β_i + 1/β_i)``, ``ζ_i = (β_i - 1/β_i)/(β_i + 1/β_i)``.
    """
    n = Q.shape[0]
    bmin = np.empty(n)
    for i in range(n):
        bmin[i] = 1.0 - Q[i, i]
    for i in range(n):
        if bmin[i] <= 0.0:
            z = np.zeros(n)
            return BETA_MIN, bmin, z, z, z, z
    bmax = 2.0 - bmin
    beta = np.sqrt(bmax / bmin)
    G = 1.0 / np.sqrt(bmin * bmax)
    c, zeta = margin_constants(beta)
    return DONE, bmin, beta, G, c, zeta


@njit(cache=True)
def margin_constants(beta):
    """``(c, ζ)`` of a gain margin β (S85 eq. 10): ``c = 2/(β + 1/β)``, ``ζ = (β - 1/β)/(β + 1/β)``.

    With ``r = b/b̂ ∈ [1/β, β]``, ``|1 - r c| <= ζ``. Arrays or scalars.
    """
    return 2.0 / (beta + 1.0 / beta), (beta - 1.0 / beta) / (beta + 1.0 / beta)


@njit(cache=True)
def saturation(s, phi, rho):
    """``ρ⁻¹ sat(ρ s/Φ)`` per joint (``sat(s/Φ)`` for ρ = 1; Remark 2 of the Appendix)."""
    n = s.shape[0]
    w = np.empty(n)
    for i in range(n):
        w[i] = min(1.0, max(-1.0, rho * s[i] / phi[i])) / rho
    return w


@njit(cache=True)
def kbar_shift(lam, phi, beta, kd, dynamic):
    """``k̄ - k = λΦ/β - k(X_d)`` of the dynamic balance (27); zero for the static one."""
    if dynamic:
        return lam * phi / beta - kd
    return np.zeros(lam.shape[0])


@njit(cache=True)
def gain_numerator(Q, dh, beta, G, c, zeta, u0, w, shift, eta, rho):
    """``k'`` of (A4), times ρ (Remark 2):
    ``k'_i = ρ β_i (ζ_i|u_i0| + dh_i + Σ_{j≠i} G_j Δ_ij |c_j u_j0 + (k̄_j - k_j) w_j| + η_i)``, ``Δ_ij = Q_ij``.

    On the desired trajectory (``w = 0``, ``u0 = -q̈_d``) this is ``k(X_d)``, the corrected (50).
    """
    n = Q.shape[0]
    kp = np.empty(n)
    for i in range(n):
        acc = zeta[i] * abs(u0[i]) + dh[i] + eta[i]
        for j in range(n):
            if j != i:
                acc += G[j] * Q[i, j] * abs(c[j] * u0[j] + shift[j] * w[j])
        kp[i] = rho * beta[i] * acc
    return kp


@njit(cache=True)
def gain_matrix(Q, beta, G, w):
    """``I - A`` of (A5): ``B_ij = β_i Δ_ij G_j |w_j|`` for ``i ≠ j`` (``w = 1``: Remark 1's test matrix)."""
    n = Q.shape[0]
    B = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if j != i:
                B[i, j] = beta[i] * Q[i, j] * G[j] * abs(w[j])
    return B


@njit(cache=True)
def exact_gains(Q, dh, beta, G, c, zeta, u0, s, phi, shift, eta, rho, scale_inadmissible):
    """``(status, k, ρ bound of I - A)``: the exact gains ``A k = k'`` (A3)-(A5).

    ``A`` is admissible (all ``k_i > 0``) iff ``ρ(I - A) < 1`` (A's real
    eigenvalues positive: ``I - A >= 0``, the Metzler argument). If not, and
    ``scale_inadmissible``, ``I - A`` is divided by ``1.1 ρ`` at this state
    alone (status 4); else status 3.
    """
    n = Q.shape[0]
    kp = gain_numerator(Q, dh, beta, G, c, zeta, u0, saturation(s, phi, 1.0), shift, eta, rho)
    B = gain_matrix(Q, beta, G, saturation(s, phi, rho))
    perron = perron_bound(B)
    status = DONE
    if perron >= 1.0:
        if not scale_inadmissible:
            return INADMISSIBLE, np.zeros(n), perron
        B = B / (1.1 * perron)
        status = SCALED
    return status, solve_small(np.eye(n) - B, kp.reshape((n, 1)))[:, 0], perron


@njit(cache=True)
def simplified_gains(kd, beta, zeta, rate_fb, rho):
    """``k = ρ k(X_d) + ρ β ζ |λ̇ terms|``: (A2) on the desired trajectory (corrected (50); §3.3 Remark 2).

    ``kd`` is already ``ρ k(X_d)``.
    """
    return kd + rho * beta * zeta * np.abs(rate_fb)


@njit(cache=True)
def torque(M_used, h, G, c, u0, kbar, s, phi):
    """``τ = R̂ u + ĥ`` (35) with ``u_i = -G_i [c_i u_i0 + k̄_i sat(s_i/Φ_i)]`` (49)."""
    u = -G * (c * u0 + kbar * saturation(s, phi, 1.0))
    return matvec(M_used, u) + h


# ----- one tick of the exact law ---------------------------------------------------------------
@njit(cache=True)
def exact_law(M_used, h, Q, dh, u0, s, phi, kd, lam, eta, rho, dynamic, scale_inadmissible):
    """Margins, exact gains and torque from the bounds ``Q``, ``dh`` of this state.

    Returns ``(status, tau, k, kbar, beta, G, beta_min, perron)``.
    """
    n = Q.shape[0]
    status, bmin, beta, G, c, zeta = margins(Q)
    if status != DONE:
        z = np.zeros(n)
        return status, z, z, z, beta, G, bmin, np.nan
    shift = kbar_shift(lam, phi, beta, kd, dynamic)
    status, k, perron = exact_gains(Q, dh, beta, G, c, zeta, u0, s, phi, shift, eta, rho, scale_inadmissible)
    if status == INADMISSIBLE:
        z = np.zeros(n)
        return status, z, z, z, beta, G, bmin, perron
    kbar = k + shift
    return status, torque(M_used, h, G, c, u0, kbar, s, phi), k, kbar, beta, G, bmin, perron


@njit(cache=True)
def rigorous_law(M, M_used, h, J, I6, bodies, arm, h_d, w, d_max, d_acc, u0, s, phi, kd, lam, eta, rho, dynamic,
                 scale_inadmissible):
    """One tick with the rigorous bounds at the measured state, from the body Jacobians.

    ``d_acc``: a further bound on the law's acceleration error (the held,
    delayed command: :mod:`robosmc.design.delay`), added to ``hsum``.

    ``P`` gains ``|M_used⁻¹ (M_used - R̂)|``, the known part of ``ΔR`` of a
    simplified (e.g. block-diagonal) model. Returns
    ``(status, tau, k, kbar, beta, G, beta_min, perron)``; status 1 when ``ρ(P) >= 1``.
    """
    n = M.shape[0]
    Linv = spd_inverse(M_used)  # R̂⁻¹ (an inertia matrix: symmetric positive definite)
    P, hsum = jacobian_sums(Linv, J, I6, bodies, arm, h_d, w)
    if not np.array_equal(M_used, M):  # a simplified model: the known part of ΔR
        P += np.abs(matmul(Linv, M_used - M))
    status, rho_P, Q, dh = rigorous_bounds(P, hsum + d_acc, Linv, d_max)
    if status != DONE:
        z = np.zeros(n)
        return status, z, z, z, z, z, z, rho_P
    return exact_law(M_used, h, Q, dh, u0, s, phi, kd, lam, eta, rho, dynamic, scale_inadmissible)


@njit(cache=True)
def simplified_law(M_used, h, u0, s, phi, kd, lam, G, beta, c, zeta, rate_fb, rho, dynamic):
    """One tick of the simplified law from the margins of the desired state; ``(tau, k, kbar)``."""
    k = simplified_gains(kd, beta, zeta, rate_fb, rho)
    kbar = k + kbar_shift(lam, phi, beta, kd, dynamic)
    return torque(M_used, h, G, c, u0, kbar, s, phi), k, kbar


# ----- boundary layers (S85 (28)-(29); the certificate filter, theory §2.3) ------------------
@njit(cache=True)
def dynamic_balance_step(phi, kd, beta, lam, dt):
    """Φ after ``dt`` with ``k(X_d)`` and λ held: the exact solution of (28)-(29), per joint.

    Both cases relax to ``Φ* = β k / λ``: (28) while ``Φ <= Φ*`` (rate λ),
    (29) while ``Φ >= Φ*`` (rate λ/β²); an exponential approach never
    crosses ``Φ*``, so one exponential per sample is exact for a held ``k``.
    """
    n = phi.shape[0]
    out = np.empty(n)
    for j in range(n):
        target = beta[j] * kd[j] / lam[j]
        rate = lam[j] if phi[j] <= target else lam[j] / beta[j] ** 2
        out[j] = target + (phi[j] - target) * np.exp(-rate * dt)
    return out


@njit(cache=True)
def layer_bound(W, cst, phi):
    """The certificate ``B_i = Σ_m W_im c_m`` with ``c_0 = Φ`` and the filter states ``c`` (channels, order)."""
    n, m = cst.shape
    order = W.shape[1]
    out = np.empty((n, order))
    for j in range(n):
        for i in range(order):
            acc = W[j, i, 0] * phi[j]
            for q in range(m):
                acc += W[j, i, q + 1] * cst[j, q]
            out[j, i] = acc
    return out


@njit(cache=True)
def layer_step(Ad, Bd, cst, phi):
    """The certificate filter states one sample on with Φ held: ``c ← A_d c + B_d Φ``."""
    n, m = cst.shape
    out = np.empty((n, m))
    for j in range(n):
        for a in range(m):
            acc = Bd[j, a] * phi[j]
            for b in range(m):
                acc += Ad[j, a, b] * cst[j, b]
            out[j, a] = acc
    return out


@njit(cache=True)
def layer_tail(V, hist, head, lags, out):
    """Add the exact order-3 tails to ``out`` in place: ``out_ji += V_ji · hist_j[head - lag_ji]`` (a ring of past
    ``[Φ, c]``; :class:`robosmc.design.BoundaryLayerBound`)."""
    n, order = lags.shape
    L, w = hist.shape[1], hist.shape[2]
    for j in range(n):
        for i in range(order):
            if lags[j, i] == 0:
                continue
            slot = (head - lags[j, i]) % L
            acc = 0.0
            for q in range(w):
                acc += V[j, i, q] * hist[j, slot, q]
            out[j, i] += acc


@njit(cache=True)
def layer_push(hist, head, phi, cst):
    """Write this tick's ``[Φ, c]`` into the ring at ``head``; return the next head."""
    n, m = cst.shape
    for j in range(n):
        hist[j, head, 0] = phi[j]
        for q in range(m):
            hist[j, head, q + 1] = cst[j, q]
    return (head + 1) % hist.shape[1]


@njit(cache=True)
def layer_advance(W, V, cst, phi, hist, head, lags, Ad, Bd):
    """One tick of the certificate filter in one call: the bound now (with the exact order-3 tails when ``hist``
    has rows), this tick written into the ring, the states one sample on. Returns ``(bound, states, head)``."""
    out = layer_bound(W, cst, phi)
    if hist.shape[1] > 0:
        layer_tail(V, hist, head, lags, out)
        head = layer_push(hist, head, phi, cst)
    return out, layer_step(Ad, Bd, cst, phi), head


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


@njit(cache=True)
def delay_premise(M_used, tau, commands, ticks, k, dbar):
    """``(ratio, worst)``: ``|M_used⁻¹(τ_k - τ_{k-w})| / δ̄_k`` per joint, the premise of the hold and delay's
    cover (theory §3.3), and its largest entry; zeros when the command of tick ``k - w`` is not in
    ``commands`` (a ring of ``w + 1`` rows, their ticks in ``ticks``). Stores ``τ_k`` in the ring."""
    n, size = tau.shape[0], commands.shape[0]
    w = size - 1
    out = np.zeros(n)
    worst = 0.0
    old = (k - w) % size
    if k >= w and ticks[old] == k - w:
        row = dbar[min(k, dbar.shape[0] - 1)]
        x = spd_solve(M_used, tau - commands[old])
        for i in range(n):
            out[i] = abs(x[i]) / max(row[i], 1e-300)
            worst = max(worst, out[i])
    commands[k % size] = tau
    ticks[k % size] = k
    return out, worst


@njit(cache=True)
def exceeds(tau, limits):
    """Whether some ``|τ_i| > limit_i`` (the actuators would clip the command)."""
    for i in range(tau.shape[0]):
        if abs(tau[i]) > limits[i]:
            return True
    return False


# ----- one whole tick of the controller (the 1 kHz path: one compiled call) ---------------------------
#: what one tick records, in row order: ``(name, width)`` with width ``"n"`` (per joint) or 1
ROW_SIGNALS = (("s", "n"), ("Phi", "n"), ("k", "n"), ("kbar", "n"), ("k_desired", "n"), ("beta", "n"), ("G", "n"),
               ("beta_min", "n"), ("lambda", "n"), ("perron_root", 1), ("certificate_void", 1),
               ("precision_bound", "n"), ("velocity_bound", "n"), ("delay_premise_ratio", "n"))


@njit(cache=True)
def tick_surface(int_e, e, ed, lam, lam_dot, qdd_d, order):
    """``(s, u0, λ̇ part)``: the surface (37) or ``ė + λe`` from ``x̃ = [∫e,] e, ė``, and ``u0 = ṡ - q̈`` (A2)."""
    n = e.shape[0]
    xt = np.empty((order, n))
    if order == 3:
        xt[0] = int_e
    xt[order - 2] = e
    xt[order - 1] = ed
    s, rate, rate_fb = surface_terms(xt, lam, lam_dot)
    return s, rate - qdd_d, rate_fb


@njit(cache=True)
def tick_finish(tau, k, kbar, kd, beta, G, bmin, perron, void, s, e, M_used, tick, row, st):
    """After the law: the certificate filter (:func:`layer_advance`), the hold and delay's premise
    (:func:`delay_premise`; above 1 voids the tick), the torque limits (a command beyond them voids it), the
    record ``row`` (:data:`ROW_SIGNALS`), ``∫e`` and Φ one tick on (the dynamic balance's exact step).

    ``st``: the controller's :class:`~robosmc.design.tick_state.TickState`; its ``∫e``, Φ, filter states and
    rings are updated in place. Returns ``void`` (1.0 when this tick's certificate is void).
    """
    n = s.shape[0]
    phi, lam, order, period = st.phi, st.lam, st.order, st.period
    bounds, cst_next, head = layer_advance(st.W, st.V, st.cst, phi, st.hist, st.head[0], st.lags, st.Ad, st.Bd)
    change, worst = delay_premise(M_used, tau, st.commands, st.cticks, tick, st.dbar)
    if worst > 1.0:
        void = 1.0
    if st.limits.shape[0] > 0 and exceeds(tau, st.limits):
        void = 1.0
    o = 9 * n + 2
    for i in range(n):  # the record, in ROW_SIGNALS order (one loop: cheaper than fifteen slice copies)
        row[i], row[n + i], row[2 * n + i], row[3 * n + i], row[4 * n + i] = s[i], phi[i], k[i], kbar[i], kd[i]
        row[5 * n + i], row[6 * n + i], row[7 * n + i], row[8 * n + i] = beta[i], G[i], bmin[i], lam[i]
        row[o + i], row[o + n + i], row[o + 2 * n + i] = bounds[i, order - 2], bounds[i, order - 1], change[i]
    row[9 * n], row[9 * n + 1] = perron, void
    st.cst[:, :] = cst_next
    st.head[0] = head
    if order == 3:
        st.int_e[:] = st.int_e + e * period
    if st.dynamic:
        st.phi[:] = dynamic_balance_step(phi, kd, beta, lam, period)
    return void


@njit(cache=True)
def used_inertia(M, st):
    """The inertia matrix the law multiplies ``u`` by: ``R̂``, or its block-diagonal part for a decoupled design
    (S85 §3.1; ``st.mask``)."""
    if st.decoupled:
        return M * st.mask
    return M


@njit(cache=True)
def tick_desired(q, qd, Qd, QDd, QDDd, r, fv, fc, fvs, h):
    """``(e, ė, q̈_d, ĥ)`` of this tick: the desired state from row ``r`` of the tables (the tabulated tick, or the
    one row computed on line), and ``ĥ`` with the compensated friction :func:`~robosmc.uncertainty.friction_torque`
    (zeros when none)."""
    return q - Qd[r], qd - QDd[r], QDDd[r], h + friction_torque(fv, fc, fvs, qd)


@njit(cache=True)
def local_jacobians(Jw, rotations, translations, joints, support, J):
    """Every body's local Jacobian from the world one: ``J_l = Ad(ᵒM_l)⁻¹ J_w`` on the columns of ``l``'s support
    (the joints from the base to ``l``), zero elsewhere; written into ``J[joints[i]]``, which is returned.

    ``J_w`` (6, n) is Pinocchio's ``data.J`` after ``computeJointJacobians``
    (the motion subspaces in the world frame, linear part first), and
    ``ᵒM_l = (R, p)`` the body's placement: a column ``(v, ω)`` becomes
    ``(Rᵀ(v - p × ω), Rᵀω)``, as Pinocchio's ``getJointJacobian(...,
    LOCAL)`` computes it (a test compares the two).
    """
    n = Jw.shape[1]
    for i in range(joints.shape[0]):
        R, p, Jl, sup = rotations[i], translations[i], J[joints[i]], support[i]
        p0, p1, p2 = p[0], p[1], p[2]
        for j in range(n):
            if sup[j] == 0:
                for a in range(6):
                    Jl[a, j] = 0.0
                continue
            w0, w1, w2 = Jw[3, j], Jw[4, j], Jw[5, j]
            a0 = Jw[0, j] - (p1 * w2 - p2 * w1)
            a1 = Jw[1, j] - (p2 * w0 - p0 * w2)
            a2 = Jw[2, j] - (p0 * w1 - p1 * w0)
            for k in range(3):
                Jl[k, j] = R[0, k] * a0 + R[1, k] * a1 + R[2, k] * a2
                Jl[3 + k, j] = R[0, k] * w0 + R[1, k] * w1 + R[2, k] * w2
    return J


@njit(cache=True)
def desired(r, st):
    """``(D, row)``: the desired rows (:data:`DESIRED_ROWS`) and the row of this tick, ``r`` of the tables, or
    (``r = -1``) the one row the controller computed off the tick grid."""
    if r >= 0:
        return st.tables, r
    return st.offgrid, 0


@njit(cache=True)
def simplified_tick(q, qd, M, h, r, tick, count, st):
    """One tick of the simplified law: :func:`tick_desired` (row ``r`` of the desired state, gains and margins,
    :func:`desired`), :func:`tick_surface`, :func:`simplified_law`, :func:`tick_finish` (into row ``count`` of
    ``st.rows``). ``M``, ``h``: ``R̂(q)``, ``ĥ(q, q̇)``; ``st``: the controller's
    :class:`~robosmc.design.tick_state.TickState` (updated in place). Returns ``τ``."""
    D, r = desired(r, st)
    M_used = used_inertia(M, st)
    fr = st.fr
    e, ed, qdd_d, h = tick_desired(q, qd, D[0], D[1], D[2], r, fr[0], fr[1], fr[2], h)
    kd, G, beta = D[3, r], D[4, r], D[5, r]
    s, u0, rate_fb = tick_surface(st.int_e, e, ed, st.lam, st.lam_dot, qdd_d, st.order)
    tau, k, kbar = simplified_law(M_used, h, u0, s, st.phi, kd, st.lam, G, beta, D[6, r], D[7, r], rate_fb, st.rho,
                                  st.dynamic)
    tick_finish(tau, k, kbar, kd, beta, G, D[8, r], np.nan, 0.0, s, e, M_used, tick, st.rows[count], st)
    return tau


@njit(cache=True)
def rigorous_tick(q, qd, M, Y, r, tick, count, st):
    """One tick of the exact law with the rigorous bounds, from Pinocchio's joint-torque regressor
    ``Y = Y(q, q̇, 0)`` and the world Jacobian and body placements of Pinocchio's ``computeJointJacobians``
    (:func:`local_jacobians`).

    In order: ``ĥ = Y θ̂`` (``st.theta``: the nominal link parameters; the
    regressor is linear in them, so this is Pinocchio's ``nonLinearEffects``);
    ``h_d`` (:func:`direction_torques`); ``d_max``
    (:func:`~robosmc.uncertainty.torque_error` with
    ``ModelUncertainty.torque_terms``, plus ``st.extra``); the further
    acceleration bound ``st.acc[tick]`` (the hold and delay's δ̄ per tick, its
    last row beyond the table); then :func:`tick_desired` (row ``r``,
    :func:`desired`), :func:`tick_surface`, :func:`rigorous_law`,
    :func:`tick_finish` (into row ``count`` of ``st.rows``). ``st``: the
    controller's :class:`~robosmc.design.tick_state.TickState` (updated in
    place).

    Returns ``τ``, and writes ``st.status = (status, x)``: ``x`` is ``void``
    for a finished tick; with status ``UNBOUNDED``, ``BETA_MIN`` or
    ``INADMISSIBLE`` nothing is finished or recorded (the caller's fallback
    does it) and ``x`` is the Perron bound of ``I - A``.
    """
    J = local_jacobians(st.Jw, st.rotations, st.translations, st.joints, st.support, st.J)
    D, r = desired(r, st)
    M_used = used_inertia(M, st)
    fr, phi, lam = st.fr, st.phi, st.lam
    e, ed, qdd_d, h = tick_desired(q, qd, D[0], D[1], D[2], r, fr[0], fr[1], fr[2], matvec(Y, st.theta))
    kd = D[3, r]
    s, u0, rate_fb = tick_surface(st.int_e, e, ed, lam, st.lam_dot, qdd_d, st.order)
    h_d = direction_torques(Y, st.bodies, st.links)
    T = st.terms
    d_max = torque_error(T[0], T[1], T[2], T[3], T[4], T[5], st.margin, qd) + st.extra
    acc = st.acc
    d_acc = acc[min(tick, acc.shape[0] - 1)]
    status, tau, k, kbar, beta, G, bmin, perron = rigorous_law(M, M_used, h, J, st.I6, st.bodies, st.arm, h_d,
                                                               st.w, d_max, d_acc, u0, s, phi, kd, lam, st.eta,
                                                               st.rho, st.dynamic, st.scale)
    st.status[0] = status
    if status == UNBOUNDED or status == BETA_MIN or status == INADMISSIBLE:
        st.status[1] = perron  # the refusal's number
        return tau
    st.status[1] = tick_finish(tau, k, kbar, kd, beta, G, bmin, perron, 1.0 if status == SCALED else 0.0, s, e,
                               M_used, tick, st.rows[count], st)
    return tau
