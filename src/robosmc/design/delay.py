"""Sampling and delay in the certificate: the held, delayed command as one more bounded error (theory §3.3).

The plant applies the command of tick ``k - d`` over ``[t_k, t_{k+1})``
(a hold of one period ``T`` and a declared delay ``D = dT``), so the torque
acting at time t is the law evaluated up to ``θ = T + D`` earlier. Write it
``τ_applied(t) = τ*(t) + δτ(t)``, ``τ*`` the law at the current state: the
continuous-time argument of the certificate (S85 (26), the layers, the
filters of :class:`~robosmc.design.BoundaryLayerBound`) holds unchanged
with ``R⁻¹δτ`` as one more error of the closed loop's acceleration. With
``δu = R̂⁻¹δτ`` (the law is ``τ = R̂u + ĥ``), ``R⁻¹δτ = (I + E)δu`` and
``|E| <= Q``: a bound ``|δu_i| <= δ̄_i`` enters ``dh`` as ``(I + Q) δ̄``
exactly as the direction sums do (no ``|R̂⁻¹|`` of a torque, which would
undo the cancellation in ``R̂⁻¹R̂``). The bound used, per joint and tick
of the desired trajectory:

    δ̄_i = a_i + κ θ λ_i G_i k_i(X_d),   κ = 2,

``a`` the change of ``R̂⁻¹`` times the nominal feedforward
``R̂(q_d) q̈_d + ĥ(q_d, q̇_d)`` over the last ``θ`` on the desired
trajectory, and the second term the layer's feedback ``G k̄ sat(s/Φ)``:
inside the layer, with the balance ``k̄_i ≈ λ_i Φ_i`` and
``|ṡ_i| <= λ_i Φ_i + k_i``, ``sat(s_i/Φ_i)`` moves at most at about
``2 λ_i`` per second. Since ``k(X_d)`` grows with ``δ̄`` (affinely and
exactly: ``dh`` is affine in it, so ``k(X_d) = ρ(k0 + S δ̄)`` with
``S = diag(β)(I + Q)``), the two are solved together per tick,
``(I - ρ S B) k = ρ (k0 + S a)`` with ``B = κ θ diag(G λ)``, which needs the
spectral radius of ``ρ S B`` below 1: about ``2 λ θ < 1``, the loop gain of
Remark 1's rule ``2(1 + τν)λ < ν`` (with a 2-sample delay at 1 kHz it
allows λ < 167 rad/s).

**A torque that jumps** (:func:`jump_change`). The error's terms of ``u₀``
(``-λė`` for the plain surface, order n = 2; ``-2λė - λ²e`` for the integral
one, n = 3) change at the rate ``-(n - 1)λṡ`` plus terms in ``ė`` and ``e``.
A torque that jumps by ``J`` (a disturbance from ``-D`` to ``D``, a Coulomb
friction reversing) jumps ``ṡ`` by ``R⁻¹J`` within a tick while ``ė`` and
``e`` move only by its integral, so over ``θ`` that part of ``u₀`` moves by
up to ``(n - 1) λ θ (I + Q) |R̂⁻¹| J``, ``J = 2 (D + F_c,max + (1 + m) F̂_c)``
(``(I + Q)|R̂⁻¹|`` bounds ``|R⁻¹|``; the identity for the non-rigorous
bounds, as in :func:`sensitivity`). It joins ``a`` (no ``k`` in it: the
loop gain is unchanged).

The bound is a premise, not a theorem (the feedback's rate outside the
layer, ``ṡ``'s smooth part and the terms of ``u₀`` in ``ė`` and ``e`` are not
bounded here), and the controller checks it at every tick against its own
commands:
``|R̂⁻¹(τ_k - τ_{k-w})| <= δ̄_k`` with ``w = θ/T`` samples; a tick where it
fails by more than the sliding condition's margin absorbs
(:func:`~robosmc.design.suction_core.excess_covered`: ``(I + Q)Δ <= η``)
voids the certificate from that tick on (``certificate_void``). The
torque acting before the first command (the plant's initial torque) is
outside the premise: the first ``w`` ticks are not checked.
"""

from __future__ import annotations

import math

import numpy as np

from ..uncertainty import UncertaintyTooLarge

