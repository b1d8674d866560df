"""The certificate while Φ moves: ``|s| <= Φ`` turned into bounds on ``x̃, ..., x̃^(n-1)`` (docs/theory.md §2.3).

``x̃^(i) = h_i * s`` with ``h_i`` the impulse response of ``p^i/(p+λ)^(n-1)``
(``p = d/dt``). For any kernel ``g_i >= |h_i|``, ``|s| <= Φ`` gives
``|x̃^(i)(t)| <= (g_i * Φ)(t) =: B_i``, a linear filter of Φ computed from the
cascade ``c_j = (p+λ)^{-j} Φ``. ``g_i = |h_i|`` is the exact bound, for any
Φ(t): the adversarial ``s = Φ sgn h_i(t - ·)`` attains it.

- n <= 2: ``h_i`` does not change sign (or is ``δ - λe^{-λt}``, whose two parts
  add in absolute value), so ``g_i`` is the impulse response of
  ``(1 + λ/(p+λ))^i (p+λ)^{-(n-1-i)}``: exact, ``(2λ)^i Φ/λ^(n-1)`` for a
  constant Φ (the paper's bound).
- n = 3 (the manipulators' integral surface, x = ∫e): ``h_1 = (1 - λt)e^{-λt}``
  changes sign once, at ``T_1 = 1/λ``, and ``h_2 = δ + λ(λt - 2)e^{-λt}`` once, at
  ``T_2 = 2/λ``. ``|h| = ±(h - 2 h 1[t > T])``, and ``∫_T^∞ h(τ)Φ(t - τ)dτ`` is the
  free response over ``T`` of the cascade's state at ``t - T``. The filter keeps
  its past states (a ring of ``2/(λ dt) + 1`` samples per channel) and is exact:
  ``2/(eλ) Φ = 0.74Φ/λ`` on ``e`` and ``(2 + 2e⁻²)Φ = 2.27Φ`` on ``ė`` for a
  constant Φ (the paper's ``2Φ/λ`` and ``4Φ``).
  With a λ that moves after the start (time-varying bandwidth) the past states
  belong to another λ; from then on the filter uses the polynomial majorants
  :data:`ORDER3_ROWS` (``Φ/λ`` and ``2.5Φ``) with the current λ, a frozen-λ
  approximation.
- n >= 4: the positive majorants of the n <= 2 case, ``(2λ)^i Φ/λ^(n-1)``.

The filter starts in steady state for Φ(0) (the past as if ``|s| <= Φ(0)``
always held), which is rigorous when the error starts inside that bound.
"""

from __future__ import annotations

from math import comb

import numpy as np
from scipy.linalg import expm

from numba import njit, types

from ..errors import InvalidParameter, check_positive
from .structures import F2, F3, I2, Structure

#: Order 3 with a moving λ: ``B_i = Σ coefficient λ^power c_index`` per derivative i, with
#: ``c_j = (p+λ)^{-j} Φ``; majorants ``g_i >= |h_i|`` of the impulse responses (docs/theory.md §2.3)
ORDER3_ROWS = (
    ((0, 1.0, 2),),  # ∫e: 1/(p+λ)², a positive kernel (exact)
    ((0, 1.0, 1), (1, -1.0, 2), (2, 1.0, 3)),  # e: g = (1 - λt + (λt)²/2) e^{-λt} >= |(1 - λt) e^{-λt}|
    ((0, 1.0, 0), (1, 2.0, 1), (2, -1.0, 2), (3, 0.5, 3)),  # ė: δ + λ(2 - λt + (λt)²/4) e^{-λt}
)

#: Order 3, exact: ``(sign change at λt =, row of h's smooth part on [Φ, c_1, c_2, c_3] as powers of λ, sign of
#: |h| on [0, T))``: e: ``h = c_1 - λc_2``; ė: ``h - δ = -2λc_1 + λ²c_2`` (docs/theory.md §2.3)
ORDER3_EXACT = (
    (1.0, ((0, 1.0, 1), (1, -1.0, 2)), 1.0),
    (2.0, ((1, -2.0, 1), (2, 1.0, 2)), -1.0),
)

#: The longest past the exact order-3 filter keeps (samples); beyond it (λ dt < 2e-5) it uses the majorants
MAX_HISTORY = 100_000


def check_order(n: int) -> int:
    """``n`` as an int, or :class:`InvalidParameter` unless it is a whole number >= 1."""
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise InvalidParameter(f"order n must be a whole number >= 1, got {n!r}")
    return int(n)


