"""Suction control of manipulators (S85 §3 and Appendix; docs/theory.md §3).

``τ = R̂ u + ĥ`` (35) with, per joint i (general case, eq. 49),

    u_i = -G_i [c_i u_i0 + k̄_i sat(s_i/Φ_i)],   c_i = 2/(β_i + 1/β_i),

where, for the integral surface (37) ``s_i = ė_i + 2λe_i + λ²∫e_i``
(``x = ∫e``, order 3) or the plain one ``s_i = ė_i + λe_i`` (``x = e``,
order 2), ``u_i0 = -q̈_di + Σ_{p>=1} C(n-1,p) λ^(p-1)(λ x^(n-p) + p λ̇ x^(n-p-1))``
(static λ: ``-q̈_di + 2λė_i + λ²e_i``, (A2)), so that ``ṡ_i = q̈_i + u_i0``.

The uncertainty quantities come from a
:class:`~robosmc.uncertainty.ModelUncertainty` at the current state:
``β_i^min = (1 + Q_ii)/(1 + 2Q_ii)`` (the rigorous bounds' one-sided diagonal; ``1 - Q_ii``, (46), with the
paper's), ``β_i^max = 1 + Q_ii`` (46), ``Δ_ij = Q_ij`` (A1),
``G_i = (β_i^min β_i^max)^(-1/2)`` (47), ``β_i = (β_i^max/β_i^min)^(1/2)`` (48),
``ζ_i = (β_i - 1/β_i)/(β_i + 1/β_i)``, and ``dh_i >= |R⁻¹Δh|_i``.

Gains (``gains=``):

``"exact"`` (Appendix)
    ``k = A⁻¹ k'`` (A5) with
    ``k'_i = β_i(ζ_i|u_i0| + dh_i + Σ_{j≠i} G_j Δ_ij |c_j u_j0 + (λΦ_j/β_j - k_j(X_d)) sat_j| + η_i)`` (A4)
    and ``A_ii = 1``, ``A_ij = -β_i G_j Δ_ij |sat_j|``; ``k`` is admissible iff
    the spectral radius of ``I - A`` is below 1 (A's real eigenvalues
    positive, the Metzler argument). With the static balance the
    ``λΦ_j/β_j - k_j(X_d)`` term is zero (``k̄ = k``).
``"simplified"``
    (A2) on the desired trajectory, the corrected (50) of docs/theory.md §3:
    ``k_i = β_i(ζ_i|q̈_di| + dh_i + Σ_{j≠i} Δ_ij G_j c_j |q̈_dj| + η_i)`` (plus
    ``ζ_i`` times the λ̇ terms when λ varies), with every margin (Δ, dh,
    G, β) taken at the desired state, tabulated off line: the paper's
    "off-line worst-case analysis" practice. No bound is evaluated at the
    measured state, so the step costs little more than computed torque;
    nothing is guaranteed off the trajectory (the paper found it adequate
    in practice; ``s85-manipulator`` measures how often (26) fails).

On the desired trajectory every ``sat`` vanishes, so both give
``k_i(X_d) = β_i(ζ_i|q̈_di| + dh_i + Σ_{j≠i} G_j Δ_ij c_j |q̈_dj| + η_i)`` at
``(q_d, q̇_d)``; it is tabulated once per tick of the desired trajectory
(``horizon``) and drives the boundary layers (``balance=``): ``"static"``
``Φ_i = max_t β_i k_i(X_d) / λ``; ``"dynamic"`` (27)-(30), the exact
exponential update of :func:`robosmc.design.dynamic_balance_step`;
``"time-varying-lambda"``: λ(t) through the critically damped filter and
the λ̇ terms in ``u_i0`` (which also enter ``ζ_i|u_i0|``, the gain increase
of §3.3 Remark 2).

Remark 2 of the Appendix (``scaling``): if ``ρ₁``, the Perron root of
``B̄_ij = β_i Δ_ij G_j`` (i ≠ j) over the trajectory, reaches 1, the
controller multiplies ``k'`` and ``k(X_d)`` by ``ρ = 1.1 max ρ₁`` (so every
Φ by ρ) and uses ``ρ⁻¹ sat(ρ s_j/Φ_j)`` in ``A``, which makes ``A``
admissible; the coupling bound for joint i then holds while every other
``|s_j| <= Φ_j/ρ``, which is recorded per joint (``scaling_premise``). The
certificate uses the thick Φ.

The choices are made once, at construction (:class:`SuctionOptions`, checked
once), as small objects: the gains (:class:`ExactGains` or
:class:`SimplifiedGains`), the balance
(:mod:`robosmc.design.balance`: static, dynamic, time-varying λ), the
surface (:class:`~robosmc.design.surface.Surface`) and the decoupling
(:mod:`robosmc.design.decoupling`), whose compiled functions the one
compiled tick calls, so that the step reads as (35)-(37): surface, gains,
torque, certificate, layers. Every equation they evaluate is one function
of :mod:`robosmc.design.suction_core`. The running state (``∫e``, λ, Φ, the
certificate filter, the command ring, the record) has one owner, the
compiled structure :attr:`SuctionController.state`
(:mod:`robosmc.design.tick_state`).

Recorded per tick: ``s``, ``Phi``, ``s_over_Phi``, ``k``, ``kbar``,
``k_desired``, ``beta``, ``G``, ``beta_min``, ``lambda``, ``perron_root``
(an upper bound of the Perron root of ``I - A``, exact when >= 1:
:func:`robosmc.design.linalg.perron_bound`; nan for the simplified gains,
which do not form ``A``), ``delay_premise_ratio``
(``|R̂⁻¹(τ_k - τ_{k-w})|/δ̄_k`` per joint, the
premise of the sampling and delay's cover, docs/theory.md §3.3: it holds
where <= 1), ``certificate_void`` (1 where that premise fails, where the
command exceeds ``torque_limits``, where the declared set cannot be bounded
at the measured state, so the margins of the desired state were used, or
where ``A`` is not admissible there and was scaled at that state alone:
nothing is guaranteed at such a tick), ``precision_bound`` (``|e_i|``) and
``velocity_bound`` (``|ė_i|``): ``2Φ_i/(eλ)`` and ``(2 + 2e⁻²)Φ_i`` for the integral surface
(the exact L1 gains; the paper's ``2Φ_i/λ`` and ``4Φ_i``, docs/theory.md
§2.3), ``Φ_i/λ`` and ``2Φ_i`` for the plain one, for a constant Φ (the
exact filter of :class:`~robosmc.design.BoundaryLayerBound` while Φ moves).
"""

from __future__ import annotations

import functools
import json
import warnings
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from ..design import BoundaryLayerBound, bandwidth_limit, desired_gain
from ..design import suction_core as core
from ..design.balance import BALANCES, balance_named
from ..design.bounds import METHODS, JacobianWorkspace, closed_loop, piece_weights
from ..design.decoupling import inertia_model
from ..design.delay import DelayAcceleration, delay_window, jump_torque
from ..design.suction import covered_gains, desired_rows, remark2_scale, resolved_friction
from ..design.surface import SURFACES, surface_named, surface_terms
from ..design.tick_state import (DECLARED, DESIGN, RUNNING, TICK, new_record, no_declared_set, record_columns,
                                 record_signals, rehearsal_from)
from ..errors import InvalidParameter, as_vector, check_positive
from ..models import file_torque_limits
from ..timing import tick_time
from ..trajectories import Trajectory
from ..uncertainty import ModelUncertainty, UncertaintyTooLarge, friction_torque
from .base import TrackingController
from .idle import checkpoint

GAINS = ("exact", "simplified")
SCALINGS = ("auto", "off")


