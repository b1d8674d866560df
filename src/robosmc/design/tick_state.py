"""What a suction controller's compiled tick reads and writes: its running state, in compiled structures.

The structures below (:class:`~robosmc.design.structures.Structure`, one
field specification each) are the single owner of a
:class:`~robosmc.controllers.SuctionController`'s running state: the
controller reads them through :attr:`~robosmc.controllers.SuctionController.state`,
the compiled tick (:func:`robosmc.design.suction_core.rigorous_tick`,
:func:`~robosmc.design.suction_core.simplified_tick`) writes them in place.
One :data:`TICK` holds

- ``running`` (:data:`RUNNING`): ``∫e``, λ, λ̇, Φ and the ring of the last
  commands (the premise of the hold and delay's cover, theory §3.3);
- ``layers``: the certificate filter, the very structure its
  :class:`~robosmc.design.BoundaryLayerBound` owns
  (:data:`~robosmc.design.certificate.LAYER_FILTER`);
- ``record`` (:data:`RECORD`): one row per tick (``suction_core.ROW_SIGNALS``);
- ``design`` (:data:`DESIGN`): the desired trajectory's table, the
  compensated friction, δ̄, the limits, ρ, η, and the strategies chosen at
  construction (balance, surface, decoupling) as compiled functions;
- ``declared`` (:data:`DECLARED`): the declared set as the exact law's
  rigorous bounds read it at the measured state (empty for a law without).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from ..uncertainty import TorqueTerms
from .balance import ADVANCE, SHIFT
from .certificate import LAYER_FILTER
from .decoupling import COUPLING, INERTIA
from .structures import F1, F2, F2F, F3, I1, I2, Structure
from .suction_core import ROW_SIGNALS
from .surface import INTEGRATE, STATES

#: :class:`~robosmc.uncertainty.TorqueTerms` as a compiled value
TORQUE_TERMS = types.NamedTuple((F1,) * 6 + (types.float64,), TorqueTerms)

RUNNING = Structure("SuctionRunning", (
    ("int_e", F1), ("lam", F1), ("lam_dot", F1), ("phi", F1),  # ∫e, λ, λ̇, Φ
    ("commands", F2), ("command_ticks", I1),  # the last w + 1 commands and their ticks (theory §3.3)
    ("offgrid", F3),  # the desired rows (suction_core.DESIRED_ROWS) of one time off the tick grid, row 0
))

RECORD = Structure("TickRecord", (
    ("rows", F2),  # one row per tick, suction_core.ROW_SIGNALS; doubled when full
    ("count", types.int64),  # the rows kept
))

DESIGN = Structure("SuctionDesignState", (
    ("tables", F3),  # (9, ticks, n): the desired state, ρ k(X_d) and the margins per tick (DESIRED_ROWS)
    ("friction", F2),  # (3, n): the compensated friction's b̂, F̂_c, v_s (zeros, zeros, ones: none)
    ("dbar", F2),  # (ticks, n): the hold and delay's δ̄ per tick
    ("cycle", types.int64),  # a cyclic table's ticks per period (tick k reads row k mod cycle); 0: not cyclic
    ("limits", F1),  # the actuators' torque limits (empty: none)
    ("mask", F2),  # 1 inside a decoupled design's blocks, 0 outside
    ("period", types.float64), ("rho", types.float64),  # T; Remark 2's ρ
    ("eta", F1), ("scale", types.boolean),  # η; whether Remark 2 may scale (A5) at one state
    ("one_sided", types.boolean),  # whether Q is the rigorous Neumann bound (suction_core.lower_margin)
    ("shift", SHIFT), ("advance", ADVANCE),  # the balance: k̄ - k, Φ one tick on
    ("states", STATES), ("integrate", INTEGRATE),  # the surface: x̃, ∫e one tick on
    ("inertia", INERTIA), ("coupling", COUPLING),  # the decoupling: M_used, the known part of ΔR
))

DECLARED = Structure("DeclaredSet", (
    ("J", F3),  # the local Jacobian of every body (a buffer, written each tick)
    # where Pinocchio's computeJointJacobians leaves the world Jacobian and the body placements (views of its
    # workspace, or buffers the controller fills): J[joints[i]] = Ad(rotations[i], translations[i])⁻¹ Jw on
    # the columns support[i] (suction_core.local_jacobians)
    ("Jw", F2F), ("rotations", types.ListType(F2F)), ("translations", types.ListType(F1)),
    # and where its rnea(q, q̇, 0) leaves the bodies' spatial velocities and accelerations (gravity included)
    ("velocities", types.ListType(F1)), ("accelerations", types.ListType(F1)),
    ("joints", I1), ("support", I2),
    ("I6", F3), ("bodies", I1), ("arm", F3),  # per direction: spatial inertia, body, armature
    ("w", F1),  # the directions' weights
    # a payload in pieces (bounds.piece_weights): each piece's centre coefficients times the weights (none:
    # the box whole), and the pieces' half-widths
    ("shifts", F2), ("half", F1),
    ("terms", TORQUE_TERMS),  # ModelUncertainty.torque_terms
    ("acc", F2),  # the law's further acceleration bound per tick (the hold and delay's δ̄)
))

TICK = Structure("SuctionTick", (
    ("running", RUNNING.numba_type), ("layers", LAYER_FILTER.numba_type), ("record", RECORD.numba_type),
    ("design", DESIGN.numba_type), ("declared", DECLARED.numba_type),
))


def no_declared_set(n: int, terms: TorqueTerms):
    """The ``declared`` structure of a law that reads no declared set at the measured state: empty arrays."""
    return DECLARED.new(J=np.zeros((0, 6, n)), Jw=np.zeros((6, n), order="F"), rotations=[], translations=[],
                        velocities=[], accelerations=[], joints=np.zeros(0, dtype=np.int64),
                        support=np.zeros((0, n), dtype=np.int64), I6=np.zeros((0, 6, 6)),
                        bodies=np.zeros(0, dtype=np.int64), arm=np.zeros((0, n, n)), w=np.zeros(0),
                        shifts=np.zeros((0, 0)), half=np.zeros(0), terms=terms, acc=np.zeros((1, n)))


def record_columns(n: int) -> tuple[tuple[str, int], ...]:
    """``(signal, width)`` of a record row for ``n`` joints, in row order
    (:data:`~robosmc.design.suction_core.ROW_SIGNALS`)."""
    return tuple((name, n if width == "n" else int(width)) for name, width in ROW_SIGNALS)


def new_record(n: int, capacity: int):
    """An empty :data:`RECORD` with room for ``capacity`` rows (it doubles when full)."""
    width = sum(w for _, w in record_columns(n))
    return RECORD.new(rows=np.empty((max(int(capacity), 1), width)), count=0)


def record_signals(record, n: int) -> dict[str, np.ndarray]:
    """The kept rows of a :data:`RECORD`, split by signal, time-first, each ``(N, width)`` (copies)."""
    rows = record.rows[: record.count]
    out, start = {}, 0
    for name, width in record_columns(n):
        out[name] = rows[:, start:start + width].copy()
        start += width
    return out


@njit(cache=True)
def rehearsal_from(state, scratch) -> bool:
    """A rehearsal's starting point (:meth:`~robosmc.controllers.SuctionController.rehearse`): ``state``'s running
    values and certificate filter copied into ``scratch`` (a :data:`TICK` with its own running arrays, filter and
    record, and ``state``'s design and declared set), its record emptied; a tick on ``scratch`` then computes what
    a tick on ``state`` would, and writes only ``scratch``. Returns False, copying nothing, where the shapes differ
    (a filter of other lags: the caller makes a new scratch)."""
    a, b, fa, fb = state.running, scratch.running, state.layers, scratch.layers
    if (a.commands.shape != b.commands.shape or a.offgrid.shape != b.offgrid.shape or fa.W.shape != fb.W.shape
            or fa.V.shape != fb.V.shape or fa.ring.shape != fb.ring.shape or fa.Ad.shape != fb.Ad.shape
            or fa.lags.shape != fb.lags.shape):
        return False
    b.int_e[:], b.lam[:], b.lam_dot[:], b.phi[:] = a.int_e, a.lam, a.lam_dot, a.phi
    b.commands[:], b.command_ticks[:] = a.commands, a.command_ticks
    fb.W[:], fb.V[:], fb.cascade[:], fb.ring[:] = fa.W, fa.V, fa.cascade, fa.ring
    fb.lags[:], fb.Ad[:], fb.Bd[:] = fa.lags, fa.Ad, fa.Bd
    fb.head = fa.head
    scratch.record.count = 0
    return True