KAPPA = 2.0  # the layer's feedback changes at most about 2λ per second of its value (module docstring)
#: the loop gain an advised λ is chosen for (:func:`passing_scale`): below 1, with room for the layers' fixed point
ADVISED_LOOP_GAIN = 0.8
POWER_STEPS = 6  # power iterations tightening the Collatz-Wielandt bounds of :func:`loop_gain_below`
TINY = 1e-100  # the floor that keeps a power iterate positive (a zero row of M gives a zero component)


def delay_window(period: float, delay: float) -> int:
    """``w``: the oldest command acting, in samples (one hold plus the declared delay, rounded up)."""
    return 1 + max(0, math.ceil(delay / period - 1e-9))


def sensitivity(g, method: str) -> np.ndarray:
    """``S = ∂k(X_d)/∂δ̄`` before ρ: ``diag(β)(I + Q)`` (rigorous bounds), ``diag(β)`` (the others)."""
    n = g.beta.shape[0]
    return g.beta[:, None] * (np.eye(n) + g.Q if method == "rigorous" else np.eye(n))


def delay_terms(q_d, qd_d, qdd_d, g, method: str, M_used: np.ndarray,
                h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(S, R̂⁻¹, τ̂_d)`` at one desired state: :func:`sensitivity`, the law's inverse inertia, the feedforward.

    ``h`` is the nominal ``ĥ`` with any modelled friction.
    """
    return sensitivity(g, method), np.linalg.inv(M_used), M_used @ np.asarray(qdd_d, dtype=float) + h


def jump_torque(unc) -> np.ndarray:
    """``J = 2 (D + F_c,max + (1 + m) F̂_c)`` per joint (N·m): how far the torques a declaration admits can jump
    within a tick (the disturbance from ``-D`` to ``D``, a Coulomb friction, beyond the model or the modelled
    one with its margin, reversing; module docstring)."""
    terms = unc.torque_terms
    return 2.0 * (terms.disturbance + terms.coulomb_max + (1.0 + terms.margin) * terms.coulomb)


def jump_change(jump: np.ndarray, S: np.ndarray, beta: np.ndarray, inverse: np.ndarray, lam: np.ndarray,
                theta: float, order: int) -> np.ndarray:
    """Per tick, ``(n - 1) λ θ (I + Q) |R̂⁻¹| J``: how far the error's terms of ``u₀`` move over ``θ`` after a
    torque jump ``J`` (:func:`jump_torque`; ``n = order``, the surface's; module docstring). ``I + Q`` is read
    from :func:`sensitivity`'s ``S / β`` (the identity for the non-rigorous bounds)."""
    spread = S / beta[:, :, None]
    return (order - 1) * theta * lam * np.einsum("kij,kjl,l->ki", spread, np.abs(inverse), jump)


def delay_matrix(G: np.ndarray, lam: np.ndarray, theta: float, friction=None) -> np.ndarray:
    """``B`` per tick, ``δ̄ = c + B k̄``: ``κ θ diag(G λ)``, plus ``4 |R̂⁻¹| diag(φ)`` for a compensated friction.

    ``friction = (|R̂⁻¹| per tick, φ = θ (b̂ + F̂_c/v_s) per joint, |q̈_d| per tick)``: the compensation's change
    over θ is at most ``φ |q̈|``, with ``|q̈| <= |q̈_d| + |ë|`` and ``|ë|`` about ``4 k̄`` in the layer
    (``|ṡ| <= λΦ + k``, ``λ|ė|`` about ``2λΦ``, ``λΦ`` about ``k̄``).
    """
    ticks, n = G.shape
    B = np.zeros((ticks, n, n))
    B[:, np.arange(n), np.arange(n)] = KAPPA * theta * G * lam
    if friction is not None:
        L, phi, _ = friction
        B += 4.0 * L * phi[None, None, :]
    return B


def changed_rows(M: np.ndarray) -> np.ndarray:
    """``(ticks,)`` bool: where the stacked matrix ``M[k]`` differs from ``M[k - 1]`` (the first always). A table
    whose rows repeat (the motion's end held: the design's rows past it are copies) has each run of equal rows'
    spectral radius computed once, the same bits."""
    keep = np.ones(M.shape[0], dtype=bool)
    keep[1:] = np.any(M[1:] != M[:-1], axis=(1, 2))
    return keep


def loop_gain(S: np.ndarray, B: np.ndarray, rho: float) -> np.ndarray:
    """Per tick, the spectral radius of ``ρ S B`` (:func:`delay_matrix`): below 1 the delay can be covered.

    Linear in λ without a compensated friction (at fixed margins): ``λ / loop_gain`` is where it reaches 1.
    """
    M = rho * S @ B
    keep = changed_rows(M)
    return np.max(np.abs(np.linalg.eigvals(M[keep])), axis=1)[np.cumsum(keep) - 1]


def loop_gain_below(S: np.ndarray, B: np.ndarray, rho: float, below: float = 1.0) -> bool:
    """Whether every tick's :func:`loop_gain` is below ``below``, the eigenvalues computed only where needed.

    ``M = ρSB`` is non-negative, so for any positive ``x`` its spectral radius lies between the smallest and
    the largest of ``(Mx)_i / x_i`` (Collatz-Wielandt; ``x`` = 1 gives the row sums). A tick passes without
    its eigenvalues when the largest ratio is below ``below`` and fails the test when the smallest is not; a
    few power iterations from ``x`` = 1 bring both ends together, and only the ticks still between them get
    :func:`numpy.linalg.eigvals` (the same answer as :func:`loop_gain`, cheaper: a design's bisection on
    ``c`` in :func:`passing_scale` needed the eigenvalues of up to every tick of a 16,000-tick table). It is
    :func:`robosmc.design.linalg.perron_bound`'s test (one matrix, threshold 1, upper bound only) over a whole
    table at once, with any threshold and the lower bound to fail early.
    """
    M = rho * S @ B
    M = M[changed_rows(M)]  # a run of equal rows is one test
    x = np.ones(M.shape[:2])  # the first ratios are the row sums: most ticks of a design that passes end there
    for _ in range(POWER_STEPS):
        y = np.einsum("kij,kj->ki", M, x)
        ratio = y / x
        if np.any(ratio.min(axis=1) >= below):
            return False
        still = ratio.max(axis=1) >= below
        M, y = M[still], y[still]
        if not M.shape[0]:
            return True
        top = y.max(axis=1, keepdims=True)
        x = np.maximum(y / np.where(top > 0, top, 1.0), TINY)  # the next iterate, positive: the bounds need x > 0
    return bool(np.max(np.abs(np.linalg.eigvals(M))) < below)


def passing_scale(S: np.ndarray, G: np.ndarray, lam: np.ndarray, theta: float, rho: float, friction=None,
                  below: float = ADVISED_LOOP_GAIN, tolerance: float = 1e-3) -> float:
    """The largest ``c`` in ``[0, 1]`` (to ``tolerance`` relative, from below) with every tick's
    :func:`loop_gain` at ``c λ`` below ``below``: 0 when the compensated friction's part alone reaches it.

    ``below`` < 1 leaves the margin the layers' fixed point (:func:`cover_delay`) needs to settle in its 200
    iterations: it contracts by about the loop gain per iteration, ``0.8^93 < 1e-9``.

    ``S`` and ``B`` are non-negative, so the spectral radius of ``ρ S B`` rises with ``c`` (Perron-Frobenius)
    and the λ that pass are the ``c λ`` with ``c`` below one threshold; with a compensated friction ``B``'s
    friction part does not scale with λ, so the loop gain is affine, not linear, in ``c``: the scale is found
    by bisection, not read off ``1 / loop_gain`` (whose advice moves each time it is followed).
    """
    def passes(c):
        return loop_gain_below(S, delay_matrix(G, c * lam, theta, friction), rho, below)

    if passes(1.0):
        return 1.0
    if not passes(0.0):
        return 0.0
    lo, hi = 0.0, 1.0
    while hi - lo > tolerance * max(lo, 1e-6):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if passes(mid) else (lo, mid)
    return lo


def delay_refusal(radius: np.ndarray, lam: np.ndarray, theta: float,
                  scale: float | None = None, bounded: float | None = None) -> UncertaintyTooLarge | None:
    """The refusal when some tick's :func:`loop_gain` reaches 1 (with the λ that passes), else ``None``.

    ``scale``: :func:`passing_scale`, the factor on λ that passes (checked); ``None``: ``0.8 / loop_gain``,
    exact only without a compensated friction (the loop gain is then linear in λ). ``bounded``: where no λ
    passes with the friction compensated (``scale`` 0), the factor that passes with it bounded instead
    (:func:`passing_scale` without the friction's part: ``S``, ``G`` and ρ do not depend on the friction).
    """
    if radius.max() < 1.0:
        return None
    k = int(np.argmax(radius))
    c = ADVISED_LOOP_GAIN / radius[k] if scale is None else scale
    head = (f"the sampling and delay to cover (theta = T + D = {theta:.4g} s) are too large for lambda = "
            f"{np.round(lam, 4).tolist()} rad/s: the delayed command feeds the gains with loop gain "
            f"{_above_one(radius[k])} >= 1 at tick {k}; ")
    if c <= 0.0:  # (a shorter period need not help: the Coulomb part's smoothing v_s is chosen in proportion
        # to theta, NominalFriction.for_sampling, so that part keeps its loop gain; measured: tests/test_delay)
        then = (" removes that part" if bounded is None or bounded <= 0.0 else
                f", lambda = {round_down(lam * bounded)} rad/s or lower passes (checked: loop gain <= "
                f"{ADVISED_LOOP_GAIN:g})")
        return UncertaintyTooLarge(
            head + "no lambda passes with the friction compensated (its change over theta alone has loop gain "
            ">= 1, and a shorter period does not lower its Coulomb part, whose smoothing grows with theta); with "
            "the friction bounded instead of compensated (uncertainty.file_friction = false, viscous and coulomb "
            f"the file's times 1 + friction_margin){then}", term="delay")
    return UncertaintyTooLarge(
        head + f"lambda = {round_down(lam * c)} rad/s or lower passes (checked: loop gain <= "
        f"{ADVISED_LOOP_GAIN:g})", term="delay")  # (a shorter delay or a smaller declaration lowers the loop
    # gain too, but need not enough: with a compensated friction, or λ itself too high, it can stay above 1)


def _above_one(x: float) -> str:
    """A loop gain of 1 or more, printed with the digits that show it is (``1.0004``, never ``1``)."""
    for digits in (3, 6, 9):
        text = f"{x:.{digits}g}"
        if float(text) >= 1.0 and text != "1":
            return text
    return repr(float(x))


def round_down(x, digits: int = 4) -> list[float]:
    """``x`` (non-negative) rounded down to ``digits`` significant digits: an advised λ or factor read as
    printed still passes where the one computed does (every condition here is monotone in it)."""
    out = []
    for v in np.atleast_1d(np.asarray(x, dtype=float)):
        e = math.floor(math.log10(v)) - (digits - 1) if v > 0 else 0
        out.append(float(f"{math.floor(v / 10.0 ** e) * 10.0 ** e:.{digits}g}") if v > 0 else 0.0)
    return out


def delay_check(S: np.ndarray, G: np.ndarray, lam: np.ndarray, theta: float, rho: float, friction=None,
                B: np.ndarray | None = None) -> UncertaintyTooLarge | None:
    """The refusal when the hold and delay cannot be covered at ``lam`` (:func:`loop_gain` reaching 1 at some
    tick), naming the λ that passes (:func:`passing_scale`), else ``None``; ``B``: :func:`delay_matrix`, when
    the caller has it."""
    B = delay_matrix(G, lam, theta, friction) if B is None else B
    if loop_gain_below(S, B, rho):
        return None
    scale = passing_scale(S, G, lam, theta, rho, friction)
    bounded = passing_scale(S, G, lam, theta, rho) if scale <= 0.0 and friction is not None else None
    return delay_refusal(loop_gain(S, B, rho), lam, theta, scale, bounded)


def feedforward_change(tau_d: np.ndarray, inverse: np.ndarray, window: int) -> np.ndarray:
    """``a_k = max_{k-w <= j <= k, j >= 0} |R̂_k⁻¹ (τ̂_d(k) - τ̂_d(j))|`` per joint (``tau_d``: (ticks, n))."""
    a = np.zeros_like(tau_d)
    for lag in range(1, min(window, tau_d.shape[0] - 1) + 1):
        change = np.einsum("kij,kj->ki", inverse[lag:], tau_d[lag:] - tau_d[:-lag])
        a[lag:] = np.maximum(a[lag:], np.abs(change))
    return a


def cover_delay(kd0: np.ndarray, S: np.ndarray, G: np.ndarray, a: np.ndarray, lam: np.ndarray, theta: float,
                rho: float, feedback=None, friction=None) -> tuple[np.ndarray, np.ndarray]:
    """``(k(X_d), δ̄)`` per tick: ``k = ρ (k0 + S δ̄)``, ``δ̄ = c + B k̄`` (module docstring).

    ``c = a`` (plus ``|R̂⁻¹| (φ |q̈_d|)`` for a compensated friction), ``B``:
    :func:`delay_matrix`. ``k̄ = max(feedback(k), k)``, the layer feedback's
    gain (the dynamic balance's ``λΦ/β`` lags a falling ``k(X_d)``), or ``k``:
    then one solve, ``(I - ρ S B) k = ρ (k0 + S c)``, else that solve and a
    fixed-point iteration (contracting below loop gain 1) to 1e-9 relative.

    Parameters
    ----------
    kd0 : (ticks, n) array
        ``k(X_d)`` without the delay's term (and before ρ).
    S : (ticks, n, n) array
        From :func:`delay_terms`.
    G : (ticks, n) array
        (47) on the desired trajectory.
    a : (ticks, n) array
        :func:`feedforward_change`.
    lam : (n,) array
        λ (rad/s).
    theta : float
        ``T + D`` (s).
    rho : float
        Remark 2's ρ (1 when the gains are admissible).
    feedback : callable or None
        ``k(X_d) -> k̄`` along the table.
    friction : tuple or None
        As in :func:`delay_matrix`.

    Raises
    ------
    UncertaintyTooLarge
        ``term="delay"``, where the spectral radius of ``ρ S B`` reaches 1,
        or the iteration does not settle.
    """
    B = delay_matrix(G, lam, theta, friction)
    c = a if friction is None else a + np.einsum("kij,kj->ki", friction[0], friction[1] * friction[2])
    exc = delay_check(S, G, lam, theta, rho, friction, B)
    if exc is not None:
        raise exc
    n = kd0.shape[1]
    rhs = rho * (kd0 + np.einsum("kij,kj->ki", S, c))
    kd = np.linalg.solve(np.eye(n)[None] - rho * S @ B, rhs[..., None])[..., 0]

    def dbar(k):
        kbar = k if feedback is None else np.maximum(feedback(k), k)
        return c + np.einsum("kij,kj->ki", B, kbar)

    if feedback is None:
        return kd, dbar(kd)
    for _ in range(200):
        new = rho * (kd0 + np.einsum("kij,kj->ki", S, dbar(kd)))
        done = np.max(np.abs(new - kd)) <= 1e-9 * np.max(np.abs(new))
        kd = new
        if done:
            return kd, dbar(kd)
    raise UncertaintyTooLarge(f"the hold and delay (theta = {theta:.4g} s) with the layers' lag: the gains do not "
                              f"settle for lambda = {np.round(lam, 4).tolist()} rad/s; lower lambda", term="delay")


class DelayAcceleration:
    """The ``extra_acceleration`` ``(q, q̇, t) -> δ̄(tick)``: the sampling and delay's bound in time.

    Beyond the table, its last row: exact when the motion is at rest after
    it (a stop-to-stop motion); for a motion that goes on, tabulate it all
    (the controller's ``horizon``).
    """

    def __init__(self, dbar: np.ndarray, period: float, cycle: int = 0) -> None:
        self.dbar, self.period, self.cycle = np.ascontiguousarray(dbar), float(period), int(cycle)

    def at(self, t: float) -> np.ndarray:
        """``δ̄`` of the tick at ``t`` (beyond a cyclic table, the row of the same phase in its last period)."""
        from .suction_core import table_row  # the compiled tick's own rule (one definition)

        return self.dbar[table_row(max(int(round(t / self.period)), 0), self.dbar.shape[0], self.cycle)]

    def __call__(self, q, qd, t: float) -> np.ndarray:
        return self.at(t)
