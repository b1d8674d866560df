"""The suction law's arithmetic, each equation written once (S85 §3, Appendix; docs/theory.md §3).

Every per-tick quantity of suction control is one function here: the
rigorous closed-loop bounds ``Q``, ``dh`` (theory §3.2), the margins
(46)-(48), the gain numerator ``k'`` (A4), the gain matrix of (A5), the
exact gains ``A k = k'`` (A5), the simplified gains (corrected (50)), the
torque (35), (49), and the tick that chains them: :func:`bounded_tick` from
the bounds of the state to the recorded tick, :func:`rigorous_tick` (the
bounds from the body Jacobians, then :func:`bounded_tick`) and
:func:`simplified_tick` (one compiled call each at 1 kHz), recording one
row (:data:`ROW_SIGNALS`) per tick. The choices a controller makes once,
its balance, surface and decoupling, are compiled functions in its state
(:mod:`robosmc.design.tick_state`), which the tick calls; the certificate
filter is :mod:`robosmc.design.certificate`'s and the small linear algebra
:mod:`robosmc.design.linalg`'s.

They are Numba functions (the 1 kHz path of
:class:`~robosmc.controllers.SuctionController`), and they are also the
readable reference: the design functions of :mod:`robosmc.design.bounds`
and :mod:`robosmc.design.suction` call the same functions, and with
``NUMBA_DISABLE_JIT=1`` every one of them runs as plain Python. Results are
named (:class:`Bounds`, :class:`Margins`, :class:`Gains`, :class:`Law`), but
for what a tick hands back to Python, ``(τ, status, Perron bound of I - A)``
(nan where ``A`` was not formed): a Numba namedtuple costs 0.6 µs to box,
8% of a simplified step on the Panda (measured), a plain tuple 0.1 µs.

Status codes: 0 done; 1 ``ρ(P) >= 1`` (the declared set cannot be bounded
at that state); 2 some ``β_min <= 0`` (condition (45) fails); 3 the gain
system (A5) is not admissible and scaling was not allowed; 4 it was not
admissible and was scaled at that state alone (Remark 2 applied pointwise:
no guarantee at that tick).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from ..uncertainty import friction_torque, torque_error
from .balance import margin_constants
from .certificate import layer_advance
from .linalg import matmul, matvec, perron_bound, solve_small, spd_inverse, spd_solve
from .surface import surface_terms

DONE, UNBOUNDED, BETA_MIN, INADMISSIBLE, SCALED = 0, 1, 2, 3, 4

#: The tables a tick reads, in this order along the first axis of one ``(9, ticks, n)`` array: the desired state,
#: ``ρ k(X_d)`` and the margins of the desired state.
DESIRED_ROWS = ("q_d", "qd_d", "qdd_d", "k_desired", "G", "beta", "c", "zeta", "beta_min")

#: :func:`rigorous_bounds`: ``|R⁻¹R̂ - I| <= Q``, ``|R⁻¹Δh| <= dh``, and the Perron bound of ``P``
Bounds = namedtuple("Bounds", ("status", "perron_P", "Q", "dh"))
#: :func:`margins`: (46)-(48) per joint
Margins = namedtuple("Margins", ("status", "beta_min", "beta", "G", "c", "zeta"))
#: :func:`exact_gains`: ``k`` of (A5) and the Perron bound of ``I - A``
Gains = namedtuple("Gains", ("status", "k", "perron_A"))
#: one evaluation of the law at a state: the torque and every quantity it used
Law = namedtuple("Law", ("status", "tau", "k", "kbar", "beta", "G", "beta_min", "perron_A"))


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


@njit(cache=True)
def motion_torques(velocities, accelerations, joints, I6, bodies, J):
    """``h_d`` (m, n) of directions that each live on one body, from the bodies' motion: the inverse dynamics
    (RNEA) of body ``l = bodies[d]`` alone with spatial inertia ``I_d = I6[d]``,
    ``h_d = J_lᵀ (I_d a_l + v_l ×* I_d v_l)``.

    ``v_l`` and ``a_l`` are the body's spatial velocity and acceleration at ``(q, q̇, q̈ = 0)`` with gravity
    (Pinocchio's ``data.v`` and ``data.a_gf`` after ``rnea``, local frame, linear part first):
    ``velocities[i]``, ``accelerations[i]`` of body ``joints[i]``; ``J[l]`` its local Jacobian. This is
    ``Y(q, q̇, 0) φ_d`` (:func:`direction_torques`) without the ``n x 10n`` regressor: ``Y``'s columns of body
    ``l`` are ``J_lᵀ`` times the wrench of a unit parameter (a test compares the two).
    """
    n = J.shape[2]
    m = bodies.shape[0]
    slot = np.full(n, -1, dtype=np.int64)  # body -> its row of the motion lists
    for i in range(joints.shape[0]):
        slot[joints[i]] = i
    h_d = np.empty((m, n))
    f = np.empty(6)
    Iv = np.empty(6)
    for d in range(m):
        l = bodies[d]
        v, a, Id, Jl = velocities[slot[l]], accelerations[slot[l]], I6[d], J[l]
        for r in range(6):
            acc_v = 0.0
            acc_a = 0.0
            for c in range(6):
                acc_v += Id[r, c] * v[c]
                acc_a += Id[r, c] * a[c]
            Iv[r] = acc_v
            f[r] = acc_a
        # v ×* (I v) for v = (v_lin, ω), I v = (p, L): (ω × p, ω × L + v_lin × p)
        w0, w1, w2, u0, u1, u2 = v[3], v[4], v[5], v[0], v[1], v[2]
        p0, p1, p2, L0, L1, L2 = Iv[0], Iv[1], Iv[2], Iv[3], Iv[4], Iv[5]
        f[0] += w1 * p2 - w2 * p1
        f[1] += w2 * p0 - w0 * p2
        f[2] += w0 * p1 - w1 * p0
        f[3] += (w1 * L2 - w2 * L1) + (u1 * p2 - u2 * p1)
        f[4] += (w2 * L0 - w0 * L2) + (u2 * p0 - u0 * p2)
        f[5] += (w0 * L1 - w1 * L0) + (u0 * p1 - u1 * p0)
        for j in range(n):
            h_d[d, j] = ((Jl[0, j] * f[0] + Jl[1, j] * f[1]) + (Jl[2, j] * f[2] + Jl[3, j] * f[3])
                         + (Jl[4, j] * f[4] + Jl[5, j] * f[5]))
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
    """:class:`Bounds`: ``Q = P (I - P)⁻¹ = (I - P)⁻¹ - I``, ``dh = (I + Q)(hsum + |R̂⁻¹| d_max)`` (theory §3.2).

    Valid when ``ρ(P) < 1``; otherwise status 1 and zeros.
    """
    n = P.shape[0]
    rho = perron_bound(P)
    if rho >= 1.0:
        return Bounds(UNBOUNDED, rho, np.zeros((n, n)), np.zeros(n))
    S = solve_small(np.eye(n) - P, np.eye(n))  # (I - P)⁻¹ = I + Q
    v = hsum + matvec(np.abs(Linv), d_max)
    dh = matvec(S, v)
    for i in range(n):
        S[i, i] -= 1.0
    return Bounds(DONE, rho, S, dh)


@njit(cache=True)
def add_piece(Q, dh, beta_range, Lk, M_used, P, hsum, d_max):
    """One piece of a payload in pieces (theory §3.2): its Neumann bound about its centre ``R_k`` (``Lk = R_k⁻¹``,
    ``P``, ``hsum`` its direction sums, the centre's own bias term included), then, with ``M_k = R_k⁻¹M_used``
    exact, ``|R⁻¹M_used - I| <= |M_k - I| + Q_k|M_k|``, the range of its diagonal and ``dh_k`` folded into the
    running largest ``Q``, ``dh`` and ``beta_range`` (in place). Returns ``(status, Perron bound of P)``."""
    b = rigorous_bounds(P, hsum, Lk, d_max)
    if b.status != DONE:
        return b.status, b.perron_P
    n = Q.shape[0]
    Mk = matmul(Lk, M_used)
    dev = matmul(b.Q, np.abs(Mk))
    for i in range(n):
        for j in range(n):
            Q[i, j] = max(Q[i, j], abs(Mk[i, j] - (1.0 if i == j else 0.0)) + dev[i, j])
        dh[i] = max(dh[i], b.dh[i])
        beta_range[0, i] = min(beta_range[0, i], Mk[i, i] - dev[i, i])
        beta_range[1, i] = max(beta_range[1, i], Mk[i, i] + dev[i, i])
    return DONE, b.perron_P


@njit(cache=True)
def finish_pieces(Q, dh, beta_range, whole, d_acc):
    """The pieces' bounds made the smaller of theirs and the whole box's where that is bounded (``whole``, its
    Neumann :class:`Bounds` without ``d_acc``, and its one-sided diagonal), then ``dh + (I + Q) d_acc``; in
    place."""
    n = Q.shape[0]
    if whole.status == DONE:
        r = margin_range(whole.Q, True)
        for i in range(n):
            for j in range(n):
                Q[i, j] = min(Q[i, j], whole.Q[i, j])
            dh[i] = min(dh[i], whole.dh[i])
            beta_range[0, i] = max(beta_range[0, i], r[0, i])
            beta_range[1, i] = min(beta_range[1, i], r[1, i])
    extra = matvec(Q, d_acc)
    for i in range(n):
        dh[i] += d_acc[i] + extra[i]


@njit(cache=True)
def first_order_bounds(Linv, dR, dh_plus):
    """The paper's §3.3 practice: ``L_i`` from ``R̂⁻¹``, ``Q = |R̂⁻¹| ΔR⁺``, ``dh = |R̂⁻¹| Δh⁺`` (not rigorous)."""
    Labs = np.abs(Linv)
    return matmul(Labs, dR), matvec(Labs, dh_plus)


# ----- margins and gains (S85 (46)-(48), (A1)-(A5)) -----------------------------------------
@njit(cache=True)
def lower_margin(Q, one_sided):
    """``β_i^min`` per joint from ``|R⁻¹R̂ - I| <= Q``: ``1 - Q_ii`` (46), or, when ``Q = P(I - P)⁻¹`` is the
    Neumann bound of ``E = R̂⁻¹(R - R̂)`` (``one_sided``, the rigorous bounds), ``(1 + Q_ii)/(1 + 2Q_ii)``.

    The one-sided bound (docs/theory.md §3.2, "One-sided diagonal"): by the Schur complement,
    ``[(I + E)⁻¹]_ii = 1/(1 + E_ii - e_iᵀ(I + E')⁻¹f_i)``, whose denominator lies within ``1 ± s_i``,
    ``s_i = P_ii + p_iᵀ(I - P')⁻¹p^i = 1 - 1/(1 + Q_ii)`` < 1; so ``(R⁻¹R̂)_ii >= 1/(1 + s_i)`` > 0, and
    condition (45) holds wherever ``ρ(P) < 1``. The upper side, ``1/(1 - s_i) = 1 + Q_ii``, is (46)'s.
    """
    n = Q.shape[0]
    bmin = np.empty(n)
    for i in range(n):
        bmin[i] = (1.0 + Q[i, i]) / (1.0 + 2.0 * Q[i, i]) if one_sided else 1.0 - Q[i, i]
    return bmin


@njit(cache=True)
def margin_range(Q, one_sided):
    """``(2, n)``: the range ``[β_i^min, β_i^max]`` of ``(R⁻¹R̂)_ii`` from ``|R⁻¹R̂ - I| <= Q`` alone:
    :func:`lower_margin` and ``1 + Q_ii`` (46)."""
    n = Q.shape[0]
    out = np.empty((2, n))
    out[0] = lower_margin(Q, one_sided)
    for i in range(n):
        out[1, i] = 1.0 + Q[i, i]
    return out


@njit(cache=True)
def margins_between(beta_range):
    """:class:`Margins` from the range ``β_i^min <= (R⁻¹R̂)_ii <= β_i^max`` (45); status 2 if some
    ``β_min <= 0``.

    ``G_i = (β_min β_max)^(-1/2)`` (47), ``β_i = (β_max/β_min)^(1/2)`` (48), ``c_i = 2/(β_i + 1/β_i)``,
    ``ζ_i = (β_i - 1/β_i)/(β_i + 1/β_i)`` (:func:`~robosmc.design.balance.margin_constants`).
    """
    bmin, bmax = beta_range[0], beta_range[1]  # views: the range is the caller's fresh array, read only
    n = bmin.shape[0]
    for i in range(n):
        if bmin[i] <= 0.0:
            z = np.zeros(n)
            return Margins(BETA_MIN, bmin, z, z, z, z)
    beta = np.sqrt(bmax / bmin)
    G = 1.0 / np.sqrt(bmin * bmax)
    c, zeta = margin_constants(beta)
    return Margins(DONE, bmin, beta, G, c, zeta)


@njit(cache=True)
def margins(Q, one_sided):
    """:class:`Margins` from ``|R⁻¹R̂ - I| <= Q`` (46)-(48): :func:`margins_between` of :func:`margin_range`
    (``β_i^min`` by :func:`lower_margin`: ``1 - Q_ii`` (46), or the one-sided bound of the rigorous ``Q``;
    ``β_i^max = 1 + Q_ii``)."""
    return margins_between(margin_range(Q, one_sided))


@njit(cache=True)
def saturation(s, phi, rho):
    """``ρ⁻¹ sat(ρ s/Φ)`` per joint (``sat(s/Φ)`` for ρ = 1; Remark 2 of the Appendix)."""
    n = s.shape[0]
    w = np.empty(n)
    for i in range(n):
        w[i] = min(1.0, max(-1.0, rho * s[i] / phi[i])) / rho
    return w


@njit(cache=True)
def gain_numerator(Q, dh, m, u0, w, shift, eta, rho):
    """``k'`` of (A4), times ρ (Remark 2), with the :class:`Margins` ``m``:
    ``k'_i = ρ β_i (ζ_i|u_i0| + dh_i + Σ_{j≠i} G_j Δ_ij |c_j u_j0 + (k̄_j - k_j) w_j| + η_i)``, ``Δ_ij = Q_ij``.

    On the desired trajectory (``w = 0``, ``u0 = -q̈_d``) this is ``k(X_d)``, the corrected (50).
    """
    n = Q.shape[0]
    beta, G, c, zeta = m.beta, m.G, m.c, m.zeta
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
def exact_gains(Q, dh, m, u0, s, phi, shift, eta, rho, scale_inadmissible):
    """:class:`Gains`: the exact gains ``A k = k'`` (A3)-(A5) with the :class:`Margins` ``m``.

    ``A`` is admissible (all ``k_i > 0``) iff ``ρ(I - A) < 1`` (A's real
    eigenvalues positive: ``I - A >= 0``, the Metzler argument). If not, and
    ``scale_inadmissible``, ``I - A`` is divided by ``1.1 ρ`` at this state
    alone (status 4); else status 3.
    """
    n = Q.shape[0]
    kp = gain_numerator(Q, dh, m, u0, saturation(s, phi, 1.0), shift, eta, rho)
    B = gain_matrix(Q, m.beta, m.G, saturation(s, phi, rho))
    perron = perron_bound(B)
    status = DONE
    if perron >= 1.0:
        if not scale_inadmissible:
            return Gains(INADMISSIBLE, np.zeros(n), perron)
        B = B / (1.1 * perron)
        status = SCALED
    k = solve_small(np.eye(n) - B, kp.reshape((n, 1)))[:, 0].copy()
    return Gains(status, k, perron)


@njit(cache=True)
def simplified_gains(k_desired, beta, zeta, rate_lam_dot, rho):
    """``k = ρ k(X_d) + ρ β ζ |λ̇ terms|``: (A2) on the desired trajectory (corrected (50); §3.3 Remark 2).

    ``k_desired`` is already ``ρ k(X_d)``.
    """
    return k_desired + rho * beta * zeta * np.abs(rate_lam_dot)


@njit(cache=True)
def torque(M_used, h, G, c, u0, kbar, s, phi):
    """``τ = R̂ u + ĥ`` (35) with ``u_i = -G_i [c_i u_i0 + k̄_i sat(s_i/Φ_i)]`` (49)."""
    u = -G * (c * u0 + kbar * saturation(s, phi, 1.0))
    return matvec(M_used, u) + h


@njit(cache=True)
def exact_law(M_used, h, Q, dh, beta_range, u0, s, phi, k_desired, lam, design):
    """:class:`Law`: margins, exact gains and torque from the bounds ``Q``, ``dh`` and ``beta_range`` (the
    ``(2, n)`` range of ``(R⁻¹R̂)_ii``, :func:`margins_between`) of this state.

    ``design``: the controller's :data:`~robosmc.design.tick_state.DESIGN` (η, ρ, whether to scale, and the
    balance's ``k̄ - k``).
    """
    n = Q.shape[0]
    m = margins_between(beta_range)
    if m.status != DONE:
        z = np.zeros(n)
        return Law(m.status, z, z, z, m.beta, m.G, m.beta_min, np.nan)
    shift = design.shift(lam, phi, m.beta, k_desired)
    g = exact_gains(Q, dh, m, u0, s, phi, shift, design.eta, design.rho, design.scale)
    if g.status == INADMISSIBLE:
        z = np.zeros(n)
        return Law(g.status, z, z, z, m.beta, m.G, m.beta_min, g.perron_A)
    kbar = g.k + shift
    tau = torque(M_used, h, m.G, m.c, u0, kbar, s, phi)
    return Law(g.status, tau, g.k, kbar, m.beta, m.G, m.beta_min, g.perron_A)


# ----- the record: one row per tick -----------------------------------------------------------------
#: what one tick records, in row order: ``(name, width)`` with width ``"n"`` (per joint) or 1
ROW_SIGNALS = (("s", "n"), ("Phi", "n"), ("k", "n"), ("kbar", "n"), ("k_desired", "n"), ("beta", "n"), ("G", "n"),
               ("beta_min", "n"), ("lambda", "n"), ("perron_root", 1), ("certificate_void", 1),
               ("precision_bound", "n"), ("velocity_bound", "n"), ("delay_premise_ratio", "n"))


def _slots(signals) -> dict:
    """Where each signal starts in a row of ``n`` joints: ``{name: (a, b)}``, offset ``a n + b``."""
    a = b = 0
    out = {}
    for name, width in signals:
        out[name] = (a, b)
        if width == "n":
            a += 1
        else:
            b += int(width)
    return out


_SLOT = _slots(ROW_SIGNALS)  # the offsets the compiled tick writes at, by name (compile-time constants below)
_AT_S, _AT_PHI, _AT_K, _AT_KBAR = _SLOT["s"], _SLOT["Phi"], _SLOT["k"], _SLOT["kbar"]
_AT_K_DESIRED, _AT_BETA, _AT_G, _AT_BMIN = _SLOT["k_desired"], _SLOT["beta"], _SLOT["G"], _SLOT["beta_min"]
_AT_LAM, _AT_PERRON, _AT_VOID = _SLOT["lambda"], _SLOT["perron_root"], _SLOT["certificate_void"]
_AT_E, _AT_ED, _AT_DELAY = _SLOT["precision_bound"], _SLOT["velocity_bound"], _SLOT["delay_premise_ratio"]


@njit(cache=True, inline="always")
def put(row, n, at, values):
    """A per-joint signal into its place ``at`` of ``row`` (:data:`ROW_SIGNALS`)."""
    o = at[0] * n + at[1]
    for i in range(n):
        row[o + i] = values[i]


@njit(cache=True, inline="always")
def put_column(row, n, at, values, column):
    """Column ``column`` of ``values`` (n, m) as a per-joint signal at ``at``."""
    o = at[0] * n + at[1]
    for i in range(n):
        row[o + i] = values[i, column]


@njit(cache=True, inline="always")
def put_one(row, n, at, value):
    """A once-per-tick signal at ``at``."""
    row[at[0] * n + at[1]] = value


@njit(cache=True)
def next_row(record):
    """The row of this tick in ``record`` (:data:`~robosmc.design.tick_state.RECORD`), counted as kept; the rows
    double when full."""
    rows = record.rows
    k = record.count
    if k == rows.shape[0]:
        bigger = np.empty((2 * rows.shape[0], rows.shape[1]))
        bigger[:k] = rows
        record.rows = bigger
        rows = bigger
    record.count = k + 1
    return rows[k]


@njit(cache=True)
def last_row(record):
    """The last row kept in ``record`` (a view), or an empty row when none is: one compiled call, where reading
    the count and the rows from Python costs a field getter each."""
    k = record.count
    if k == 0:
        return record.rows[0, :0]
    return record.rows[k - 1]


@njit(cache=True, inline="always")
def record_tick(record, law, k_desired, s, phi, lam, bounds, change, void):
    """This tick's row of :data:`ROW_SIGNALS` into ``record``: the surface, Φ, the law's gains and margins, λ,
    its Perron bound, the certificate (the last two columns of the layers' bound: ``|e|``, ``|ė|``), the delay's
    premise and whether the tick is void."""
    row = next_row(record)
    n = s.shape[0]
    order = bounds.shape[1]
    put(row, n, _AT_S, s)
    put(row, n, _AT_PHI, phi)
    put(row, n, _AT_K, law.k)
    put(row, n, _AT_KBAR, law.kbar)
    put(row, n, _AT_K_DESIRED, k_desired)
    put(row, n, _AT_BETA, law.beta)
    put(row, n, _AT_G, law.G)
    put(row, n, _AT_BMIN, law.beta_min)
    put(row, n, _AT_LAM, lam)
    put_one(row, n, _AT_PERRON, law.perron_A)
    put_one(row, n, _AT_VOID, void)
    put_column(row, n, _AT_E, bounds, order - 2)
    put_column(row, n, _AT_ED, bounds, order - 1)
    put(row, n, _AT_DELAY, change)


# ----- one tick of the controller ------------------------------------------------------------------
@njit(cache=True, inline="always")
def desired(r, state):
    """``(D, row)``: the desired rows (:data:`DESIRED_ROWS`) and the row of this tick, ``r`` of the tables, or
    (``r = -1``) the one row the controller computed off the tick grid."""
    if r >= 0:
        return state.design.tables, r
    return state.running.offgrid, 0


@njit(cache=True)
def desired_state(r, state):
    """``(q_d, q̇_d)`` of row ``r`` (:func:`desired`)."""
    D, r = desired(r, state)
    return D[0, r].copy(), D[1, r].copy()


@njit(cache=True, inline="always")
def tick_desired(q, qd, D, r, friction, h):
    """``(e, ė, q̈_d, ĥ)`` of this tick: the desired state from row ``r`` of ``D`` (:func:`desired`), and ``ĥ``
    with the compensated friction :func:`~robosmc.uncertainty.friction_torque` (rows b̂, F̂_c, v_s; zero when
    none is modelled)."""
    return q - D[0, r], qd - D[1, r], D[2, r], h + friction_torque(friction[0], friction[1], friction[2], qd)


@njit(cache=True, inline="always")
def tick_surface(states, int_e, e, ed, lam, lam_dot, qdd_d):
    """``(s, u0, λ̇ part)``: the surface from ``x̃ = states(∫e, e, ė)`` (the controller's
    :class:`~robosmc.design.surface.Surface`), and ``u0 = ṡ - q̈`` (A2)."""
    s, rate, rate_lam_dot = surface_terms(states(int_e, e, ed), lam, lam_dot)
    return s, rate - qdd_d, rate_lam_dot


@njit(cache=True)
def table_row(tick, rows, cycle):
    """The row of a per-tick table of ``rows`` rows for ``tick``: the tick itself inside it; beyond it, the last
    row, or in a cyclic table (a periodic motion of ``cycle`` ticks, its last ``cycle`` rows one period in
    steady state) the row of the same phase in that last period."""
    if tick < rows:
        return tick
    if cycle > 0:
        base = rows - cycle
        return base + (tick - base) % cycle
    return rows - 1


@njit(cache=True)
def delay_premise(M_used, tau, commands, ticks, k, dbar, cycle=0):
    """``(ratio, worst)``: ``|M_used⁻¹(τ_k - τ_{k-w})| / δ̄_k`` per joint, the premise of the hold and delay's
    cover (theory §3.3), and its largest entry; zeros when the command of tick ``k - w`` is not in
    ``commands`` (a ring of ``w + 1`` rows, their ticks in ``ticks``). Stores ``τ_k`` in the ring."""
    n, size = tau.shape[0], commands.shape[0]
    w = size - 1
    out = np.zeros(n)
    worst = 0.0
    old = (k - w) % size
    if k >= w and ticks[old] == k - w:
        row = dbar[table_row(k, dbar.shape[0], cycle)]
        x = spd_solve(M_used, tau - commands[old])
        for i in range(n):
            out[i] = abs(x[i]) / max(row[i], 1e-300)
            worst = max(worst, out[i])
    commands[k % size] = tau
    ticks[k % size] = k
    return out, worst


@njit(cache=True)
def excess_covered(ratio, row, Q, eta):
    """Whether the hold and delay's excess over ``δ̄`` is absorbed by the sliding condition's margin:
    ``((I + Q) Δ)_i <= η_i`` for every joint, ``Δ_i = max(0, |δu_i| - δ̄_i)`` (``ratio`` is ``|δu_i| / δ̄_i``,
    ``row`` is ``δ̄``). The gain covers ``dh_i + η_i`` (:func:`gain_numerator`) and ``δ̄`` enters ``dh`` as
    ``(I + Q) δ̄`` (rigorous bounds; ``δ̄`` alone for the others, which this bounds from above): an excess
    within the margin leaves ``s ṡ <= (Φ̇ - η')|s|`` with ``η' >= 0`` outside the layer, so the layer stays
    invariant and the certificate holds (theory §3.3). ``Q`` empty (the simplified law, whose ``Q`` at the
    state is not formed): no excess is covered."""
    n = ratio.shape[0]
    if Q.shape[0] != n:
        return False
    for i in range(n):  # Δ computed where it is used: no array in a step that runs every tick
        acc = max(0.0, ratio[i] - 1.0) * row[i]
        if acc > eta[i]:
            return False
        for j in range(n):
            acc += Q[i, j] * max(0.0, ratio[j] - 1.0) * row[j]
        if acc > eta[i]:
            return False
    return True


@njit(cache=True)
def exceeds(tau, limits):
    """Whether some ``|τ_i| > limit_i`` (the actuators would clip the command)."""
    for i in range(tau.shape[0]):
        if abs(tau[i]) > limits[i]:
            return True
    return False


@njit(cache=True)
def command_at(state, k):
    """The command of tick ``k`` while the ring of the last commands holds it (a copy), else an empty array."""
    running = state.running
    ticks = running.command_ticks
    if k < 0 or ticks[k % ticks.shape[0]] != k:
        return np.zeros(0)
    return running.commands[k % ticks.shape[0]].copy()


@njit(cache=True, inline="always")
def tick_finish(law, k_desired, s, e, M_used, tick, void, state, Q):
    """After the law: the certificate filter (:func:`~robosmc.design.certificate.layer_advance`), the hold and
    delay's premise (:func:`delay_premise`; above 1 voids the tick unless :func:`excess_covered` by η with this
    state's ``Q``, empty for the simplified law), the torque limits (a command beyond them voids it), the record
    (:data:`ROW_SIGNALS`), then ``∫e`` and Φ one tick on (the surface's and the balance's steps). ``state``: the
    controller's :data:`~robosmc.design.tick_state.TICK`, updated in place. Returns ``void`` (1.0 when this tick's
    certificate is void)."""
    running, design = state.running, state.design
    phi, lam, tau = running.phi, running.lam, law.tau
    bounds = layer_advance(state.layers, phi)
    change, worst = delay_premise(M_used, tau, running.commands, running.command_ticks, tick, design.dbar,
                                  design.cycle)
    dbar_k = design.dbar[table_row(tick, design.dbar.shape[0], design.cycle)]
    if worst > 1.0 and not excess_covered(change, dbar_k, Q, design.eta):
        void = 1.0
    if design.limits.shape[0] > 0 and exceeds(tau, design.limits):
        void = 1.0
    record_tick(state.record, law, k_desired, s, phi, lam, bounds, change, void)
    design.integrate(running.int_e, e, design.period)
    design.advance(phi, k_desired, law.beta, lam, design.period)
    return void


@njit(cache=True)
def bounded_tick(q, qd, M_used, h, Q, dh, beta_range, r, tick, void, state):
    """One tick of the exact law from the bounds ``Q``, ``dh``, ``beta_range`` at the measured state:
    :func:`tick_desired` (row ``r``, :func:`desired`), :func:`tick_surface`, :func:`exact_law`,
    :func:`tick_finish`; returns ``(τ, status, Perron bound of I - A)``.

    The one routine from the bounds to the recorded tick, whatever gave the bounds: the body Jacobians
    (:func:`rigorous_tick`), :func:`robosmc.design.bounds.closed_loop` at the state, or, where the declared set
    cannot be bounded there, at the desired state (``void = 1``). ``h``: ``ĥ(q, q̇)`` without the friction.
    With status ``BETA_MIN`` or ``INADMISSIBLE`` nothing is finished or recorded.
    """
    running, design = state.running, state.design
    D, r = desired(r, state)
    e, ed, qdd_d, h = tick_desired(q, qd, D, r, design.friction, h)
    k_desired = D[3, r]
    s, u0, _ = tick_surface(design.states, running.int_e, e, ed, running.lam, running.lam_dot, qdd_d)
    law = exact_law(M_used, h, Q, dh, beta_range, u0, s, running.phi, k_desired, running.lam, design)
    if law.status == DONE or law.status == SCALED:
        tick_finish(law, k_desired, s, e, M_used, tick, 1.0 if law.status == SCALED else void, state, Q)
    return law.tau, law.status, law.perron_A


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
def rigorous_tick(q, qd, M, h, extra, r, tick, state):
    """One tick of the exact law with the rigorous bounds at the measured state, from Pinocchio's workspace after
    ``rnea(q, q̇, 0)`` (``h``, the nominal ``ĥ(q, q̇)`` without the friction, its return; the bodies' velocities
    and accelerations) and ``computeJointJacobians`` (the world Jacobian and body placements,
    :func:`local_jacobians`); returns ``(τ, status, Perron bound of I - A)`` (nan where not formed).

    The bounds (theory §3.2): ``P`` and ``hsum`` from the Jacobian sums
    (:func:`jacobian_sums`) with ``h_d`` (:func:`motion_torques`), the
    known part of ``ΔR`` of a decoupled design (its ``coupling``), ``d_max``
    (:func:`~robosmc.uncertainty.torque_error`, plus ``extra``: a further
    torque bound at this state, ``ModelUncertainty.extra_torque``'s) and
    the further acceleration bound ``declared.acc[tick]`` (the hold and
    delay's δ̄, its last row beyond the table); then :func:`bounded_tick`
    with that ``ĥ``. A payload in
    pieces (``declared.shifts`` not empty) takes :func:`pieces_at_state`.
    Where the set cannot be bounded at ``q`` (status ``UNBOUNDED``) nothing
    is finished or recorded: the caller's fallback does it.
    """
    decl, design = state.declared, state.design
    J = local_jacobians(decl.Jw, decl.rotations, decl.translations, decl.joints, decl.support, decl.J)
    M_used = design.inertia(M, design.mask)
    h_d = motion_torques(decl.velocities, decl.accelerations, decl.joints, decl.I6, decl.bodies, J)
    d_max = torque_error(decl.terms, qd) + extra
    acc = decl.acc
    d_acc = acc[table_row(tick, acc.shape[0], design.cycle)]
    Linv = spd_inverse(M_used)  # R̂⁻¹ (an inertia matrix: symmetric positive definite)
    P, hsum = jacobian_sums(Linv, J, decl.I6, decl.bodies, decl.arm, h_d, decl.w)
    design.coupling(P, Linv, M_used, M)
    if decl.shifts.shape[0] > 0:  # a payload in pieces
        status, Q, dh, beta_range = pieces_at_state(M, M_used, J, h_d, d_max, d_acc,
                                                    rigorous_bounds(P, hsum, Linv, d_max), decl)
        if status != DONE:
            return np.zeros(q.shape[0]), status, np.nan
        return bounded_tick(q, qd, M_used, h, Q, dh, beta_range, r, tick, 0.0, state)
    b = rigorous_bounds(P, hsum + d_acc, Linv, d_max)
    if b.status != DONE:
        return np.zeros(q.shape[0]), b.status, np.nan
    return bounded_tick(q, qd, M_used, h, b.Q, b.dh, margin_range(b.Q, design.one_sided), r, tick, 0.0, state)


@njit(cache=True)
def pieces_at_state(M, M_used, J, h_d, d_max, d_acc, whole, decl):
    """``(status, Q, dh, β range)`` of a payload in pieces at the measured state, from the body Jacobians (theory
    §3.2; :func:`robosmc.design.bounds.piecewise_bounds` is the same from formed ``R_d``): per piece
    (``decl.shifts[k]``, the centre's coefficients times the weights) the centre ``R_k = R̂ + Σ_d shift_d R_d``
    (``R_d = J_lᵀ I_d J_l + diag(arm_d)`` of the shifted directions only), :func:`jacobian_sums` with the
    pieces' half-widths ``decl.half`` and :func:`add_piece`; then :func:`finish_pieces` with ``whole`` (the box
    whole, without ``d_acc``). A piece that cannot be bounded gives the box whole, or ``UNBOUNDED``."""
    n = M.shape[0]
    Q, dh, beta_range = np.zeros((n, n)), np.zeros(n), np.empty((2, n))
    beta_range[0, :], beta_range[1, :] = np.inf, -np.inf
    for k in range(decl.shifts.shape[0]):
        shift = decl.shifts[k]
        Rk, hk = M.copy(), np.zeros(n)
        for d in range(shift.shape[0]):
            if shift[d] != 0.0:
                Jl = J[decl.bodies[d]]
                Rk += shift[d] * (matmul(np.ascontiguousarray(Jl.T), matmul(decl.I6[d], Jl)) + decl.arm[d])
                hk += shift[d] * h_d[d]
        Lk = spd_inverse(Rk)
        P, hsum = jacobian_sums(Lk, J, decl.I6, decl.bodies, decl.arm, h_d, decl.half)
        status, _ = add_piece(Q, dh, beta_range, Lk, M_used, P, hsum + np.abs(matvec(Lk, hk)), d_max)
        if status != DONE:  # this piece cannot be bounded: the box whole, if it can be
            if whole.status != DONE:
                return UNBOUNDED, Q, dh, beta_range
            extra = matvec(whole.Q, d_acc)
            return DONE, whole.Q, whole.dh + d_acc + extra, margin_range(whole.Q, True)
    finish_pieces(Q, dh, beta_range, whole, d_acc)
    return DONE, Q, dh, beta_range


@njit(cache=True)
def simplified_tick(q, qd, M, h, r, tick, state):
    """One tick of the simplified law, (A2) with the margins of the desired state (the corrected (50)):
    :func:`tick_desired`, :func:`tick_surface`, :func:`simplified_gains`, the balance's ``k̄ - k``,
    :func:`torque`, :func:`tick_finish`. ``M``, ``h``: ``R̂(q)``, ``ĥ(q, q̇)``; returns ``(τ, DONE, nan)``, as
    :func:`bounded_tick` does."""
    running, design = state.running, state.design
    D, r = desired(r, state)
    M_used = design.inertia(M, design.mask)
    e, ed, qdd_d, h = tick_desired(q, qd, D, r, design.friction, h)
    k_desired, G, beta = D[3, r], D[4, r], D[5, r]
    phi, lam = running.phi, running.lam
    s, u0, rate_lam_dot = tick_surface(design.states, running.int_e, e, ed, lam, running.lam_dot, qdd_d)
    k = simplified_gains(k_desired, beta, D[7, r], rate_lam_dot, design.rho)
    kbar = k + design.shift(lam, phi, beta, k_desired)
    tau = torque(M_used, h, G, D[6, r], u0, kbar, s, phi)
    tick_finish(Law(DONE, tau, k, kbar, beta, G, D[8, r], np.nan), k_desired, s, e, M_used, tick, 0.0, state,
                M_used[:0, :0])  # no Q at the state: an empty view (no allocation in the loop)
    return tau, DONE, np.nan