# ----- the desired trajectory, tabulated once ------------------------------------------------------
@dataclass(frozen=True)
class DesiredTable:
    """Per tick of the desired trajectory: ``k(X_d)``, its margins, and the desired state (off line).

    Rows ``k`` are the tick times ``k T``; later ticks are computed on line.
    ``sens``, ``inverse``, ``tau_d``: :func:`robosmc.design.delay.delay_terms`
    per tick; ``dbar``: the delay's acceleration bound once covered (:meth:`covered`).
    """

    k_desired: np.ndarray  # (ticks, n) k(X_d), times ρ
    beta_k_desired: np.ndarray  # (ticks, n) β k(X_d), times ρ
    G: np.ndarray
    beta: np.ndarray
    c: np.ndarray
    zeta: np.ndarray
    beta_min: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    qdd_d: np.ndarray
    perron_root_max: float  # Remark 1 over the table, before any scaling
    sens: np.ndarray  # (ticks, n, n) ∂k(X_d)/∂(acceleration bound), before ρ
    inverse: np.ndarray  # (ticks, n, n) R̂⁻¹ of the inertia the law multiplies u by
    tau_d: np.ndarray  # (ticks, n) the nominal feedforward on the desired trajectory
    dbar: np.ndarray | None = None  # (ticks, n) the sampling and delay's acceleration bound (rad/s²)

    @classmethod
    def build(cls, unc: ModelUncertainty, trajectory: Trajectory, eta, *, period: float, ticks: int, method: str,
              groups) -> "DesiredTable":
        t = np.arange(ticks) * period
        rows = desired_rows(unc, trajectory, t, eta, method, groups)
        rho = rows.pop("rho")
        desired = tuple(np.ascontiguousarray(a) for a in trajectory.evaluate(t))
        rows["qdd_d"] = desired[2]
        return cls(beta_k_desired=rows["beta"] * rows["k_desired"], q_d=desired[0], qd_d=desired[1],
                   perron_root_max=float(rho.max()), **rows)

    def covered(self, rho: float, lam: np.ndarray, period: float, delay: float, balance,
                friction, order: int, jump: np.ndarray) -> "DesiredTable":
        """The table with ``k(X_d)`` times ρ (Remark 2) and the sampling and delay covered (theory §3.3);
        ``balance``: the controller's (:mod:`robosmc.design.balance`); ``order``: its surface's; ``jump``: the
        torque jump the declaration admits (:func:`~robosmc.design.delay.jump_torque`)."""
        k_desired, dbar = covered_gains(vars(self), rho, lam, period, delay, balance, friction, order, jump)
        return DesiredTable(**{**vars(self), "k_desired": k_desired, "beta_k_desired": self.beta * k_desired,
                               "dbar": dbar})

    @property
    def ticks(self) -> int:
        return self.k_desired.shape[0]


#: the table's fields under their names in design files written before they were renamed
_RENAMED = {"kd": "k_desired", "bkd": "beta_k_desired"}


@dataclass(frozen=True)
class SuctionDesign:
    """The off-line part of a suction controller: the covered desired-trajectory table and Remark 2's ρ.

    It depends on the declaration, the motion, λ, the period, the declared
    delay, the bounds, the balance, η, the structure, the horizon and the
    surface (its order sets the torque jump's part of ``δ̄``), never
    on the plant: one design serves every plant of a Monte Carlo. Pass it as
    ``SuctionController(..., design=other.design)`` with the same
    arguments (only its shape is checked; the sweep's cache keys designs by
    a fingerprint of everything they depend on,
    :class:`robosmc.experiments.designs.DesignCache`).

    Attributes
    ----------
    table : DesiredTable
        Per tick: ``k(X_d)`` (times ρ, delay covered), its margins, the desired state.
    rho : float
        Remark 2's ρ (1 when the gains are admissible as they are).
    """

    table: DesiredTable
    rho: float

    def save(self, path) -> None:
        """Write to ``path``: every table array and ρ.

        Parameters
        ----------
        path : path or file
            Where to write (NumPy's ``.npz``; a path without the suffix gets it).
        """
        arrays = {k: v for k, v in vars(self.table).items() if isinstance(v, np.ndarray)}
        np.savez(path, rho=self.rho, perron_root_max=self.table.perron_root_max, **arrays)

    @classmethod
    def load(cls, path) -> "SuctionDesign":
        """Read what :meth:`save` wrote.

        Parameters
        ----------
        path : path or file
            The ``.npz`` file.
        """
        with np.load(path) as f:
            arrays = {_RENAMED.get(k, k): f[k] for k in f.files}
        rho, perron = float(arrays.pop("rho")), float(arrays.pop("perron_root_max"))
        return cls(DesiredTable(perron_root_max=perron, **arrays), rho)

    def write(self, folder) -> None:
        """Write into ``folder`` (made; it must not exist): one ``.npy`` file per table array and ``scalars.json``,
        what :meth:`mapped` maps.

        Parameters
        ----------
        folder : path
        """
        folder = Path(folder)
        folder.mkdir()
        for name, value in vars(self.table).items():
            if isinstance(value, np.ndarray):
                np.save(folder / f"{name}.npy", value)
        (folder / "scalars.json").write_text(json.dumps({"rho": self.rho,
                                                          "perron_root_max": self.table.perron_root_max}))

    @classmethod
    def mapped(cls, folder) -> "SuctionDesign":
        """What :meth:`write` wrote, each array mapped from its file, copy-on-write: nothing is read until it is
        used (a page at a time), nothing is copied now, and a write stays in this process. The files may be
        removed once mapped (the mappings stay valid).

        Parameters
        ----------
        folder : path
        """
        folder = Path(folder)
        scalars = json.loads((folder / "scalars.json").read_text())
        arrays = {f.stem: np.asarray(np.load(f, mmap_mode="c")) for f in sorted(folder.glob("*.npy"))}
        table = DesiredTable(perron_root_max=float(scalars["perron_root_max"]), **arrays)
        return cls(table, float(scalars["rho"]))


#: a cyclic table is tabulated over this many periods at most, until its last period repeats the one before
CYCLE_PERIODS = (3, 6)


def _settled(table: DesiredTable, cycle: int, periods: int) -> tuple[DesiredTable | None, str]:
    """The covered table of ``periods`` periods of ``cycle`` ticks without its last period, or ``(None, why)``.

    Its periods as they are (the first starts with no past: the delay window and the dynamic balance's filter
    begin there), the last kept one in steady state, which every later period repeats
    (:func:`~robosmc.design.suction_core.table_row`): kept only when the last period repeats it row for row (to
    1e-9 relative, the covering fixed point's own tolerance). The rows depend on the motion around their time
    and on the balance's filter, which forgets its start geometrically."""
    per_row = {k: v for k, v in vars(table).items() if isinstance(v, np.ndarray) and
               v.shape[0] == periods * cycle}
    for name, a in per_row.items():
        kept, last = a[(periods - 2) * cycle:(periods - 1) * cycle], a[(periods - 1) * cycle:]
        if not np.allclose(last, kept, rtol=1e-9, atol=1e-12 * max(float(np.abs(a).max()), 1e-300)):
            return None, name
    return replace(table, **{k: np.ascontiguousarray(a[:(periods - 1) * cycle]) for k, a in per_row.items()}), ""


# ----- the gains: exact (Appendix) or simplified (corrected (50)) ---------------------------------
def _inadmissible(t: float, q: np.ndarray, perron: float) -> UncertaintyTooLarge:
    """The refusal when (A5) is not admissible at the measured state and scaling is off."""
    return UncertaintyTooLarge(f"at t = {t:.6g} s the gain system A k = k' (A5) is not admissible: Perron root of "
                               f"I - A is {perron:.3g} >= 1 (q = {np.round(q, 4).tolist()}) and scaling is off; "
                               f"enable scaling='auto' (Remark 2): such a state's gain system is then scaled to "
                               f"be solved and its tick marked void, and the run goes on",
                               term="A5")


