"""The stability conditions of Lee, Kwon and Choi, computed (docs/theory.md §4).

- The error filter (5)-(9): with ``A = [[0, I], [-K_p, -K_v]]``, constants
  ``g, κ`` with ``‖e^{At}‖ <= g e^{-κt}``; ``μ = ‖A‖/κ`` and (15)
  ``ε = 2(1+μ)(g(1+μ)/μ)^μ`` (the minimiser ``α* = μ/(1+μ)``): ``‖s‖ <= γ``
  puts ``[q; q̇]`` in the ball of radius ``εγ`` around ``[q_d; q̇_d]`` (Lemma 2).
- A tighter, computable bound beside it: ``[e; ė] = A x + B s`` with
  ``ẋ = A x + B s`` (``x = [∫e; e]``, ``B = [0; I]``), so
  ``‖[e; ė](t)‖ <= (‖B‖ + ∫₀^∞ ‖A e^{Aτ} B‖ dτ) γ`` (the L1 norm of the
  impulse response), and per joint ``|e_i| <= ∫ ‖C_i e^{Aτ} B‖ dτ γ``.
- ``N`` and ``M`` (32)-(33): the maxima of ``‖n‖`` and ``‖δD‖`` over the
  tube around the desired trajectory, by seeded sampling plus local
  optimisation (:func:`search_N_M`).
- Theorem 1 (34): ``N (1 + Δ/γ) < k_o < (k_s - ρ)(Δ + γ)/M``, for some
  small ρ > 0 (we report the interval with ρ -> 0); Theorem 2 (40): if
  ``M < 1``, ``k_o > N (1 + Δ/γ)/(1 - M)`` suffices.

How ``g`` is computed for a chosen κ: ``g(κ) = sup_t ‖e^{At}‖ e^{κt}``,
evaluated on a fine grid up to a time ``t_tail`` beyond which an analytic
bound from the eigen-decomposition, ``‖e^{At}‖ <= cond(V) e^{-αt}``
(``α = -max Re λ(A)``, V the eigenvectors; defective A falls back to a
Schur-based bound), is below the grid maximum, so the grid value is the
supremum to the grid's resolution (refined near the maximiser).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..errors import InvalidParameter, check_positive


def filter_matrix(Kv: np.ndarray, Kp: np.ndarray) -> np.ndarray:
    """``A = [[0, I], [-K_p, -K_v]]`` of the error filter (LKC eqs. 5-9).

    Parameters
    ----------
    Kv, Kp : (n, n) arrays
        The surface gains of (4).
    """
    n = Kv.shape[0]
    return np.block([[np.zeros((n, n)), np.eye(n)], [-Kp, -Kv]])


def lemma1_bound(Kv, Kp, gamma: float, t, *, initial_gap: float = 0.0) -> np.ndarray:
    """LKC's Lemma 1 (10): ``‖x(t) - x*(t)‖ <= (‖x(t₀) - x*(t₀)‖ + 2γ) e^{‖A‖ t}`` while ``‖s‖ <= γ``.

    ``x = [∫e; e]`` is the error filter's state, ``x*`` the equivalent
    trajectory (``s = 0``) from ``x*(t₀)``, ``t`` measured from ``t₀``;
    ``initial_gap = 0`` is (13). The bound grows at ``‖A‖`` (about 112 s⁻¹
    for the paper's gains), so it is finite-time only: it passes 1 rad
    after ``ln(1/(2γ))/‖A‖`` (14 ms for γ = 0.1).

    Parameters
    ----------
    Kv, Kp : (n, n) arrays
        The surface gains.
    gamma : float
        γ.
    t : float or array
        Time since ``t₀`` (s).
    initial_gap : float
        ``‖x(t₀) - x*(t₀)‖``.
    """
    norm_A = float(np.linalg.norm(filter_matrix(np.asarray(Kv, float), np.asarray(Kp, float)), 2))
    return (initial_gap + 2 * gamma) * np.exp(norm_A * np.asarray(t, float))


def reaching_time(s0: float, gamma: float, *, ks: float, ko: float, Delta: float) -> float:
    """Time for ``‖s‖`` to fall from ``s0`` to ``γ`` under (28) with no disturbance (``n = 0``, ``δD = 0``).

    ``d‖s‖/dt = -k_s ‖s‖ - k_o ‖s‖/(‖s‖ + Δ)`` integrates in closed form:
    with ``c = k_s Δ + k_o``,
    ``t = (Δ/c) ln(s0/γ) + (k_o/(c k_s)) ln((k_s s0 + c)/(k_s γ + c))``.
    A prediction of the reaching phase, not a bound: ``n`` and ``δD`` are
    what the simulated plant adds.

    Parameters
    ----------
    s0, gamma : float
        ``‖s(t₀)‖`` and the layer ``γ`` (0 when ``s0 <= γ``).
    ks, ko, Delta : float
        The gains of (27).

    Examples
    --------
    >>> round(reaching_time(0.5, 0.1, ks=100.0, ko=0.0, Delta=0.01), 6)  # pure exponential: ln(5)/k_s
    0.016094
    """
    s0, gamma = float(s0), check_positive("gamma", gamma)
    ks, Delta = check_positive("ks", ks), check_positive("Delta", Delta)
    if s0 <= gamma:
        return 0.0
    c = ks * Delta + ko
    return float(Delta / c * np.log(s0 / gamma) + ko / (c * ks) * np.log((ks * s0 + c) / (ks * gamma + c)))


@dataclass(frozen=True)
class FilterBound:
    """``‖e^{At}‖ <= g e^{-κt}`` and what follows from it (LKC (15), Lemma 2) and the L1 bounds.

    Attributes
    ----------
    g, kappa : float
        ``‖e^{At}‖ <= g e^{-κt}`` (8).
    mu : float
        ``‖A‖/κ`` (16).
    epsilon : float
        ε of (15).
    log10_epsilon : float
        ``log10 ε`` (ε may overflow).
    decay_rate : float
        The slowest decay rate of A.
    l1_state : float
        L1 norm of the map s -> [e; ė] (a rigorous ‖[e; ė]‖ bound per unit γ).
    l1_error, l1_velocity : (n,) arrays
        The same per joint for e and ė.
    """

    g: float
    kappa: float
    mu: float
    epsilon: float  # inf when it overflows a float; see log10_epsilon
    log10_epsilon: float
    decay_rate: float  # α = -max Re λ(A)
    l1_state: float  # ‖B‖ + ∫‖A e^{Aτ} B‖: ‖[e; ė]‖ <= l1_state γ
    l1_error: np.ndarray  # per joint, |e_i| <= l1_error_i γ
    l1_velocity: np.ndarray  # per joint, |ė_i| <= l1_velocity_i γ

    def radius(self, gamma: float) -> float:
        """Lemma 2's tube radius ``ε γ``."""
        return self.epsilon * gamma


def _expm_grid(A: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``e^{A t_k}`` for a uniform grid ``t`` (by repeated multiplication of one exponential)."""
    dt = t[1] - t[0]
    E = expm(A * dt)
    out = np.empty((t.size,) + A.shape)
    X = np.eye(A.shape[0])
    for k in range(t.size):
        out[k] = X
        X = X @ E
    return out


def filter_bound(Kv, Kp, *, kappa: float | None = None, kappa_fraction: float = 0.5,
                 points: int = 4000) -> FilterBound:
    """``g``, ``κ``, ``μ``, ``ε`` of (15) and the L1 bounds, for gains ``K_v``, ``K_p``.

    Parameters
    ----------
    Kv, Kp : (n, n) arrays
    kappa : float or None
        κ; default ``kappa_fraction`` times the decay rate ``α = -max Re λ(A)``
        (κ must be below α for g to be finite).
    points : int
        Grid points on ``[0, t_tail]``.
    kappa_fraction : float
        κ as a fraction of the decay rate of A when ``kappa`` is not given.

    Examples
    --------
    >>> import numpy as np
    >>> fb = filter_bound(50 * np.eye(3), 100 * np.eye(3))
    >>> round(fb.decay_rate, 4)  # the slow root of p² + 50 p + 100
    2.0871
    >>> fb.epsilon > 1e6  # the paper's constant is astronomically conservative for its gains
    True
    """
    Kv = np.atleast_2d(np.asarray(Kv, dtype=float))
    Kp = np.atleast_2d(np.asarray(Kp, dtype=float))
    A = filter_matrix(Kv, Kp)
    n = Kv.shape[0]
    lam, V = np.linalg.eig(A)
    alpha = float(-np.max(lam.real))
    if alpha <= 0:
        raise InvalidParameter(f"the error filter is not stable (max Re eig A = {-alpha:.4g}): check Kv, Kp")
    kappa = kappa_fraction * alpha if kappa is None else check_positive("kappa", kappa)
    if kappa >= alpha:
        raise InvalidParameter(f"kappa must be below the decay rate {alpha:.4g}, got {kappa:.4g}")
    cond = float(np.linalg.cond(V)) if np.linalg.matrix_rank(V) == V.shape[0] else np.inf
    g, t, Es = _peak_gain(A, kappa, alpha, cond, points)
    normA = float(np.linalg.norm(A, 2))
    mu = normA / kappa
    log10_eps = float(np.log10(2 * (1 + mu)) + mu * np.log10(g * (1 + mu) / mu))
    eps = 10.0**log10_eps if log10_eps < 300 else float("inf")  # the paper's constant overflows easily
    state, l1_e, l1_ed = _l1_bounds(A, Es, t, n)
    return FilterBound(g=g, kappa=float(kappa), mu=mu, epsilon=float(eps), log10_epsilon=log10_eps,
                       decay_rate=alpha, l1_state=state, l1_error=l1_e, l1_velocity=l1_ed)


def _peak_gain(A: np.ndarray, kappa: float, alpha: float, cond: float, points: int):
    """``g = sup_t ‖e^{At}‖ e^{κt}`` (8) on a grid to a tail time, refined near the grid maximiser; ``(g, t,
    e^{At})``."""
    # tail: beyond t_tail, cond(V) e^{-(α-κ)t} <= 1 <= the grid maximum (g >= ‖e^{A 0}‖ = 1)
    t_tail = max(np.log(max(cond, 1.0)) / (alpha - kappa), 10.0 / alpha) if np.isfinite(cond) else 60.0 / alpha
    t = np.linspace(0.0, t_tail, points)
    Es = _expm_grid(A, t)
    weighted = np.linalg.norm(Es, ord=2, axis=(1, 2)) * np.exp(kappa * t)
    k = int(np.argmax(weighted))
    lo, hi = t[max(k - 1, 0)], t[min(k + 1, t.size - 1)]
    from scipy.optimize import minimize  # here: importing scipy.optimize costs ~0.2 s every command would pay

    res = minimize(lambda x: -np.linalg.norm(expm(A * x[0]), 2) * np.exp(kappa * x[0]), [t[k]],
                   bounds=[(lo, hi)], method="L-BFGS-B")
    return max(float(weighted[k]), float(-res.fun)), t, Es


def _l1_bounds(A: np.ndarray, Es: np.ndarray, t: np.ndarray, n: int):
    """L1 norms of the impulse responses s -> [e; ė], s -> e_i, s -> ė_i on the grid (trapezoid; the tail is
    analytically negligible)."""
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    AB = np.einsum("ij,kjl,lm->kim", A, Es, B)  # A e^{At} B
    dt = t[1] - t[0]
    state = float(np.linalg.norm(B, 2) + np.trapezoid(np.linalg.norm(AB, ord=2, axis=(1, 2)), dx=dt))
    e_rows = np.linalg.norm(AB[:, :n, :], axis=2)  # |e_i| <= ∫ ‖row_i‖₂ γ (no feedthrough)
    ed_rows = np.linalg.norm(AB[:, n:, :], axis=2)  # ė = ... + s: feedthrough 1
    return state, np.trapezoid(e_rows, dx=dt, axis=0), 1.0 + np.trapezoid(ed_rows, dx=dt, axis=0)


@dataclass(frozen=True)
class TheoremCheck:
    """Theorems 1 and 2 of LKC for given N, M and gains.

    Attributes
    ----------
    N, M : float
        The bounds (32), (33).
    ko_min, ko_max : float
        Theorem 1's interval (34) for k_o.
    theorem1 : bool
        k_o lies in it.
    theorem2_ko_min : float or None
        Theorem 2's lower bound (40) (None when M >= 1).
    theorem2 : bool
        Theorem 2 holds.
    """

    N: float
    M: float
    ko_min: float  # N (1 + Δ/γ)
    ko_max: float  # k_s (Δ + γ)/M (ρ -> 0)
    theorem1: bool
    theorem2_ko_min: float | None  # N (1 + Δ/γ)/(1 - M) if M < 1
    theorem2: bool


def check_theorems(N: float, M: float, *, ks: float, ko: float, Delta: float, gamma: float) -> TheoremCheck:
    """Evaluate (34) and (40) for the chosen ``k_o``.

    Parameters
    ----------
    N, M : float
        The bounds (32), (33).
    ks, ko : float
        The gains k_s, k_o.
    Delta : float
        Δ of the smoothed switching term.
    gamma : float
        γ, the target ‖s‖ bound.

    Examples
    --------
    >>> c = check_theorems(1.0, 0.5, ks=100.0, ko=20.0, Delta=0.01, gamma=0.1)
    >>> c.theorem1, round(c.ko_min, 3), round(c.ko_max, 3)
    (True, 1.1, 22.0)
    """
    lo = N * (1 + Delta / gamma)
    hi = ks * (Delta + gamma) / M if M > 0 else np.inf
    t2 = lo / (1 - M) if M < 1 else None
    return TheoremCheck(N=float(N), M=float(M), ko_min=float(lo), ko_max=float(hi), theorem1=bool(lo < ko < hi),
                        theorem2_ko_min=None if t2 is None else float(t2),
                        theorem2=bool(t2 is not None and ko > t2))


@dataclass(frozen=True)
class TubeSearch:
    """The maxima of ‖n‖ (N) and ‖δD‖ (M) over the tube, and where they were found.

    Attributes
    ----------
    N, M : float
        The largest ‖n‖ and ‖δD‖ found.
    N_at, M_at : dict
        Where (time, feedforward age, e, ė, s, plant).
    evaluations : int
        Evaluations made.
    radius : float
        The tube radius searched.
    samples : int
        Seeded uniform draws.
    seed : int
        The seed.
    """

    N: float
    M: float
    N_at: dict
    M_at: dict
    evaluations: int
    radius: float
    samples: int
    seed: int


class _Tube:
    """The search space of :func:`search_N_M` and the evaluation of ``‖n‖`` (31), ``‖δD‖`` at one point."""

    def __init__(self, controller, candidates, *, radius: float, gamma: float, span: float) -> None:
        self.c, self.candidates, self.radius, self.gamma, self.span = controller, candidates, radius, gamma, span
        self.Tb = controller.periods[1]
        self.count = 0

    def unpack(self, z):
        """``(t, age, e, ė, s)`` of a search vector, projected into the tube."""
        n = self.c.n
        t = float(np.clip(z[0], 0, self.span))
        age = float(np.clip(z[1], 0, self.Tb))
        x = z[2 : 2 + 2 * n]
        nx = np.linalg.norm(x)
        if nx > self.radius:
            x = x * self.radius / nx
        sv = z[2 + 2 * n :]
        ns = np.linalg.norm(sv)
        if ns > self.gamma:
            sv = sv * self.gamma / ns
        return t, age, x[:n], x[n:], sv

    def evaluate(self, z, k: int, only: int | None = None):
        """``(‖n‖, ‖δD‖)`` at search vector ``z`` for plant ``k`` (counted); ``only`` = 0 or 1: that one alone
        (the other is ``nan``: a polish maximises one of them, and ‖δD‖'s SVD or ``n``'s dynamics are then
        not needed)."""
        self.count += 1
        c, n = self.c, self.c.n
        t, age, e, ed, sv = self.unpack(z)
        q_d, qd_d, qdd_d = c.trajectory.evaluate(t)
        qb, qbd, qbdd = c.trajectory.evaluate(max(t - age, 0.0))
        q, qd = q_d + e, qd_d + ed
        plant = self.candidates[k]
        D = plant.M(q)
        dD = np.linalg.solve(D, c.model.M(qb)) - np.eye(n)
        size, gap = np.nan, np.nan
        if only != 1:
            nvec = dD @ (qbdd - c.Kv @ ed - c.Kp @ e - c.ks * sv) + (qbdd - qdd_d) + np.linalg.solve(
                D, c.model.h(qb, qbd) - plant.h(q, qd))
            size = float(np.linalg.norm(nvec))
        if only != 0:
            gap = float(np.linalg.norm(dD, 2))
        return size, gap

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        """A uniform point: time, feedforward age, ``[e; ė]`` in the ball, ``s`` in the γ ball."""
        n = self.c.n
        x = rng.normal(size=2 * n)
        x *= self.radius * rng.uniform() ** (1 / (2 * n)) / np.linalg.norm(x)
        sv = rng.normal(size=n)
        sv *= self.gamma * rng.uniform() ** (1 / n) / np.linalg.norm(sv)
        return np.concatenate([[rng.uniform(0, self.span), rng.uniform(0, self.Tb)], x, sv])


def _maximise(tube: _Tube, vals, zs, ks, idx: int, polish: int):
    """The best sample of quantity ``idx``, polished by Nelder-Mead from the ``polish`` best; ``(value,
    where)``."""
    from scipy.optimize import minimize  # lazily: see _peak_gain
    order = np.argsort([-v[idx] for v in vals])
    best, best_z, best_k = vals[order[0]][idx], zs[order[0]], ks[order[0]]
    for i in order[:polish]:
        r = minimize(lambda z, k=ks[i]: -tube.evaluate(z, k, idx)[idx], zs[i], method="Nelder-Mead",
                     options={"maxiter": 200, "xatol": 1e-6, "fatol": 1e-9})
        if -float(r.fun) > best:
            best, best_z, best_k = -float(r.fun), r.x, ks[i]
    t, age, e, ed, sv = tube.unpack(best_z)
    return best, {"t": t, "feedforward_age": age, "e": e.tolist(), "ed": ed.tolist(), "s": sv.tolist(),
                  "plant": best_k}


def search_N_M(controller, true_model, *, radius: float, gamma: float, samples: int = 400, polish: int = 5,
               seed: int = 0, horizon: float | None = None, plants: int = 8) -> TubeSearch:
    """Maximise ``‖n‖`` (32) and ``‖δD‖`` (33) over the tube around the desired trajectory.

    The search variables: the time ``t`` on ``[0, horizon]``, the age
    ``a ∈ [0, T_β)`` of the held feedforward (so ``q̄_d = q_d(t - a)``), the
    error ``[e; ė]`` within the ball of radius ``radius``, and ``s`` with
    ``‖s‖ <= γ``; then
    ``n = δD(q̄̈_d - K_v ė - K_p e - k_s s) + (q̄̈_d - q̈_d) + D⁻¹(ĥ(q̄_d, q̄̇_d) - h(q, q̇))``,
    ``δD = D(q)⁻¹ D̂(q̄_d) - I`` with the true ``D, h`` at ``q = q_d + e``,
    ``q̇ = q̇_d + ė``. ``samples`` uniform seeded draws, then ``polish``
    Nelder-Mead runs from the best ones; every evaluation is counted.

    Parameters
    ----------
    controller : LKCController
        Supplies the model, gains, trajectory and ``T_β``.
    true_model : RobotModel or ModelUncertainty
        The plant's rigid-body model (friction is not part of ``h`` here), or
        an uncertainty declaration: then ``plants`` true robots are drawn from
        it (seeded) and the plant index is one more search variable.
    plants : int
        Draws from a declaration (ignored for a single model).
    radius : float
        Tube radius on ``[e; ė]`` (e.g. ``ε γ`` of (15), or the L1 bound).
    gamma : float
        γ: the bound on ‖s‖.
    samples : int
        Seeded uniform draws.
    polish : int
        Nelder-Mead runs from the best draws.
    seed : int
        Seed of the draws.
    horizon : float or None
        Time span searched (default the trajectory's).
    """
    rng = np.random.default_rng(seed)
    if hasattr(true_model, "sample") and hasattr(true_model, "nominal"):  # a ModelUncertainty
        candidates = [true_model.sample(rng) for _ in range(int(plants))]
    else:
        candidates = [true_model]
    span = horizon if horizon is not None else controller.trajectory.duration
    tube = _Tube(controller, candidates, radius=radius, gamma=gamma, span=span)
    zs = [tube.draw(rng) for _ in range(samples)]
    ks = [int(rng.integers(0, len(candidates))) for _ in range(samples)]
    vals = [tube.evaluate(z, k) for z, k in zip(zs, ks)]
    out = {name: _maximise(tube, vals, zs, ks, idx, polish) for idx, name in ((0, "N"), (1, "M"))}
    return TubeSearch(N=out["N"][0], M=out["M"][0], N_at=out["N"][1], M_at=out["M"][1], evaluations=tube.count,
                      radius=float(radius), samples=samples, seed=seed)
