"""Bounds over a declared uncertainty set, at one state (docs/theory.md §3.2; S85 (38)-(48)).

Algorithms over the data of :class:`~robosmc.uncertainty.ModelUncertainty`
(Pinocchio style: the set is data, these are free functions):

- :func:`direction_terms`: ``R_d(q)`` and ``h_d(q, q̇)`` of every direction
  ``φ_d`` (``R`` and ``h`` are linear in the parameters);
- :func:`delta_bounds`: the exact componentwise ``ΔR⁺``, ``Δh⁺`` over the set;
- :func:`closed_loop`: bounds on ``R⁻¹R̂ - I`` and ``R⁻¹Δh`` (the closed loop
  ``q̈ = R⁻¹R̂ u + R⁻¹Δh``, eq. 38), three ways (``method``):

``"rigorous"`` (default)
    ``E = R̂⁻¹ΔR`` obeys ``|E| <= P = Σ_d w_d |R̂⁻¹ R_d|``; if ``ρ(P) < 1``,
    ``|R⁻¹R̂ - I| <= Q = P (I - P)⁻¹`` and
    ``|R⁻¹Δh| <= (I + Q)(Σ_d w_d |R̂⁻¹ h_d| + |R̂⁻¹| d_max)``.
``"first-order"``
    the paper's §3.3 practice: ``L_i`` estimated from ``R̂⁻¹``,
    ``Q = |R̂⁻¹| ΔR⁺`` and ``|R̂⁻¹| Δh⁺`` with the exact ``ΔR⁺, Δh⁺``.
``"paper"``
    also the paper's shortcut ``ΔR⁺ ≈ r R̂⁺``, ``Δh⁺ ≈ r ĥ⁺ + d_max`` for
    "inertias known to r" (``links`` with one r; payload then ignored).

``Q``'s diagonal gives ``β_i^max = 1 + Q_ii`` and ``β_i^min = 1 - Q_ii`` (46), or, from the rigorous
``Q`` (a Neumann bound), the one-sided ``β_i^min = (1 + Q_ii)/(1 + 2Q_ii)`` > 0
(:func:`~robosmc.design.suction_core.lower_margin`); its off-diagonal gives ``Δ_ij`` (A1). The arithmetic is
:mod:`robosmc.design.suction_core`'s, the same the controller runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import types

from ..errors import InvalidParameter, as_vector
from ..uncertainty import ModelUncertainty, UncertaintyTooLarge, direction_part
from . import suction_core as core
from .decoupling import block_inertia, group_mask
from .structures import F1, F2F, typed_list

METHODS = ("rigorous", "first-order", "paper")


@dataclass(frozen=True)
class ClosedLoopBounds:
    """Bounds on ``R⁻¹R̂ - I`` and ``R⁻¹Δh`` at one state.

    Attributes
    ----------
    Q : (n, n) array
        ``|R⁻¹R̂ - I| <= Q`` componentwise (diagonal: ``1 - β_min``; off: ``Δ_ij``).
    dh : (n,) array
        ``|R⁻¹Δh| <= dh``.
    perron_bound : float
        An upper bound of ``ρ(P)`` (:func:`~robosmc.design.suction_core.perron_bound`,
        exact when >= 1); rigorous method only, else ``nan``.
    one_sided : bool
        Whether ``Q`` is the rigorous Neumann bound ``P(I - P)⁻¹``, whose diagonal bounds
        ``(R⁻¹R̂)_ii`` below by ``(1 + Q_ii)/(1 + 2Q_ii)`` (:func:`~robosmc.design.suction_core.lower_margin`).
    pieces_range : (2, n) array or None
        ``[β^min, β^max]`` of a payload in pieces (:func:`piecewise_bounds`), which ``Q`` alone does not give;
        ``None``: :attr:`beta_range` comes from ``Q``.
    """

    Q: np.ndarray
    dh: np.ndarray
    perron_bound: float
    one_sided: bool = False
    pieces_range: np.ndarray | None = None

    @property
    def beta_range(self) -> np.ndarray:
        """``(2, n)``: ``β_i^min <= (R⁻¹R̂)_ii <= β_i^max``; from the pieces of a split payload where the
        declaration has them (:func:`piecewise_bounds`), else from ``Q`` (:func:`~robosmc.design.suction_core.
        margin_range`)."""
        if self.pieces_range is not None:
            return self.pieces_range
        return core.margin_range(np.ascontiguousarray(self.Q), self.one_sided)

    @property
    def beta_min(self) -> np.ndarray:
        """``β_i^min``: ``(R⁻¹R̂)_ii >= β_i^min`` (46, the one-sided bound, or the pieces')."""
        return self.beta_range[0]

    @property
    def beta_max(self) -> np.ndarray:
        return self.beta_range[1]


def block_diagonal(M: np.ndarray, groups) -> np.ndarray:
    """``M`` with every entry coupling two different ``groups`` of joints set to zero.

    The simplified inertia of a decoupled design (S85 §3.1): e.g. groups
    ``[(0, 1, 2), (3, 4, 5)]`` for a wrist-partitioned arm
    (:func:`robosmc.design.decoupling.block_inertia`, the controller's own).

    Parameters
    ----------
    M : (n, n) array
        The matrix.
    groups : sequence of joint-index groups
        The blocks kept.

    Examples
    --------
    >>> block_diagonal(np.ones((3, 3)), [(0, 1), (2,)]).tolist()
    [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    M = np.ascontiguousarray(M, dtype=float)
    return block_inertia(M, group_mask(groups, M.shape[0]))


# ----- direction terms (Pinocchio) ---------------------------------------------------------
def jacobian_terms(unc: ModelUncertainty, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every body's local Jacobian ``(n, 6, n)`` and every direction's ``h_d`` ``(m, n)`` at ``(q, q̇)``, for
    directions that each live on one body (``unc.spatial``).

    Uses the workspace of ``unc.nominal`` (one model, one thread).
    """
    Y, jacobians = regressor_and_jacobians(unc, q, qd, range(unc.n))
    return np.array(jacobians), core.direction_torques(Y, unc.spatial[0], unc.link_directions)


def regressor_and_jacobians(unc: ModelUncertainty, q: np.ndarray, qd: np.ndarray, bodies) -> tuple[np.ndarray,
                                                                                                   tuple]:
    """Pinocchio's joint-torque regressor ``Y(q, q̇, 0)`` ``(n, 10 n)`` and the local Jacobian ``(6, n)`` of every
    body in ``bodies``, as a tuple.

    Uses the workspace of ``unc.nominal`` (one model, one thread).
    """
    model = unc.nominal
    pm, data = model.pin_model, model.data
    Y = pin.computeJointTorqueRegressor(pm, data, q, qd, model.zero)
    pin.computeJointJacobians(pm, data, q)
    return Y, tuple([pin.getJointJacobian(pm, data, j + 1, pin.LOCAL) for j in bodies])


_rnea, _joint_jacobians = pin.rnea, pin.computeJointJacobians


class JacobianWorkspace:
    """Where Pinocchio's ``rnea(q, q̇, 0)`` and ``computeJointJacobians`` leave the bodies' spatial velocities and
    accelerations (``data.v``, ``data.a_gf``), the world Jacobian ``data.J`` and the placements of ``joints``, for
    :func:`~robosmc.design.suction_core.local_jacobians` and
    :func:`~robosmc.design.suction_core.motion_torques` (the exact law's 1 kHz path).

    These bindings hand out ``data.J``, each placement's rotation and
    translation and each body's motion as views of the workspace, which
    every call overwrites in place: the compiled tick then reads them with
    no per-tick copy. That is checked here once, against
    ``getJointJacobian`` and a fresh read of the motion at two states;
    where a version copies instead, :attr:`shared` is False and
    :meth:`refresh` copies them into buffers after each call.

    Parameters
    ----------
    model : RobotModel
        The model whose workspace (``model.data``) the tick uses.
    joints : sequence of int
        Pinocchio joint ids (body ``l`` is joint ``l + 1``).
    copy : bool
        Use the buffers even where the views work (as a binding that copies must).
    """

    def __init__(self, model, joints, *, copy: bool = False) -> None:
        pm, data = model.pin_model, model.data
        self.joints = tuple(int(j) for j in joints)
        self._pm, self._data, self._zero = pm, data, model.zero
        n = pm.nv
        self.support = np.zeros((len(self.joints), n), dtype=np.int64)  # the columns from the base to each joint
        for i, jid in enumerate(self.joints):
            for a in pm.supports[jid]:
                if a > 0:
                    self.support[i, pm.idx_vs[a]:pm.idx_vs[a] + pm.nvs[a]] = 1
        self.shared = True
        self.world, self.rotations, self.translations, self.velocities, self.accelerations = self._views()
        self._lists()
        if copy or not self._check():
            self.shared = False
            self.world = np.asfortranarray(np.zeros((6, n)))
            self.rotations = [np.asfortranarray(np.zeros((3, 3))) for _ in self.joints]
            self.translations = [np.zeros(3) for _ in self.joints]
            self.velocities = [np.zeros(6) for _ in self.joints]
            self.accelerations = [np.zeros(6) for _ in self.joints]
            self._lists()

    def _lists(self) -> None:
        """The rotations, translations and motions as the typed lists the compiled tick takes (the same arrays)."""
        self.rotation_list = typed_list(self.rotations, types.ListType(F2F))
        self.translation_list = typed_list(self.translations, types.ListType(F1))
        self.velocity_list = typed_list(self.velocities, types.ListType(F1))
        self.acceleration_list = typed_list(self.accelerations, types.ListType(F1))

    def _views(self):
        data, joints = self._data, self.joints
        return (data.J, [data.oMi[j].rotation for j in joints], [data.oMi[j].translation for j in joints],
                [data.v[j].vector for j in joints], [data.a_gf[j].vector for j in joints])

    def _check(self) -> bool:
        """Whether the views follow the workspace: the local Jacobians from them equal Pinocchio's, the motions
        a fresh read of it."""
        pm, data = self._pm, self._data
        world, rotations, translations = self.world, self.rotations, self.translations
        views = [world, *rotations, *translations, *self.velocities, *self.accelerations]
        if any(a.flags.owndata for a in views) or not all(a.flags.f_contiguous for a in views):
            return False
        J = np.zeros((max(self.joints, default=0) + 1, 6, pm.nv))
        joints = np.array(self.joints, dtype=np.int64)
        for q in (np.linspace(0.1, 0.7, pm.nq), np.linspace(-0.6, 0.4, pm.nq)):
            self.update(q, np.linspace(-1.0, 0.5, pm.nv))
            core.local_jacobians(world, self.rotation_list, self.translation_list, joints, self.support, J)
            for i, j in enumerate(self.joints):
                if not np.allclose(J[j], pin.getJointJacobian(pm, data, j, pin.LOCAL), rtol=0, atol=1e-12):
                    return False
                if not (np.array_equal(self.velocities[i], np.array(data.v[j].vector))
                        and np.array_equal(self.accelerations[i], np.array(data.a_gf[j].vector))):
                    return False
        return True

    def update(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The exact tick's Pinocchio calls at the measured state: returns ``ĥ(q, q̇)`` (``rnea(q, q̇, 0)``, the
        nominal bias torque with gravity, no friction); after it the bodies' motions, the world Jacobian and the
        placements (views or buffers) are those of ``(q, q̇)``."""
        pm, data = self._pm, self._data
        h = _rnea(pm, data, q, qd, self._zero)
        _joint_jacobians(pm, data, q)
        if not self.shared:
            self.refresh()
        return h

    def refresh(self) -> None:
        """After :meth:`update`'s calls: copy the workspace into the buffers (only when not :attr:`shared`)."""
        if self.shared:
            return
        world, rotations, translations, velocities, accelerations = self._views()
        self.world[:] = world
        for R, p, R_now, p_now in zip(self.rotations, self.translations, rotations, translations):
            R[:], p[:] = R_now, p_now
        for v, a, v_now, a_now in zip(self.velocities, self.accelerations, velocities, accelerations):
            v[:], a[:] = v_now, a_now


def direction_terms(unc: ModelUncertainty, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``R_d(q)`` (m, n, n) and ``h_d(q, q̇)`` (m, n) of every direction.

    When every direction lives on one body (all the declarations here),
    ``R_d = J_lᵀ I_d J_l`` with the body's local Jacobian ``J_l`` and the
    direction's spatial inertia ``I_d``, plus the armature part; otherwise
    (and as the independent reference a test compares with)
    :func:`direction_terms_regressor`.

    Parameters
    ----------
    unc : ModelUncertainty
        The declared set.
    q, qd : (n,) arrays
        The state.
    """
    if unc.spatial is None:
        return direction_terms_regressor(unc, q, qd)
    J, h_d = jacobian_terms(unc, q, qd)
    bodies, I6 = unc.spatial
    Jd = J[bodies]  # (m, 6, n)
    R_d = Jd.transpose(0, 2, 1) @ (I6 @ Jd) + unc.armature_matrices  # batched J_lᵀ I_d J_l
    return np.ascontiguousarray(R_d), h_d


def direction_terms_regressor(unc: ModelUncertainty, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray,
                                                                                             np.ndarray]:
    """``R_d(q)`` and ``h_d(q, q̇)`` from the joint-torque regressor ``Y`` (affine in q̈).

    Column j of every ``R_d`` is ``(Y(q, 0, e_j) - Y(q, 0, 0)) φ_d``;
    ``h_d = Y(q, q̇, 0) φ_d``. The armature part of ``φ_d`` contributes
    ``diag(φ_d,arm)`` to ``R_d`` and nothing to ``h_d``.
    """
    model = unc.nominal
    n = model.n
    pm, data = model.pin_model, model.data
    zero = np.zeros(n)
    links = unc.link_directions
    Y0 = pin.computeJointTorqueRegressor(pm, data, q, zero, zero).copy()
    h_d = np.ascontiguousarray((pin.computeJointTorqueRegressor(pm, data, q, qd, zero) @ links).T)
    Yacc = np.empty((n, n, links.shape[0]))
    e = np.zeros(n)
    for j in range(n):
        e[j] = 1.0
        Yacc[j] = pin.computeJointTorqueRegressor(pm, data, q, zero, e)
        e[j] = 0.0
    Yacc -= Y0
    R_d = np.tensordot(Yacc, links, axes=(2, 0)).transpose(2, 1, 0) + unc.armature_matrices  # (m, i, j)
    return np.ascontiguousarray(R_d), h_d


def delta_bounds(unc: ModelUncertainty, q, qd, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Exact componentwise ``ΔR⁺`` (n, n) and ``Δh⁺`` (n,) over the declared set at ``(q, q̇)``.

    Each entry is attained at a vertex ``c_d = ±1`` of the set (``R``, ``h`` are linear in θ).

    Parameters
    ----------
    unc : ModelUncertainty
        The declared set.
    q, qd : (n,) arrays
        The state.
    t : float
        Time (s), for a time-dependent ``extra_torque``.
    """
    q = as_vector("q", q, unc.n)
    qd = as_vector("qd", qd, unc.n)
    R_d, h_d = direction_terms(unc, q, qd)
    w = unc.weights
    return np.tensordot(w, np.abs(R_d), 1), np.abs(h_d).T @ w + unc.torque_bound(q, qd, t)


# ----- closed-loop bounds ----------------------------------------------------------------
def _raw_bounds(unc, q, qd, t, method, M, h, M_used):
    """``(Q, dh, ρ bound, β range or None)`` before the checks, by ``method`` (see the module docstring); the
    rigorous bounds of a payload in pieces by :func:`piecewise_bounds` (``Q`` None where a piece's
    ``ρ(P) >= 1``)."""
    Mu = M if M_used is None else M_used
    Linv = np.linalg.inv(Mu)
    N = np.abs(Mu - M)  # the known part of ΔR of a simplified model (zero for the full one)
    d_max = unc.torque_bound(q, qd, t)
    d_acc = unc.acceleration_bound(q, qd, t)  # enters as (I + Q) d_acc (rigorous), d_acc (the others)
    if method == "paper":
        r = unc.relative
        if r is None:
            raise InvalidParameter("method 'paper' needs a links() declaration with one relative bound r")
        hh = unc.nominal.h(q, qd) if h is None else h
        Q, dh = core.first_order_bounds(Linv, r * np.abs(M) + N, r * np.abs(hh) + d_max)
        return Q, dh + d_acc, float("nan"), None
    R_d, h_d = direction_terms(unc, q, qd)
    w = unc.weights
    if method == "first-order":
        Q, dh = core.first_order_bounds(Linv, np.tensordot(w, np.abs(R_d), 1) + N, np.abs(h_d).T @ w + d_max)
        return Q, dh + d_acc, float("nan"), None
    P, hsum = core.direction_sums(Linv, R_d, h_d, w)
    # the known part of ΔR, |M_used⁻¹ (M_used - R̂)|, as NumPy computes it: this path is the reference the compiled
    # tick's own (decoupling.known_coupling) is tested against
    P += np.abs(Linv @ (Mu - M))
    if unc.pieces > 1:
        return piecewise_bounds(M, Mu, R_d, h_d, d_max, d_acc, core.rigorous_bounds(P, hsum, Linv, d_max),
                                piece_weights(unc))
    status, rho, Q, dh = core.rigorous_bounds(P, hsum + d_acc, Linv, d_max)
    if status != core.DONE:
        raise _unbounded(q, rho, unc)
    return Q, dh, float(rho), None


def _unbounded(q, rho, unc) -> UncertaintyTooLarge:
    """The refusal where ``ρ(P) >= 1`` (of the whole box, or of it and one piece of a split payload)."""
    where = f" (and on one of its {unc.pieces} payload pieces)" if unc.pieces > 1 else ""
    return UncertaintyTooLarge(
        f"declared inertia uncertainty too large at q = {np.round(q, 4).tolist()}: the spectral "
        f"radius of P = sum_d w_d |R^-1 R_d| is {rho:.3g} >= 1{where}, so R^-1 R_hat cannot be bounded; a smaller "
        f"declaration can be: robosmc.design.largest_certifiable (robosmc design FILE) names the largest that "
        f"certifies, whole and per part",
        term="spectral_radius_P")


def piece_weights(unc: ModelUncertainty) -> tuple[np.ndarray, np.ndarray]:
    """``(shifts, half)`` of a payload in pieces: per piece ``k`` of ``K = unc.pieces``, the centre's coefficients
    times the weights (``c_k w_p`` on the payload's direction, ``c_k = -1 + (2k + 1)/K``, zero elsewhere), and
    the pieces' half-widths (``w_p / K`` on the payload's, ``w_d`` elsewhere). ``shifts`` is empty for the box
    whole (``K = 1``).

    Parameters
    ----------
    unc : ModelUncertainty
        The declared set.
    """
    K, w = unc.pieces, unc.weights
    if K == 1:
        return np.zeros((0, w.size)), w.copy()
    split = np.array([direction_part(lab) == "payload" for lab in unc.labels])
    centres = -1.0 + (2 * np.arange(K) + 1) / K
    return np.ascontiguousarray(np.where(split, centres[:, None] * w, 0.0)), np.where(split, w / K, w)


def piecewise_bounds(M, Mu, R_d, h_d, d_max, d_acc, whole, pieces):
    """``(Q, dh, ρ bound, β range)`` over the box with the payload's interval split into pieces (docs/theory.md
    §3.2, "A payload in pieces"), from the formed ``R_d``, ``h_d``; ``whole``: the box whole's Neumann
    :class:`~robosmc.design.suction_core.Bounds` without ``d_acc``; ``pieces``: :func:`piece_weights`.

    On piece ``k`` (payload coefficient ``c_k ± 1/K``, every other direction whole) with centre
    ``R_k = R̂ + c_k w_p R_p``: ``R⁻¹ = (I + E_k)⁻¹R_k⁻¹``, ``|E_k| <= P_k`` (the pieces' half-widths), so with
    ``Q_k = P_k(I - P_k)⁻¹`` and ``M_k = R_k⁻¹M_used`` (exact), ``|R⁻¹M_used - M_k| <= Q_k|M_k|``, and
    ``|R⁻¹Δh| <= (I + Q_k)(|R_k⁻¹ c_k w_p h_p| + Σ_d w_d^k |R_k⁻¹h_d| + |R_k⁻¹| d_max)``
    (:func:`~robosmc.design.suction_core.add_piece`). The box is the union of its pieces: the largest over them
    bounds it. Where the whole box is bounded too (``ρ(P) < 1``), each bound is the smaller of the two (both
    hold); the law's acceleration error ``d_acc`` enters as ``(I + Q) d_acc`` with that ``Q``
    (:func:`~robosmc.design.suction_core.finish_pieces`). The compiled tick's
    :func:`~robosmc.design.suction_core.pieces_at_state` is the same from the body Jacobians.
    """
    n = M.shape[0]
    shifts, half = pieces
    Q, dh, beta_range = np.zeros((n, n)), np.zeros(n), np.array([np.full(n, np.inf), np.full(n, -np.inf)])
    worst = 0.0
    for shift in shifts:
        Lk = np.linalg.inv(M + np.tensordot(shift, R_d, 1))  # R_k⁻¹
        P, hsum = core.direction_sums(Lk, R_d, h_d, half)
        status, rho = core.add_piece(Q, dh, beta_range, Lk, Mu, P, hsum + np.abs(Lk @ (h_d.T @ shift)), d_max)
        worst = max(worst, float(rho))
        if status != core.DONE:  # this piece cannot be bounded: the box whole, if it can be
            if whole.status != core.DONE:
                return None, None, worst, None
            return whole.Q, whole.dh + (np.eye(n) + whole.Q) @ d_acc, float(whole.perron_P), None
    core.finish_pieces(Q, dh, beta_range, whole, d_acc)
    return Q, dh, worst, beta_range


def closed_loop(unc: ModelUncertainty, q, qd, t: float = 0.0, *, method: str = "rigorous",
                M: np.ndarray | None = None, h: np.ndarray | None = None,
                M_used: np.ndarray | None = None) -> ClosedLoopBounds:
    """Bounds on ``R⁻¹R̂ - I`` and ``R⁻¹Δh`` at ``(q, q̇)`` (see the module docstring).

    Parameters
    ----------
    unc : ModelUncertainty
    q, qd : (n,) arrays
    t : float
        Time (s), for a time-dependent ``extra_torque``.
    method : {"rigorous", "first-order", "paper"}
    M, h : arrays or None
        The nominal ``R̂(q)``, ``ĥ(q, q̇)`` if the caller has them already.
    M_used : array or None
        The inertia matrix the controller uses when it simplifies the
        nominal one (e.g. :func:`block_diagonal`); its known difference
        ``N = M_used - R̂`` joins the uncertainty: ``E = M_used⁻¹(M_used - R)``
        obeys ``|E| <= |M_used⁻¹ N| + Σ_d w_d |M_used⁻¹ R_d|``, and ``R̂`` is
        replaced by ``M_used`` everywhere above.

    Raises
    ------
    UncertaintyTooLarge
        If ``ρ(P) >= 1`` (rigorous) or some ``β_i^min <= 0`` (condition (45); never with the rigorous
        bounds, whose one-sided ``β_i^min`` is positive wherever ``ρ(P) < 1``).

    Examples
    --------
    >>> from robosmc.models import load
    >>> unc = ModelUncertainty.links(load("lkc3"), 0.05)
    >>> b = closed_loop(unc, np.array([0.4, -0.1, 0.2]), np.zeros(3))
    >>> bool(np.all(b.beta_min > 0.9))
    True
    """
    if method not in METHODS:
        raise InvalidParameter(f"method must be one of {METHODS}, got {method!r}")
    M = unc.nominal.M(q) if M is None else M
    Q, dh, rho, pieces = _raw_bounds(unc, q, qd, t, method, M, h, M_used)
    if Q is None:
        raise _unbounded(q, rho, unc)
    b = ClosedLoopBounds(Q=Q, dh=dh, perron_bound=rho, one_sided=method == "rigorous", pieces_range=pieces)
    if np.any(b.beta_min <= 0):
        raise condition_45(b.beta_min, q=q, method=method)
    return b


def condition_45(beta_min: np.ndarray, *, q=None, method: str | None = None) -> UncertaintyTooLarge:
    """The refusal where some ``β_i^min = 1 - Q_ii <= 0`` (46, the paper's bounds): condition (45),
    ``L_iᵀR̂_i > 0``, cannot be guaranteed; it names the binding joint, and the state and bounds when given.

    Parameters
    ----------
    beta_min : (n,) array
        ``β^min`` per joint.
    q : (n,) array or None
        The state.
    method : str or None
        The bounds (:data:`METHODS`).
    """
    i = int(np.argmin(beta_min))
    at = "" if q is None else f" at q = {np.round(q, 4).tolist()}"
    how = "" if method is None else f", method {method!r}"
    other = ("bounds='rigorous' takes the exact one-sided beta_min (docs/theory.md §3.2), which condition (45) "
             "never refuses where the spectral radius of P is below 1; or " if method != "rigorous" else "")
    return UncertaintyTooLarge(
        f"joint {i + 1}: beta_min = {beta_min[i]:.3g} <= 0{at}; condition (45) L_i^T R_hat_i > 0 cannot be "
        f"guaranteed (declared uncertainty too large{how}); what works: {other}a smaller declaration: "
        f"robosmc.design.largest_certifiable (robosmc design FILE) names the largest that certifies, whole and "
        f"per part", term="beta_min", joint=i + 1)