class ExactGains:
    """The exact gains (A5) from the bounds at the measured state (rigorous, first-order or paper).

    The rigorous bounds of directions that each live on one body come from
    the body Jacobians in the compiled tick
    (:func:`~robosmc.design.suction_core.rigorous_tick`); any other bounds
    from :func:`~robosmc.design.bounds.closed_loop` at the state. Either way
    the law and the rest of the tick are the one compiled
    :func:`~robosmc.design.suction_core.bounded_tick`. Where the declared set
    cannot be bounded at the measured state (far from the trajectory) the
    bounds of the desired state are used and the tick's certificate is void;
    where (A5) is not admissible there, Remark 2 is applied at that state
    alone (void too), or, with ``scaling="off"``,
    :class:`~robosmc.uncertainty.UncertaintyTooLarge` is raised.
    """

    name = "exact"

    def __init__(self, unc: ModelUncertainty, model, *, method: str, decoupling, friction: np.ndarray) -> None:
        self.unc, self.model, self.method, self.decoupling = unc, model, method, decoupling
        # the compensated friction's rows b̂, F̂_c, v_s (as the tick's design holds them)
        self._friction = friction
        self._groups = decoupling.groups
        self._zero = np.zeros(unc.n)
        self.jacobians = method == "rigorous" and unc.spatial is not None  # R_d from the Jacobians, compiled
        if self.jacobians:
            self._bodies = tuple(sorted(set(unc.spatial[0].tolist())))
            # Pinocchio's workspace of the nominal model (one model, one thread), where the tick reads the
            # Jacobians
            self._workspace = JacobianWorkspace(unc.nominal, [j + 1 for j in self._bodies])

    def declared_set(self):
        """The declared set as the compiled tick reads it (:data:`~robosmc.design.tick_state.DECLARED`)."""
        unc = self.unc
        if not self.jacobians:
            return no_declared_set(unc.n, unc.torque_terms)
        n, ws = unc.n, self._workspace
        # the hold and delay's acceleration bound per tick (the last row beyond the table), or zeros
        acc = unc.extra_acceleration.dbar if isinstance(unc.extra_acceleration, DelayAcceleration) else np.zeros(
            (1, n))
        bodies, I6 = unc.spatial
        shifts, half = piece_weights(unc)
        return DECLARED.new(J=np.zeros((n, 6, n)), Jw=ws.world, rotations=ws.rotation_list,
                            translations=ws.translation_list, velocities=ws.velocity_list,
                            accelerations=ws.acceleration_list, joints=np.array(self._bodies, dtype=np.int64),
                            support=ws.support, I6=I6, bodies=bodies, arm=unc.armature_matrices, w=unc.weights,
                            shifts=shifts, half=half, terms=unc.torque_terms, acc=acc)

    def tick(self, t: float, q: np.ndarray, qd: np.ndarray, r: int, tick: int, state) -> np.ndarray:
        """One tick; returns ``τ`` and updates the controller's running state ``state`` (a
        :data:`~robosmc.design.tick_state.TICK`).

        ``r``: this tick's row of the desired tables, or -1 for the row the
        controller computed off the tick grid
        (:func:`~robosmc.design.suction_core.desired`).
        """
        M = self.model.M(q)
        if self.jacobians:
            # the user's bound first: whatever it computes cannot overwrite the workspace the tick reads
            extra = self._zero if self.unc.extra_torque is None else self.unc.extra_torque_bound(q, qd, t)
            h = self._workspace.update(q, qd)  # ĥ; the Jacobian, placements and motion the compiled tick reads
            tau, status, perron = core.rigorous_tick(q, qd, M, h, extra, r, tick, state)
        else:
            tau, status, perron = self._from_bounds(t, q, qd, M, r, tick, state)
        if status == core.DONE or status == core.SCALED:
            return tau
        if status == core.INADMISSIBLE:
            raise _inadmissible(t, q, perron)
        return self._at_desired_state(t, q, qd, M, r, tick, state)

    def _from_bounds(self, t, q, qd, M, r, tick, state):
        """The tick from :func:`~robosmc.design.bounds.closed_loop` at the state (first-order, paper, or general
        directions): ``(τ, status, Perron bound)``, status ``UNBOUNDED`` where the declared set cannot be bounded
        there."""
        h = self.model.h(q, qd)
        M_used = self.decoupling.used(M)
        f = self._friction
        try:  # the paper's bounds take ĥ with the compensated friction
            b = closed_loop(self.unc, q, qd, t, method=self.method, M=M, h=h + friction_torque(
                f[0], f[1], f[2], qd), M_used=None if self._groups is None else M_used)
        except UncertaintyTooLarge:
            return None, core.UNBOUNDED, np.nan
        return core.bounded_tick(q, qd, M_used, h, b.Q, b.dh, b.beta_range, r, tick, 0.0, state)

    def _at_desired_state(self, t, q, qd, M, r, tick, state) -> np.ndarray:
        """The declared set cannot be bounded at the measured state: control with the bounds of the desired
        state, the tick's certificate void."""
        q_d, qd_d = core.desired_state(r, state)
        Md = self.model.M(q_d)
        b = closed_loop(self.unc, q_d, qd_d, t, method=self.method, M=Md,
                        M_used=None if self._groups is None else self.decoupling.used(Md))
        tau, status, perron = core.bounded_tick(q, qd, self.decoupling.used(M), self.model.h(q, qd), b.Q, b.dh,
                                                b.beta_range, r, tick, 1.0, state)
        if status == core.INADMISSIBLE:
            raise _inadmissible(t, q, perron)
        return tau


class SimplifiedGains:
    """(A2) on the desired trajectory with the margins of the desired state (the paper's off-line practice).

    No bound is evaluated at the measured state; nothing is guaranteed off
    the trajectory (``s85-manipulator`` measures how often (26) fails).
    """

    name = "simplified"

    def __init__(self, unc: ModelUncertainty, model) -> None:
        self.unc, self.model = unc, model

    def declared_set(self):
        """Nothing of the declared set is read at the measured state."""
        return no_declared_set(self.unc.n, self.unc.torque_terms)

    def tick(self, t: float, q: np.ndarray, qd: np.ndarray, r: int, tick: int, state) -> np.ndarray:
        """One tick in one compiled call (:func:`~robosmc.design.suction_core.simplified_tick`); as
        :meth:`ExactGains.tick`."""
        return core.simplified_tick(q, qd, self.model.M(q), self.model.h(q, qd), r, tick, state)[0]


