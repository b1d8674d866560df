"""The running state a compiled suction tick reads and updates, held in one object.

A tick of :class:`~robosmc.controllers.SuctionController` needs some
thirty arrays and numbers: ``∫e``, λ, λ̇, Φ, the certificate filter of
the boundary layers, the ring of past commands, the friction rows, the
delay's table, the torque limits (and, for the exact law, the declared
set's directions and weights). Passed one by one from Python, their
conversion cost more than a third of the exact tick. Here they are bound
once into a :class:`TickState`, which a compiled call takes as one
argument (a structure reference costs about as much to pass as five
arrays); the tick writes ``∫e``, Φ, the filter states and the rings in
place, into the very arrays the controller holds.

It is a Numba structure reference; with ``NUMBA_DISABLE_JIT=1`` it is a
plain namespace with the same attributes, so that
:mod:`robosmc.design.suction_core` runs as plain Python on them.

A controller rebinds (builds a new state) whenever it replaces one of
these arrays (reset, :meth:`~robosmc.controllers.SuctionController.set_state`,
a redesign, a new λ); between rebinds every array is only ever written in
place.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from numba import config, njit, types
from numba.experimental import structref
from numba.typed import List

_F1, _F2, _F3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]
_I1, _I2 = types.int64[::1], types.int64[:, ::1]
_F2F = types.Array(types.float64, 2, "F")  # a column-major (Eigen) matrix of Pinocchio's workspace

#: The fields of :class:`TickState`, in constructor order, and their types: the controller's running state and
#: constants.
CONTROLLER_FIELDS = (
    ("int_e", _F1), ("lam", _F1), ("lam_dot", _F1), ("phi", _F1),  # ∫e, λ, λ̇, Φ
    ("W", _F3), ("V", _F3), ("cst", _F2), ("hist", _F3), ("head", _I1), ("lags", _I2), ("Ad", _F3), ("Bd", _F2),
    ("commands", _F2), ("cticks", _I1),  # the ring of the last w + 1 commands and their ticks (theory §3.3)
    ("fr", _F2),  # the compensated friction's rows (b̂, F̂_c, v_s)
    ("dbar", _F2),  # the hold and delay's δ̄ per tick
    ("limits", _F1),  # the actuators' torque limits (empty: none)
    ("mask", _F2),  # 1 inside the decoupled design's blocks, 0 outside
    ("status", _F1),  # the exact tick's (status, Perron bound of a refusal), written by the tick
    ("tables", _F3),  # the desired state, gains and margins per tick (suction_core.DESIRED_ROWS)
    ("offgrid", _F3),  # the same nine rows for one time off the tick grid (row -1), written by the controller
    ("extra", _F1),  # a further torque bound at the measured state (ModelUncertainty.extra_torque), or zeros
    ("rows", _F2),  # the record, one row per tick (suction_core.ROW_SIGNALS; the controller's RowLog buffer)
    ("period", types.float64), ("order", types.int64), ("dynamic", types.boolean), ("decoupled", types.boolean),
    ("rho", types.float64),  # Remark 2's ρ
)

#: The fields the exact law's rigorous bounds read: the declared set (:func:`no_rigorous` for a law without).
RIGOROUS_FIELDS = (
    ("J", _F3),  # the local Jacobian of every body (a buffer, written each tick)
    # where Pinocchio's computeJointJacobians leaves the world Jacobian and the body placements (views of its
    # workspace, or buffers the controller fills): J[joints[i]] = Ad(rotations[i], translations[i])⁻¹ Jw on
    # the columns support[i] (suction_core.local_jacobians)
    ("Jw", _F2F), ("rotations", types.ListType(_F2F)), ("translations", types.ListType(_F1)),
    ("joints", _I1), ("support", _I2),
    ("I6", _F3), ("bodies", _I1), ("arm", _F3), ("links", _F2),  # per direction: spatial inertia, body, armature
    ("theta", _F1), ("w", _F1),  # the nominal link parameters, the directions' weights
    ("terms", _F2), ("margin", types.float64),  # ModelUncertainty.torque_terms
    ("acc", _F2),  # the law's further acceleration bound per tick (the hold and delay's δ̄)
    ("eta", _F1), ("scale", types.boolean),  # η, whether Remark 2 may scale at one state
)

#: Every field of :class:`TickState`.
TICK_STATE_FIELDS = CONTROLLER_FIELDS + RIGOROUS_FIELDS


@structref.register
class TickStateType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class TickState(structref.StructRefProxy):
    """The compiled tick's view of a suction controller's state and constants (built by :func:`tick_state`)."""


structref.define_boxing(TickStateType, TickState)
_TICK_STATE = TickStateType(list(TICK_STATE_FIELDS))
_NAMES = tuple(name for name, _ in TICK_STATE_FIELDS)


@njit(cache=True)
def _new_tick_state(int_e, lam, lam_dot, phi, W, V, cst, hist, head, lags, Ad, Bd, commands, cticks, fr, dbar,
                    limits, mask, status, tables, offgrid, extra, rows, period, order, dynamic, decoupled, rho,
                    J, Jw, rotations, translations, joints, support, I6, bodies, arm, links, theta, w, terms, margin,
                    acc, eta, scale):
    st = structref.new(_TICK_STATE)  # filled field by field, in TICK_STATE_FIELDS order
    st.int_e, st.lam, st.lam_dot, st.phi = int_e, lam, lam_dot, phi
    st.W, st.V, st.cst, st.hist, st.head, st.lags, st.Ad, st.Bd = W, V, cst, hist, head, lags, Ad, Bd
    st.commands, st.cticks, st.fr, st.dbar, st.limits, st.mask, st.status = commands, cticks, fr, dbar, limits, mask, \
        status
    st.tables, st.offgrid, st.extra, st.rows = tables, offgrid, extra, rows
    st.period, st.order, st.dynamic, st.decoupled, st.rho = period, order, dynamic, decoupled, rho
    st.J, st.Jw, st.rotations, st.translations, st.joints, st.support = J, Jw, rotations, translations, joints, \
        support
    st.I6, st.bodies, st.arm, st.links = I6, bodies, arm, links
    st.theta, st.w, st.terms, st.margin, st.acc, st.eta, st.scale = theta, w, terms, margin, acc, eta, scale
    return st


@njit(cache=True)
def retune(st, lam, lam_dot, W, V, hist, lags, Ad, Bd):
    """Bind a new λ, λ̇ and the layers' filter for them (re-discretised) into ``st``: a λ that moves each tick
    (``balance="time-varying-lambda"``) without building the whole state again."""
    st.lam, st.lam_dot = lam, lam_dot
    st.W, st.V, st.hist, st.lags, st.Ad, st.Bd = W, V, hist, lags, Ad, Bd


def no_rigorous(n: int) -> dict:
    """The rigorous fields of a law that does not read them (simplified gains, other bounds): empty arrays."""
    return {"J": np.zeros((0, 6, n)), "Jw": np.zeros((6, n), order="F"), "rotations": [], "translations": [],
            "joints": np.zeros(0, dtype=np.int64), "support": np.zeros((0, n), dtype=np.int64),
            "I6": np.zeros((0, 6, 6)), "bodies": np.zeros(0, dtype=np.int64), "arm": np.zeros((0, n, n)),
            "links": np.zeros((0, 0)), "theta": np.zeros(0), "w": np.zeros(0), "terms": np.zeros((6, n)),
            "margin": 0.0, "acc": np.zeros((1, n)), "eta": np.zeros(n), "scale": False}


@njit(cache=True)
def _matrices():
    return List.empty_list(_F2F)


@njit(cache=True)
def _vectors():
    return List.empty_list(_F1)


@njit(cache=True)
def _append(items, a):
    items.append(a)


def typed_list(arrays, t) -> list:
    """``arrays`` as a Numba typed list of type ``t`` (``ListType`` of :data:`_F2F` or of 1-d arrays; a plain
    list without the JIT). The arrays are shared, not copied. Built by cached compiled functions: the typed
    list's own Python methods would compile at every process start."""
    if config.DISABLE_JIT:
        return list(arrays)
    if t.item_type == _F2F:
        out = _matrices()
    elif t.item_type == _F1:
        out = _vectors()
    else:
        raise TypeError(f"typed_list: no list of {t.item_type}")
    for a in arrays:
        _append(out, a)
    return out