def _rows(n: int) -> tuple:
    """The majorant rows ``(power of λ, coefficient, cascade index)`` for order ``n``.

    Orders 1 and 2 and ``n >= 4``: ``(1 + λ/(p+λ))^i (p+λ)^{-(n-1-i)}``
    (exact L1 gains for n <= 2); order 3: :data:`ORDER3_ROWS`.
    """
    if n == 3:
        return ORDER3_ROWS
    return tuple(tuple((m, float(comb(i, m)), n - 1 - i + m) for m in range(i + 1)) for i in range(n))


def _cascade(lam: float, m: int) -> np.ndarray:
    """The cascade ``c_k' = -λ c_k + c_{k-1}`` with Φ in the last slot (held): the augmented matrix."""
    A = np.zeros((m + 1, m + 1))
    for k in range(m):
        A[k, k] = -lam
        A[k, k - 1 if k else m] = 1.0  # stage k is fed by stage k-1; stage 0 by Φ (last slot)
    return A


def _row(terms, lam: float, m: int) -> np.ndarray:
    out = np.zeros(m + 1)  # on [Φ, c_1, ..., c_m]
    for power, coefficient, index in terms:
        out[index] += coefficient * lam**power
    return out


def _exact_tail(lam: float, dt: float, m: int):
    """Rows of the tail ``∫_T^∞ h(τ)Φ(t-τ)dτ`` on a past entry ``[Φ_j, c_j]``, and its lag in samples.

    The state at ``t - T`` lies inside the sample held at ``j = k - lag``
    (``lag = floor(T/dt) + 1``), ``r = t - T - t_j ∈ (0, dt]`` into it; the
    tail is the output of that state's free response over ``T``.
    """
    A = _cascade(lam, m)
    V, lags = np.zeros((3, m + 1)), np.zeros(3, dtype=np.int64)
    for i, (at, terms, sign) in enumerate(ORDER3_EXACT, start=1):
        T = at / lam
        lag = int(np.floor(T / dt)) + 1
        E = expm(A * (lag * dt - T))  # over r
        C = _row(terms, lam, m)[1:]  # on the c's
        free = C @ expm(A[:m, :m] * T)
        tail = np.concatenate(([free @ E[:m, m]], free @ E[:m, :m]))  # on [Φ_j, c_j]
        V[i], lags[i] = -2.0 * sign * tail, lag  # |h| = sign (h - 2 h 1[t > T])
    return V, lags


#: The certificate filter's state, one row per channel (:class:`BoundaryLayerBound` owns it; a controller's
#: compiled tick holds the same structure and advances it in place).
LAYER_FILTER = Structure("LayerFilter", (
    ("W", F3),  # (channels, n, m + 1): the bound of derivative i on [Φ, c_1 .. c_m]
    ("V", F3),  # (channels, n, m + 1): the exact order-3 tails on a past [Φ, c] (zeros without them)
    ("cascade", F2),  # (channels, m): the cascade c_j = (p + λ)^-j Φ
    ("ring", F3),  # (channels, L, m + 1): the past [Φ, c] the tails read (L = 0 without them)
    ("head", types.int64),  # where the ring is written next
    ("lags", I2),  # (channels, n): the tails' lags in samples (0: no tail)
    ("Ad", F3), ("Bd", F2),  # the cascade one sample on with Φ held: c <- A_d c + B_d Φ
))


@njit(cache=True)
def layer_bound(lf, phi):
    """The certificate ``B_i = Σ_m W_im c_m`` (``c_0 = Φ``) with the exact order-3 tails, ``(channels, n)``."""
    W, cascade = lf.W, lf.cascade
    channels, m = cascade.shape
    order = W.shape[1]
    out = np.empty((channels, order))
    for j in range(channels):
        for i in range(order):
            acc = W[j, i, 0] * phi[j]
            for q in range(m):
                acc += W[j, i, q + 1] * cascade[j, q]
            out[j, i] = acc
    ring = lf.ring
    if ring.shape[1] > 0:
        _add_tails(lf.V, ring, lf.head, lf.lags, out)
    return out


@njit(cache=True)
def _add_tails(V, ring, head, lags, out):
    """``out_ji += V_ji · ring_j[head - lag_ji]``: the exact order-3 tails, in place."""
    channels, order = lags.shape
    L, w = ring.shape[1], ring.shape[2]
    for j in range(channels):
        for i in range(order):
            if lags[j, i] == 0:
                continue
            slot = (head - lags[j, i]) % L
            acc = 0.0
            for q in range(w):
                acc += V[j, i, q] * ring[j, slot, q]
            out[j, i] += acc