# ----- every choice, checked once -------------------------------------------------------------------
@dataclass(frozen=True)
class SuctionOptions:
    """Every choice of a :class:`SuctionController` but the declaration, the motion and a shared design, checked
    here once (the names, ranges and combinations; per-joint values against the arm by the controller).

    Parameters
    ----------
    bandwidth : float or (n,) array
        λ (rad/s).
    period : float
        Sampling period (s).
    surface : {"integral", "plain"}
        The sliding surface.
    gains : {"exact", "simplified"}
        (A5) at the measured state or (A2) on the desired trajectory.
    bounds : {"rigorous", "first-order", "paper"}
        How ``R⁻¹`` is bounded.
    balance : {"static", "dynamic", "time-varying-lambda"}
        How Φ (and λ) move.
    eta : float or (n,) array
        η of the sliding condition.
    scaling : {"auto", "off"}
        Remark 2 where the gain system is not admissible.
    horizon : float or None
        Span (s) of the desired-trajectory table.
    cyclic : bool
        A table of a few periods of a periodic motion, its last read again every later period.
    lambda_desired : callable or None
        ``t -> λ_desired`` (``time-varying-lambda``).
    lambda_break : float or None
        λ₀ of the λ filter.
    structure : sequence of joint groups or None
        A decoupled design.
    structural_frequency : float or None
        Declared lowest structural mode (Hz).
    sampling_delay : float
        Declared delay beyond the hold (s).
    strict : bool
        Refuse λ above the bandwidth limit (else warn).
    vacuous_tolerance : float
        Above this (rad) a joint's certificate is vacuous.
    torque_limits : "file", (n,) array or None
        The actuators' limits.

    See :class:`SuctionController` for each in full.

    Examples
    --------
    >>> o = SuctionOptions(bandwidth=20.0, period=1e-3, balance="static")
    >>> replace(o, bandwidth=30.0).bandwidth
    30.0
    """

    bandwidth: object
    period: float
    surface: str = "integral"
    gains: str = "exact"
    bounds: str = "rigorous"
    balance: str = "dynamic"
    eta: object = 0.1
    scaling: str = "auto"
    horizon: float | None = None
    cyclic: bool = False
    lambda_desired: object = None
    lambda_break: float | None = None
    structure: object = None
    structural_frequency: float | None = None
    sampling_delay: float = 0.0
    strict: bool = False
    vacuous_tolerance: float = 0.1
    torque_limits: object = "file"

    def __post_init__(self) -> None:
        for name, allowed in (("surface", tuple(SURFACES)), ("gains", GAINS), ("bounds", METHODS),
                              ("balance", BALANCES), ("scaling", SCALINGS)):
            if getattr(self, name) not in allowed:
                raise InvalidParameter(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        check_positive("period", self.period)
        check_positive("sampling_delay", self.sampling_delay, allow_zero=True)
        check_positive("vacuous_tolerance", self.vacuous_tolerance)
        if self.cyclic and (self.horizon is not None or self.balance == "time-varying-lambda"):
            raise InvalidParameter("cyclic: a cyclic table spans periods of the motion (no horizon) and needs "
                                   "λ fixed in time (not balance 'time-varying-lambda')")
        if self.balance == "time-varying-lambda" and not callable(self.lambda_desired):
            raise InvalidParameter("balance 'time-varying-lambda' needs lambda_desired, a callable t -> lambda")
        for name in ("lambda_break", "structural_frequency"):
            if getattr(self, name) is not None:
                check_positive(name, getattr(self, name))

    def keywords(self) -> dict:
        """The options as :class:`SuctionController`'s keyword arguments."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class SuctionController(TrackingController):
    """Suction control with gains and boundary layers computed from declared uncertainty.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        What is known; its ``nominal`` model is the controller's ``R̂, ĥ``.
    trajectory : Trajectory
        The desired motion.
    bandwidth : float or (n,) array
        λ (rad/s), one for all joints or one per joint (a decoupled wrist
        may be faster than the arm); the initial λ for
        ``balance="time-varying-lambda"``.
    period : float
        Sampling period (s).
    surface : {"integral", "plain"}
        ``s = ė + 2λe + λ²∫e`` (37) or ``s = ė + λe``.
    gains : {"exact", "simplified"}
        The Appendix's (A5) at the measured state, or (A2) on the desired trajectory.
    bounds : {"rigorous", "first-order", "paper"}
        How ``R⁻¹`` is handled (:func:`robosmc.design.bounds.closed_loop`).
    balance : {"static", "dynamic", "time-varying-lambda"}
        How Φ moves (22)-(23), (27)-(30), (31)-(32).
    eta : float or (n,) array
        η_i > 0 of the sliding condition.
    scaling : {"auto", "off"}
        Remark 2 ρ-scaling when the state-independent test fails; ``"off"``
        raises :class:`~robosmc.uncertainty.UncertaintyTooLarge` instead.
    horizon : float or None
        Span (s) over which ``k(X_d)`` is tabulated (default: the trajectory's
        duration); later ticks compute it on line (milliseconds a tick on a
        7-DOF arm: cover a real-time run, or make it cyclic).
    cyclic : bool
        For a periodic motion (a trajectory with a ``period``, e.g.
        ``Sinusoid(..., period=P)``): tabulate periods until the last
        repeats the one before (to 1e-9; at most 6), keep all but it, and
        read the last kept one again every later period. A run of any
        length then needs the table of a few periods; refused, saying why,
        for a motion without a period, a period that is not whole ticks, or
        a table that does not repeat.
    lambda_desired : callable or None
        ``t -> λ_desired`` for ``time-varying-lambda``.
    lambda_break : float or None
        λ₀ (rad/s) of the λ filter; default the initial λ.
    structure : sequence of joint-index groups, or None
        Decoupled design (S85 §3.1): the controller uses the block-diagonal
        part of ``R̂`` over these groups (e.g. ``[(0, 1, 2), (3, 4, 5)]``, arm
        and wrist), ``τ = blockdiag(R̂) u + ĥ``. The neglected blocks are a
        known ``N = blockdiag(R̂) - R̂`` that joins ``ΔR``
        (:func:`robosmc.design.bounds.closed_loop`), so each subsystem's
        coupling to the other's motion appears in the closed loop (38) as
        ``(R⁻¹ΔR)_SO u_O`` and is bounded by ``Σ_j Δ_ij |u_j|`` in (A2).
    structural_frequency : float or None
        Declared lowest structural mode (Hz).
    sampling_delay : float
        Declared processing delay (s) beyond the hold. The certificate
        covers the hold and this delay, ``θ = T + D`` (docs/theory.md §3.3:
        the delayed command as a bounded error, its premise checked every
        tick); with it or ``structural_frequency``, λ is also checked against
        :func:`robosmc.design.bandwidth_limit`: a warning naming the numbers,
        or an error with ``strict=True``.
    strict : bool
        Raise instead of warning when λ exceeds the bandwidth limit.
    vacuous_tolerance : float
        A joint's certificate above this (rad) is *vacuous*: it guarantees
        nothing a user would call tracking. Reported wherever the certificate
        is shown, and never counted as a success. Default 0.1 rad.
    torque_limits : "file", (n,) array or None
        The actuators' limits (N·m): ``"file"`` (default) those of the robot
        file (:func:`robosmc.models.file_torque_limits`; none where it gives
        none), ``None`` for none. A command beyond them will be clipped, so
        that tick voids the certificate (``certificate_void``); the command
        itself is not clipped here.
    design : SuctionDesign or None
        The off-line design of a controller built with the same arguments
        (``other.design``): skips tabulating it again (a Monte Carlo over
        plants). Only its shape is checked.

    Notes
    -----
    The per-tick arithmetic is :mod:`robosmc.design.suction_core` (Numba);
    with the environment variable ``NUMBA_DISABLE_JIT=1`` the same functions
    run as plain Python. The running state is :attr:`state`, one compiled
    structure (:data:`~robosmc.design.tick_state.TICK`).

    A step reads tick ``k``'s row of the design's tables when its ``t`` is
    the tick's time ``k T``, up to the drift of a clock that adds ``T`` each
    tick (:func:`robosmc.timing.tick_time`: ``t += T`` in a user's loop,
    MuJoCo's ``data.time``); such a step is the grid step, bit for bit. At any
    other ``t`` the desired state is evaluated at ``t`` (slower), each such
    step counted in ``off_grid_ticks`` and the first one warned of.

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> from robosmc.uncertainty import ModelUncertainty
    >>> unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05)
    >>> ctrl = SuctionController(unc, lkc_trajectory(), bandwidth=20.0, period=1e-3)
    >>> ctrl.step(0.0, [0.4, -0.1, 0.2], [0.0, 0.0, 0.0]).shape
    (3,)
    """

    name = "suction"

    def __init__(
        self,
        uncertainty: ModelUncertainty,
        trajectory: Trajectory,
        *,
        bandwidth: float,
        period: float,
        surface: str = "integral",
        gains: str = "exact",
        bounds: str = "rigorous",
        balance: str = "dynamic",
        eta=0.1,
        scaling: str = "auto",
        horizon: float | None = None,
        cyclic: bool = False,
        lambda_desired=None,
        lambda_break: float | None = None,
        structure=None,
        structural_frequency: float | None = None,
        sampling_delay: float = 0.0,
        strict: bool = False,
        vacuous_tolerance: float = 0.1,
        torque_limits="file",
        design: SuctionDesign | None = None,
    ) -> None:
        if not isinstance(uncertainty, ModelUncertainty):
            raise InvalidParameter("uncertainty must be a ModelUncertainty (ModelUncertainty.links or .intervals)")
        super().__init__(uncertainty.nominal, trajectory, (period,))
        self.options = SuctionOptions(
            bandwidth=bandwidth, period=period, surface=surface, gains=gains, bounds=bounds, balance=balance,
            eta=eta, scaling=scaling, horizon=horizon, cyclic=cyclic, lambda_desired=lambda_desired,
            lambda_break=lambda_break,
            structure=structure, structural_frequency=structural_frequency, sampling_delay=sampling_delay,
            strict=strict, vacuous_tolerance=vacuous_tolerance, torque_limits=torque_limits)
        self._configure(uncertainty)
        self._design(design)
        self._choose_law()
        self._reset()
        self._scratch = self._new_scratch()  # rehearse's state (kept across resets; remade if its shapes differ)

    @classmethod
    def from_options(cls, uncertainty: ModelUncertainty, trajectory: Trajectory, options: SuctionOptions, *,
                     design: SuctionDesign | None = None) -> "SuctionController":
        """The controller of ``options`` (:class:`SuctionOptions`).

        Parameters
        ----------
        uncertainty : ModelUncertainty
            What is known.
        trajectory : Trajectory
            The desired motion.
        options : SuctionOptions
            Every other choice.
        design : SuctionDesign or None
            As in the constructor.
        """
        return cls(uncertainty, trajectory, design=design, **options.keywords())

    # ----- the choices, once --------------------------------------------------
    def _configure(self, uncertainty: ModelUncertainty) -> None:
        """The options resolved for this arm: per-joint values, the file's limits, the strategies."""
        o = self.options
        self.uncertainty = resolved_friction(uncertainty, self.trajectory, o.period + o.sampling_delay)
        self.surface, self.gains, self.bounds, self.balance, self.scaling = (o.surface, o.gains, o.bounds,
                                                                             o.balance, o.scaling)
        self.vacuous_tolerance, self.sampling_delay = float(o.vacuous_tolerance), float(o.sampling_delay)
        self.structural_frequency = None if o.structural_frequency is None else float(o.structural_frequency)
        self.lambda_desired = o.lambda_desired
        self.lambda_break = None if o.lambda_break is None else float(o.lambda_break)
        self.torque_limits = self._check_limits(o.torque_limits)
        self.bandwidth = self._positive("bandwidth", o.bandwidth)
        self.decoupling = inertia_model(o.structure, self.n)  # full or block-diagonal (S85 §3.1)
        self.structure = self.decoupling.groups  # the joint groups, or None
        self.eta = self._positive("eta", o.eta)
        self._surface = surface_named(o.surface)
        self.order = self._surface.order
        self._balance = balance_named(o.balance, self.periods[0], lambda_desired=o.lambda_desired,
                                      lambda_break=self.lambda_break)
        self._check_bandwidth(o.structural_frequency, o.sampling_delay, o.strict)

    def _design(self, design: SuctionDesign | None) -> None:
        """The desired-trajectory table, Remark 1's test and Remark 2's ρ, the static layers (or ``design``'s)."""
        T = self.periods[0]
        self.delay_window = delay_window(T, self.sampling_delay)
        self.cycle = self._cycle() if self.options.cyclic else 0
        if self.cycle:  # periods until the last repeats the one before (_settled); the table keeps all but it
            ticks = CYCLE_PERIODS[0] * self.cycle
            core.table_row(0, 1, 1)  # its first call (compiled, from Numba's cache: ms) now, not in a step
        else:
            span = check_positive("horizon", self.options.horizon if self.options.horizon is not None
                                  else self.trajectory.duration)
            ticks = int(np.floor(span / T + 1e-9)) + 1
        rows = (design.table.ticks if isinstance(design, SuctionDesign) else 0) if self.cycle else ticks
        fits = isinstance(design, SuctionDesign) and design.table.k_desired.shape == (rows, self.n) and (
            not self.cycle or rows % self.cycle == 0)
        if design is not None and not fits:
            got = design.table.k_desired.shape if isinstance(design, SuctionDesign) else type(design).__name__
            raise InvalidParameter(f"design must be the SuctionDesign of a controller with the same arguments: "
                                   f"{rows} ticks of {self.n} joints, got {got}")
        table = design.table if design is not None else self._tabulate(ticks)
        self.perron_root_max = table.perron_root_max
        self.rho = remark2_scale(self.perron_root_max, self.scaling)  # S85 Remark 2 (refused when off)
        self.covered_delay = T + self.sampling_delay  # θ: one hold plus the declared delay (theory §3.3)
        self.table = table if design is not None else table.covered(
            self.rho, self.bandwidth, T, self.sampling_delay, self._balance, self.uncertainty.friction, self.order,
            jump_torque(self.uncertainty))
        if self.cycle and design is None:
            self.table = self._one_settled_period(self.table, ticks)
        # the bounds at the measured state carry the same torque δ̄ (a time table) as k(X_d) does
        self._unc_run = replace(self.uncertainty, extra_acceleration=DelayAcceleration(self.table.dbar, T,
                                                                                       self.cycle))
        self.static_thickness = self._balance.static_thickness(self.table.beta_k_desired, self.bandwidth)

    def _tabulate(self, ticks: int) -> DesiredTable:
        return DesiredTable.build(self.uncertainty, self.trajectory, self.eta, period=self.periods[0], ticks=ticks,
                                  method=self.bounds, groups=self.structure)

    def _one_settled_period(self, table: DesiredTable, ticks: int) -> DesiredTable:
        """A cyclic table: tabulated over more periods until its last one repeats the one before
        (:func:`_settled`), or refused saying why."""
        cover = (self.rho, self.bandwidth, self.periods[0], self.sampling_delay, self._balance,
                 self.uncertainty.friction, self.order, jump_torque(self.uncertainty))
        for periods in CYCLE_PERIODS:
            if periods * self.cycle != ticks:
                ticks = periods * self.cycle
                table = self._tabulate(ticks).covered(*cover)
            settled, name = _settled(table, self.cycle, periods)
            if settled is not None:
                return settled
        raise InvalidParameter(f"cyclic: the table's {name} over {CYCLE_PERIODS[-1]} periods of {self.cycle} "
                               f"ticks does not repeat: the motion does not repeat with that period or the design "
                               f"does not settle (balance='static' settles at once; else tabulate the run with "
                               f"horizon=)")

    def _cycle(self) -> int:
        """The motion's period in ticks (``cyclic``), or a refusal saying what works."""
        T, period = self.periods[0], getattr(self.trajectory, "period", None)
        if period is None:
            raise InvalidParameter(f"cyclic=True needs a periodic motion: {type(self.trajectory).__name__} has no "
                                   f"period (give Sinusoid(..., period=P), or tabulate the run with horizon=)")
        cycle = int(round(period / T))
        if cycle < 1 or abs(cycle * T - period) > 1e-9 * T:
            raise InvalidParameter(f"cyclic: the motion's period {period!r} s must be a whole number of sampling "
                                   f"periods ({T:g} s)")
        if cycle <= self.delay_window:
            raise InvalidParameter(f"cyclic: a period of {cycle} ticks is shorter than the delay window "
                                   f"({self.delay_window} ticks)")
        return cycle

    def _choose_law(self) -> None:
        """The gains object, and what the compiled tick reads that never changes: the design's tables and
        strategies (:data:`~robosmc.design.tick_state.DESIGN`) and the declared set (``DECLARED``)."""
        tb, fr, n = self.table, self.uncertainty.friction, self.n
        friction = np.array([fr.viscous, fr.coulomb, fr._scale] if fr.active else
                            [np.zeros(n), np.zeros(n), np.ones(n)], dtype=float)
        self._gains = (ExactGains(self._unc_run, self.model, method=self.bounds, decoupling=self.decoupling,
                                  friction=friction) if self.gains == "exact"
                       else SimplifiedGains(self._unc_run, self.model))
        balance, surface, decoupling = self._balance, self._surface, self.decoupling
        self._constants = DESIGN.new(
            tables=_stacked([tb.q_d, tb.qd_d, tb.qdd_d, tb.k_desired, tb.G, tb.beta, tb.c, tb.zeta,
                             tb.beta_min]),  # (9, ticks, n): core.DESIRED_ROWS
            friction=friction, dbar=np.ascontiguousarray(tb.dbar), cycle=self.cycle,
            limits=np.zeros(0) if self.torque_limits is None else np.ascontiguousarray(self.torque_limits),
            mask=decoupling.mask, period=self.periods[0], rho=self.rho, eta=self.eta, scale=self.scaling == "auto",
            one_sided=self.bounds == "rigorous",
            shift=balance.shift, advance=balance.advance, states=surface.states, integrate=surface.integrate,
            inertia=decoupling.inertia, coupling=decoupling.coupling)
        self._declared = self._gains.declared_set()
        self._table_ticks, self._period = tb.ticks, self.periods[0]

    @property
    def table_ticks(self) -> int | None:
        """The ticks ``0 .. table_ticks - 1`` whose gains the design's table holds (``horizon``); a later tick's
        are computed on line, milliseconds a tick on a 7-DOF arm (the same certificate, a slower step). ``None``
        for a cyclic table, which covers a run of any length. A runtime loop warns before it steps past it."""
        return None if self.cycle else self._table_ticks

    @property
    def design(self) -> SuctionDesign:
        """The off-line design (table and ρ), to share with controllers of other plants
        (:class:`SuctionDesign`)."""
        return SuctionDesign(self.table, self.rho)

    def _positive(self, name: str, value) -> np.ndarray:
        v = np.ascontiguousarray(as_vector(name, value, self.n))
        if np.any(v <= 0):
            raise InvalidParameter(f"{name} must be finite and > 0 per joint, got {v.tolist()}")
        return v

    def _check_limits(self, limits) -> np.ndarray | None:
        if isinstance(limits, str) and limits == "file":
            return file_torque_limits(self.uncertainty.nominal)
        return None if limits is None else self._positive("torque_limits", limits)

    def _check_bandwidth(self, frequency, delay, strict) -> None:
        if frequency is None and not delay:
            return
        lim = bandwidth_limit(structural_frequency=frequency, sampling_rate=1 / self.periods[0], delay=delay)
        lam_max = float(self.bandwidth.max())
        if self.lambda_desired is not None:
            lam_max = max(lam_max, float(np.max(self.lambda_desired(0.0))))
        if lam_max > lim.value:
            msg = f"bandwidth {lam_max:g} rad/s exceeds the admissible {lim.value:.4g} rad/s ({lim.explanation})"
            if strict:
                raise InvalidParameter(msg)
            warnings.warn(msg, stacklevel=4)

    def _desired_at(self, t: float):
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        return desired_gain(self._unc_run, q_d, qd_d, qdd_d, t, self.eta, method=self.bounds,
                            structure=self.structure)

    def _row(self, tick: int) -> int:
        """The table's row for ``tick`` (:func:`~robosmc.design.suction_core.table_row`; beyond a table that is
        not cyclic, ``tick`` itself: no row)."""
        return core.table_row(tick, self.table.ticks, self.cycle) if self.cycle else tick

    def desired_margins(self, tick: int, t: float):
        """``(G, β, c, ζ, β_min)`` at the desired state of ``tick`` (table or on line)."""
        tb, tick = self.table, self._row(tick)
        if tick < tb.ticks:
            return tb.G[tick], tb.beta[tick], tb.c[tick], tb.zeta[tick], tb.beta_min[tick]
        _, g, _ = self._desired_at(t)
        return g.G, g.beta, g.c, g.zeta, g.beta_min

    def desired_gains(self, tick: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(ρ k(X_d), ρ β k(X_d))`` at integer ``tick`` (table or on line)."""
        tb, tick = self.table, self._row(tick)
        if tick < tb.ticks:
            return tb.k_desired[tick], tb.beta_k_desired[tick]
        k_desired, g, _ = self._desired_at(t)
        return self.rho * k_desired, self.rho * g.beta * k_desired

    # ----- the running state: one compiled structure ----------------------------------------
    @property
    def state(self):
        """The running state, which the compiled tick reads and writes: a
        :data:`~robosmc.design.tick_state.TICK` (``running``: ∫e, λ, λ̇, Φ, the command ring; ``layers``: the
        certificate filter; ``record``: the rows so far; ``design``, ``declared``: what never changes)."""
        return self._state

    @property
    def thickness(self) -> np.ndarray:
        """The current boundary-layer thickness Φ per joint."""
        return self._state.running.phi.copy()

    def _reset(self) -> None:
        self.off_grid_ticks = 0
        n, lam = self.n, self.bandwidth.copy()
        self._filters = self._balance.filters(self.bandwidth)
        phi = np.array(self._balance.initial_thickness(self.table.beta_k_desired, self.bandwidth), dtype=float)
        self._layers = BoundaryLayerBound(self.order, self.periods[0], channels=n)
        self._layers.reset(phi, lam)
        w = self.delay_window
        running = RUNNING.new(int_e=np.zeros(n), lam=lam, lam_dot=np.zeros(n), phi=phi,
                              commands=np.zeros((w + 1, n)),  # the last w + 1 commands (theory §3.3)
                              command_ticks=np.full(w + 1, -1, dtype=np.int64),  # and their ticks
                              offgrid=np.zeros((len(core.DESIRED_ROWS), 1, n)))
        self._bind(running)

    def _bind(self, running, record=None) -> None:
        """The tick's structure over ``running``, this controller's layers, ``record`` (default a new one) and the
        constants."""
        if record is None:
            reserved = getattr(self, "_reserved", 0)
            record = new_record(self.n, max(self.table.ticks + 1, reserved))
            if reserved:  # committed now: a first write to a fresh (huge) page inside a step costs milliseconds
                _commit(record.rows)
        self._state = TICK.new(running=running, layers=self._layers.state, record=record, design=self._constants,
                               declared=self._declared)
        self._record = record  # the same structure as state.record, whose getter boxes a new view (8 µs a read)
        self._latest = (-1, None)  # (tick, its row) that latest() read last

    def set_state(self, *, tick: int | None = None, integral_error=None, thickness=None,
                  bandwidth=None, bandwidth_rate=None) -> None:
        """Put the controller in a given internal state (analysis and tests: evaluate the law anywhere).

        The values are copied into the running state (never shared with the caller's arrays).

        Parameters
        ----------
        tick : int
            Index of the next tick (selects ``k(X_d)`` from the table).
        integral_error : (n,) array
            ``∫e`` (integral surface).
        thickness : (n,) array
            Φ, ``> 0``.
        bandwidth : float or (n,) array
            λ, ``> 0``.
        bandwidth_rate : float or (n,) array
            λ̇.
        """
        if tick is not None:
            self.tick = int(tick)
        running = self._state.running
        if integral_error is not None:
            running.int_e[:] = as_vector("integral_error", integral_error, self.n)
        if thickness is not None:
            running.phi[:] = self._positive("thickness", thickness)
        if bandwidth is not None:
            lam = running.lam
            lam[:] = self._positive("bandwidth", bandwidth)
            self._layers.retune(lam)
        if bandwidth_rate is not None:
            running.lam_dot[:] = as_vector("bandwidth_rate", bandwidth_rate, self.n)

    def continue_from(self, other: "SuctionController", *, restart=None, keep_record: bool = False) -> None:
        """Take over ``other``'s running state: a redesign in mid-run (docs/theory.md §5.3).

        The tick, ``∫e``, λ and λ̇ (and their filters), Φ, the certificate
        filter of the layers, the ring of the last commands and the count of
        steps off the tick grid carry over (copied), so that Φ and the
        precision bound stay continuous and the delay's premise keeps its
        history; only the design (the declared
        set, its table and gains) is this controller's. Both must share the
        period, the surface, the balance and the declared delay.

        Parameters
        ----------
        other : SuctionController
            The running controller.
        restart : (n,) array or None
            Restart the certificate instead: Φ becomes ``max(Φ, restart)`` and
            the layers' filter starts in steady state for it, which is
            rigorous when ``|s_i| <= restart_i`` held over the whole run so far
            (the filter's premise, :class:`~robosmc.design.BoundaryLayerBound`).
            For a switch from a design whose set did not contain the truth.
        keep_record : bool
            Record into this controller's own record's room, emptied (its rows dropped: read them before), not a
            new one: no memory is allocated, nor first touched, at the switch when the room was reserved before
            (:meth:`reserve`; a runtime loop's redesign). ``other`` keeps its record.
        """
        if not isinstance(other, SuctionController):
            raise InvalidParameter(f"other must be a SuctionController, got {type(other).__name__}")
        for name in ("periods", "surface", "balance", "delay_window", "n"):
            if getattr(self, name) != getattr(other, name):
                raise InvalidParameter(f"continue_from needs the same {name}: {getattr(self, name)!r} here, "
                                       f"{getattr(other, name)!r} in the running controller")
        restart = None if restart is None else self._positive("restart", restart)
        o = other.state.running
        running = RUNNING.new(int_e=o.int_e.copy(), lam=o.lam.copy(), lam_dot=o.lam_dot.copy(), phi=o.phi.copy(),
                              commands=o.commands.copy(), command_ticks=o.command_ticks.copy(),
                              offgrid=o.offgrid.copy())
        self.tick, self.off_grid_ticks = other.tick, other.off_grid_ticks
        self._filters = other._filters  # maps (λ, λ̇) -> the next; the state is running.lam, running.lam_dot
        self._layers = other._layers.copy()
        if restart is not None:
            running.phi[:] = np.maximum(running.phi, restart)
            self._layers = BoundaryLayerBound(self.order, self.periods[0], channels=self.n)
            self._layers.reset(running.phi, running.lam)
        record = None
        if keep_record:
            record = self._record
            record.count = 0
        self._bind(running, record)

    def held_command(self, tick: int) -> np.ndarray | None:
        """The command this controller gave at ``tick``, while it is in the ring of the last ``w + 1`` commands
        (the delay's premise keeps them, theory §3.3); ``None`` otherwise (a copy)."""
        tau = core.command_at(self._state, int(tick))
        return tau if tau.size else None

    # ----- the law, every tick -------------------------------------------------
    def _offgrid_rows(self, t: float, state) -> int:
        """The desired state, ``ρ k(X_d)`` and the margins ``(G, β, c, ζ, β_min)`` at a time off the tick grid or
        beyond the table, written into the off-grid rows (:data:`~robosmc.design.suction_core.DESIRED_ROWS`) of
        ``state`` (the running one, or a rehearsal's); returns -1, the row index that selects them."""
        k, tb = self._row(self.tick), self.table
        if k < tb.ticks:
            rows = self.trajectory.evaluate(t) + (tb.k_desired[k], tb.G[k], tb.beta[k], tb.c[k], tb.zeta[k],
                                                  tb.beta_min[k])
        else:
            k_desired, g, _ = self._desired_at(t)
            rows = self.trajectory.evaluate(t) + (self.rho * k_desired, g.G, g.beta, g.c, g.zeta, g.beta_min)
        state.running.offgrid[:, 0] = rows
        return -1

    def _table_row(self, t: float, k: int, state) -> int:
        """Tick ``k``'s row of the tables when tabulated at this exact time ``t``, else the off-grid rows of
        ``state`` (:meth:`_offgrid_rows`)."""
        if k >= self._table_ticks and self.cycle:  # beyond a cyclic table: its row of this tick's phase
            return self._row(k) if t == k * self._period else self._offgrid_rows(t, state)
        return k if k < self._table_ticks and t == k * self._period else self._offgrid_rows(t, state)

    def _on_grid(self, t: float, k: int) -> float:
        """Tick ``k``'s own time ``k T`` where ``t`` is it up to a clock that adds the period each tick
        (:func:`~robosmc.timing.tick_time`: a user's ``t += T``, MuJoCo's ``data.time``), so that such a loop reads
        the design's table as ``simulate`` does, bit for bit. Else ``t`` itself, off the tick grid: its desired
        state is evaluated at ``t`` (the off-grid rows, about 3x slower), counted in :attr:`off_grid_ticks`, and
        said once (a warning naming the tick's time)."""
        on = tick_time(t, k, self._period)
        if on is not None:
            return on
        self.off_grid_ticks += 1
        if self.off_grid_ticks == 1:
            on = k * self._period
            warnings.warn(f"{self.name}: a step at t = {t!r} s, not tick {k}'s time {k} T = {on!r} s "
                          f"(off by {t - on:.3g} s, more than a clock adding T each tick drifts): "
                          f"its desired state is evaluated at t, not read from the design's table (slower). "
                          f"Give each step its tick's time k T (robosmc.timing.tick_time); off_grid_ticks "
                          f"counts them; said once", stacklevel=5)
        return t

    def _step(self, t, q, qd):
        k = self.tick
        if t != k * self._period:  # a clock that adds the period, or a time off the grid
            t = self._on_grid(t, k)
        r = self._table_row(t, k, self._state)
        # the law (with the compensated friction in ĥ), the certificate filter, the hold and delay's premise, the
        # limits, the record, ∫e and Φ: one compiled call on the running state
        tau = self._gains.tick(t, q, qd, r, k, self._state)
        if self._filters is not None:  # λ moves: the next λ, and the layers' filter re-discretised for it
            running = self._state.running
            lam, lam_dot = self._balance.bandwidth_step(running.lam, running.lam_dot, t, self._filters)
            running.lam[:] = lam
            running.lam_dot[:] = lam_dot
            self._layers.retune(lam)
        return tau

    def rehearse(self, t: float, q: np.ndarray, qd: np.ndarray) -> None:
        """The next tick's step at ``(t, q, q̇)`` computed and dropped: nothing of this controller changes (the
        contract's optional ``rehearse``, :class:`~robosmc.controllers.base.Controller`). A runtime loop calls it
        shortly before a tick is due, so that the tick's step runs with its code and data in the caches.

        The compiled tick runs on a scratch state: this controller's running values and certificate filter
        copied into arrays of its own (:func:`~robosmc.design.tick_state.rehearsal_from`), its own record, the
        design and the declared set shared (read only; the Pinocchio workspace and the Jacobian buffer it writes
        are overwritten by every tick before they are read). λ's filter, the tick counter and the record stay
        as they were.

        Parameters
        ----------
        t : float
            The next tick's time (s).
        q, qd : (n,) arrays
            A measured state (the last one, say); finite, unchecked.
        """
        scratch = self._scratch
        if scratch is None or not rehearsal_from(self._state, scratch):
            scratch = self._scratch = self._new_scratch()
            rehearsal_from(self._state, scratch)
        k = self.tick
        if t != k * self._period:  # as the step will read it (:meth:`_on_grid`), nothing counted
            on = tick_time(t, k, self._period)
            t = t if on is None else on
        self._gains.tick(t, q, qd, self._table_row(t, k, scratch), k, scratch)

    def _new_scratch(self):
        """A :data:`~robosmc.design.tick_state.TICK` for :meth:`rehearse`: running arrays, a certificate filter and
        a one-row record of its own; this controller's design and declared set."""
        o = self._state.running
        running = RUNNING.new(int_e=o.int_e.copy(), lam=o.lam.copy(), lam_dot=o.lam_dot.copy(), phi=o.phi.copy(),
                              commands=o.commands.copy(), command_ticks=o.command_ticks.copy(),
                              offgrid=o.offgrid.copy())
        return TICK.new(running=running, layers=self._layers.copy().state, record=new_record(self.n, 1),
                        design=self._constants, declared=self._declared)

    def signals(self) -> dict[str, np.ndarray]:
        """The recorded signals and two derived from them after the run (not per tick): ``s_over_Phi`` and
        ``scaling_premise`` (1 where every other joint's ``|s_j| <= Φ_j/ρ``, Remark 2; all 1 when ρ = 1)."""
        out = {**super().signals(), **record_signals(self._record, self.n)}
        if out["s"].shape[0]:
            s, phi = out["s"], out["Phi"]
            out["s_over_Phi"] = s / phi
            if self.rho > 1:
                within = np.abs(s) <= phi / self.rho
                out["scaling_premise"] = (within.sum(axis=1, keepdims=True) - within >= self.n - 1).astype(float)
            else:
                out["scaling_premise"] = np.ones_like(s)
        return out

    def reserve(self, ticks: int) -> None:
        """Room for ``ticks`` rows in the compiled record now (committed, kept across resets): it never doubles
        inside a step while a runtime loop forgets it every ``ticks`` ticks; the base log's room too."""
        super().reserve(ticks)
        self._reserved = max(int(ticks), 1)
        record = self._record
        if record.rows.shape[0] < self._reserved:
            rows = _commit(np.empty((self._reserved, record.rows.shape[1])))
            rows[:record.count] = record.rows[:record.count]
            record.rows = rows
            self._latest = (-1, None)

    def forget(self) -> None:
        """Drop the recorded rows (their room stays allocated: memory stays flat); the running state stays."""
        super().forget()
        self._record.count = 0
        self._latest = (-1, None)

    def latest(self, name: str):
        """The last tick's ``name`` from the compiled record (its row's slice), else the base log's. The row is
        read once per tick (:func:`~robosmc.design.suction_core.last_row`): a live monitor's several reads of the
        same tick cost one compiled call."""
        columns = self._columns.get(name)
        if columns is None:
            return super().latest(name)
        if self._latest[0] != self.tick:
            self._latest = (self.tick, core.last_row(self._record))
        row = self._latest[1]
        return row[columns] if row.size else None

    @functools.cached_property
    def _columns(self) -> dict[str, slice]:
        """Each recorded signal's columns of a record row (what :meth:`latest` reads, at every tick of a loop)."""
        out, start = {}, 0
        for signal, width in record_columns(self.n):
            out[signal] = slice(start, start + width)
            start += width
        return out

    def sliding_margins(self, true_model, t: float, q, qd, *, friction=None) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate the sliding condition (26) for a given true robot at one state.

        Runs one step of the law from the controller's current internal state
        (see :meth:`set_state`), computes ``ṡ_i`` from ``true_model``'s
        dynamics (with an optional friction torque), and returns
        ``(margin, outside)``: ``margin_i = s_i ṡ_i - (Φ̇_i - η_i)|s_i|`` (the
        condition holds where it is <= 0) and the mask of joints outside
        their layers, where it is required.

        Parameters
        ----------
        true_model : RobotModel
            The true robot.
        t : float
            Tick time (s).
        q, qd : (n,) arrays
            The state.
        friction : (n,) array or None
            A friction torque the true robot has (N·m).
        """
        q = as_vector("q", q, self.n)
        qd = as_vector("qd", qd, self.n)
        running = self._state.running
        e_int, lam, lam_dot = running.int_e.copy(), running.lam.copy(), running.lam_dot.copy()
        tau = self.step(t, q, qd)
        sig = {k: v[-1] for k, v in self.signals().items()}
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        fr = np.zeros(self.n) if friction is None else as_vector("friction", friction, self.n)
        qdd = true_model.forward_dynamics(q, qd, tau - fr)
        xt = self._surface.states(e_int, np.ascontiguousarray(q - q_d), np.ascontiguousarray(qd - qd_d))
        s_dot = qdd - qdd_d + surface_terms(xt, lam, lam_dot)[1]
        s, Phi = sig["s"], sig["Phi"]
        phi_dot = self._balance.thickness_rate(Phi, sig["k_desired"], sig["beta"], lam)
        return s * s_dot - (phi_dot - self.eta) * np.abs(s), np.abs(s) > Phi

    def describe(self) -> dict:
        return {
            **super().describe(),
            "bandwidth": self.bandwidth.tolist(),
            "structure": None if self.structure is None else [list(g) for g in self.structure],
            "surface": self.surface,
            "gains": self.gains,
            "bounds": self.bounds,
            "balance": self.balance,
            "eta": self.eta.tolist(),
            "scaling_rho": self.rho,
            "perron_root_max_on_trajectory": self.perron_root_max,
            "static_boundary_layer": None if self.static_thickness is None else self.static_thickness.tolist(),
            "vacuous_tolerance": self.vacuous_tolerance,
            "structural_frequency": self.structural_frequency,
            "sampling_delay": self.sampling_delay,
            "covered_delay": self.covered_delay, "delay_window": self.delay_window,
            "torque_limits": None if self.torque_limits is None else self.torque_limits.tolist(),
            "uncertainty": self.uncertainty.describe(),
        }


#: the bytes one copy or fill of :func:`_commit` and :func:`_stacked` handles at a time
CHUNK_BYTES = 1 << 18


def _stacked(arrays: list[np.ndarray]) -> np.ndarray:
    """``np.array(arrays, dtype=float)`` for arrays of one shape, copied chunk by chunk (:func:`_commit`'s
    reason: a thread that builds a controller beside a running loop holds the interpreter for tens of µs at a
    time; the tables may be mapped from files, each page then read here)."""
    out = np.empty((len(arrays), *np.shape(arrays[0])))
    step = max(CHUNK_BYTES // max(out[0, :1].nbytes, 1), 1)
    for i, a in enumerate(arrays):
        for start in range(0, out.shape[1], step):
            out[i, start:start + step] = a[start:start + step]
            checkpoint()  # a build beside a loop may park here (robosmc.controllers.idle)
    return out


def _commit(rows: np.ndarray, chunk_bytes: int = CHUNK_BYTES) -> np.ndarray:
    """``rows`` zeroed in place, chunk by chunk (256 KiB each): every page is mapped now, never at its first write
    inside a step, and another thread of the process (a redesign built beside a running loop) holds the
    interpreter for one chunk at a time (tens of µs), never for the whole room."""
    flat = rows.reshape(-1)
    step = max(chunk_bytes // flat.itemsize, 1)
    for start in range(0, flat.size, step):
        flat[start:start + step] = 0.0
        checkpoint()
    return rows