def _array(name: str, t, v) -> np.ndarray:
    """``v`` as the array type ``t`` wants, the same object when it already is one (no copy: shared)."""
    dtype = np.int64 if t.dtype == types.int64 else np.float64
    a = np.asfortranarray(v, dtype=dtype) if t.layout == "F" else np.ascontiguousarray(v, dtype=dtype)
    if a.ndim != t.ndim:
        raise ValueError(f"tick_state: {name} must have {t.ndim} dimensions, got shape {a.shape}")
    return a


def _coerce(values: dict) -> list:
    """The values in field order, each as its field's type wants it (contiguous, of its dtype); an array that
    already is one is passed as it is (not copied), so that in-place writes reach the caller's array, and
    views of Pinocchio's workspace stay views."""
    missing = [name for name in _NAMES if name not in values]
    extra = [name for name in values if name not in _NAMES]
    if missing or extra:
        raise TypeError(f"tick_state: missing fields {missing}, unknown fields {extra}")
    out = []
    for name, t in TICK_STATE_FIELDS:
        v = values[name]
        if isinstance(t, types.Array):
            out.append(_array(name, t, v))
        elif isinstance(t, types.ListType):
            out.append(v if isinstance(v, List) else typed_list([_array(name, t.item_type, a) for a in v], t))
        elif t == types.boolean:
            out.append(bool(v))
        elif t == types.int64:
            out.append(int(v))
        else:
            out.append(float(v))
    return out


def tick_state(**values) -> TickState:
    """A :class:`TickState` over the given arrays (every name of :data:`TICK_STATE_FIELDS`).

    Arrays already contiguous and of the right dtype are shared, not
    copied: the compiled tick writes ``int_e``, ``phi``, ``cst``, ``hist``,
    ``head`` (one entry), ``commands``, ``cticks``, ``status``, ``rows`` and
    ``J`` in place.
    """
    args = _coerce(values)
    if config.DISABLE_JIT:
        return SimpleNamespace(**dict(zip(_NAMES, args)))
    return _new_tick_state(*args)