@njit(cache=True)
def layer_step(lf, phi):
    """The filter one sample on with Φ held, in place: this sample's ``[Φ, c]`` into the ring (when it has one),
    then ``c <- A_d c + B_d Φ``."""
    cascade, ring = lf.cascade, lf.ring
    channels, m = cascade.shape
    if ring.shape[1] > 0:
        head = lf.head
        for j in range(channels):
            ring[j, head, 0] = phi[j]
            for q in range(m):
                ring[j, head, q + 1] = cascade[j, q]
        lf.head = (head + 1) % ring.shape[1]
    Ad, Bd = lf.Ad, lf.Bd
    out = np.empty((channels, m))
    for j in range(channels):
        for a in range(m):
            acc = Bd[j, a] * phi[j]
            for b in range(m):
                acc += Ad[j, a, b] * cascade[j, b]
            out[j, a] = acc
    cascade[:, :] = out


@njit(cache=True)
def layer_advance(lf, phi):
    """One tick of the certificate filter: the bound now (:func:`layer_bound`), then the filter one sample on
    (:func:`layer_step`)."""
    out = layer_bound(lf, phi)
    layer_step(lf, phi)
    return out


@njit(cache=True)
def layer_along(lf, Phi):
    """:func:`layer_advance` at every row of ``Phi`` (ticks, channels) in turn: the bounds on ``|e|`` and ``|ė|``
    per tick (the last two orders), without a Python call per tick (a design's table has up to 32,000)."""
    ticks, channels = Phi.shape
    e, ed = np.empty((ticks, channels)), np.empty((ticks, channels))
    for k in range(ticks):
        b = layer_advance(lf, np.ascontiguousarray(Phi[k]))
        m = b.shape[1]
        for j in range(channels):
            e[k, j], ed[k, j] = b[j, m - 2], b[j, m - 1]
    return e, ed


class BoundaryLayerBound:
    """A precision bound that follows a time-varying Φ(t) rigorously, for one or many channels.

    See the module docstring: exact for n <= 3 with λ constant (the filter of
    ``|h_i|``), the paper's ``(2λ)^i Φ/λ^(n-1)`` for a constant Φ and n <= 2,
    ``2/(eλ)Φ`` and ``2.27Φ`` for n = 3. For a shrinking Φ the bound lags, as
    the error does.

    The filter's state is one compiled structure, :attr:`state`
    (:data:`LAYER_FILTER`), which a controller's compiled tick may hold and
    advance itself (:func:`layer_advance`): both see the same state.

    Parameters
    ----------
    n : int
        Order of the system (derivatives 0..n-1 are bounded).
    dt : float
        Sample period (s); Φ is held over each sample, as the controller does.
    channels : int or None
        ``None``: one channel, scalar Φ and λ. An integer: that many
        independent channels, Φ and λ arrays of that length (vectorised).

    Examples
    --------
    >>> b = BoundaryLayerBound(3, 1e-3)
    >>> [round(float(x), 4) for x in b.reset(1.0, 10.0)]  # ∫e, e = 2/(eλ), ė = 2 + 2e^-2
    [0.01, 0.0736, 2.2707]
    """

    def __init__(self, n: int, dt: float, channels: int | None = None) -> None:
        self.n = check_order(n)
        self.dt = check_positive("dt", dt)
        self.channels = channels
        self._size = size = 1 if channels is None else int(channels)
        self._lam = None  # the λ the filter is discretised for (None: not yet)
        self._rows = _rows(self.n)
        self._m = m = max(idx for row in self._rows for _, _, idx in row)  # cascade stages c_1..c_m
        self._exact = self.n == 3  # order 3 keeps the exact tails until λ moves
        zeros = np.zeros((size, self.n, m + 1))
        self.state = LAYER_FILTER.new(W=zeros, V=zeros.copy(), cascade=np.zeros((size, m)), ring=_no_ring(size, m),
                                      head=0, lags=np.zeros((size, self.n), dtype=np.int64),
                                      Ad=np.zeros((size, m, m)), Bd=np.zeros((size, m)))

    @property
    def exact(self) -> bool:
        """Whether the bound is the exact ``|h_i| * Φ`` (False once λ moved, for n = 3, or for n >= 4)."""
        return self.n <= 2 or (self._exact and self._lam is not None)

    def _vec(self, x) -> np.ndarray:
        a = np.asarray(x, dtype=float)
        return a if a.shape == (self._size,) else np.ascontiguousarray(np.broadcast_to(a, (self._size,)))

    def _out(self, B: np.ndarray) -> np.ndarray:
        return B[0] if self.channels is None else B

    def reset(self, thickness, bandwidth) -> np.ndarray:
        """Start in steady state for ``Φ(0)``; return the bound at t = 0."""
        phi, lam = self._vec(thickness), self._vec(bandwidth)
        c = phi[:, None] / lam[:, None] ** np.arange(1, self._m + 1)
        self._lam, self._exact = None, self.n == 3
        self._discretise(lam)
        lf = self.state
        lf.cascade = c
        if self._exact:
            ring = lf.ring
            ring[:] = np.concatenate((phi[:, None], c), axis=1)[:, None, :]
        return self.bound(thickness, bandwidth)

    def _discretise(self, lam: np.ndarray) -> None:
        """The filter's matrices for ``λ`` (per channel), written into :attr:`state`; a λ that moves after the
        start ends the exact order-3 tails (the majorants from then on)."""
        m, size = self._m, lam.size
        Ad, Bd, W = np.zeros((size, m, m)), np.zeros((size, m)), np.zeros((size, self.n, m + 1))
        V, lags = np.zeros((size, self.n, m + 1)), np.zeros((size, self.n), dtype=np.int64)
        self._exact = self._exact and self._lam is None and bool(np.all(2.0 / (lam * self.dt) < MAX_HISTORY))
        for j, lm in enumerate(lam):
            E = expm(_cascade(lm, m) * self.dt)
            Ad[j], Bd[j] = E[:m, :m], E[:m, m]
            for i, row in enumerate(self._rows):  # B_i = Σ coefficient λ^power c_index, c_0 = Φ
                W[j, i] = _row(row, lm, m)
            if self._exact:
                for i, (_, terms, sign) in enumerate(ORDER3_EXACT, start=1):
                    W[j, i] = sign * _row(terms, lm, m) + (i == 2) * np.eye(m + 1)[0]  # ė: + |δ| = Φ
                V[j], lags[j] = _exact_tail(lm, self.dt, m)
        self._lam = lam.copy()
        lf = self.state
        lf.Ad, lf.Bd, lf.W, lf.V, lf.lags = Ad, Bd, W, V, lags
        lf.ring = np.zeros((size, int(lags.max()) + 1, m + 1)) if self._exact else _no_ring(size, m)
        lf.head = 0

    def _ensure(self, lam: np.ndarray) -> None:
        if self._lam is None or (lam != self._lam).any():
            self._discretise(lam)

    def bound(self, thickness, bandwidth) -> np.ndarray:
        """``B_i`` for ``i = 0..n-1`` from the current states and Φ (shape ``(n,)`` or ``(channels, n)``)."""
        self._ensure(self._vec(bandwidth))
        return self._out(layer_bound(self.state, self._vec(thickness)))

    def step(self, thickness, bandwidth) -> None:
        """Advance one sample with Φ and λ held."""
        self._ensure(self._vec(bandwidth))
        layer_step(self.state, self._vec(thickness))

    def retune(self, bandwidth) -> None:
        """Discretise the filter for a new λ now (a no-op for the λ it has): for a controller whose compiled tick
        advances :attr:`state` itself."""
        self._ensure(self._vec(bandwidth))

    def copy(self) -> "BoundaryLayerBound":
        """An independent filter in the same state (its own :attr:`state`)."""
        out = BoundaryLayerBound(self.n, self.dt, self.channels)
        out._lam, out._exact = (None if self._lam is None else self._lam.copy()), self._exact
        lf = self.state
        out.state = LAYER_FILTER.new(W=lf.W.copy(), V=lf.V.copy(), cascade=lf.cascade.copy(), ring=lf.ring.copy(),
                                     head=lf.head, lags=lf.lags.copy(), Ad=lf.Ad.copy(), Bd=lf.Bd.copy())
        return out

    def advance(self, thickness, bandwidth, *, same_bandwidth: bool = False) -> np.ndarray:
        """:meth:`bound` now, then :meth:`step`: the certificate of this tick, the filter one sample on.

        ``same_bandwidth=True`` promises λ is the value of the previous call
        (the 1 kHz path of a caller that knows it): the check is skipped.
        """
        if not same_bandwidth:
            self._ensure(self._vec(bandwidth))
        return self._out(layer_advance(self.state, self._vec(thickness)))


def _no_ring(channels: int, m: int) -> np.ndarray:
    """The ring of a filter without exact tails: no past kept."""
    return np.zeros((channels, 0, m + 1))
