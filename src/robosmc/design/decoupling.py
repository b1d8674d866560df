"""Which inertia matrix a manipulator's law multiplies ``u`` by: the full model or a decoupled one (S85 §3.1).

A decoupled design uses the block-diagonal part of ``R̂`` over groups of
joints (arm and wrist, say): ``τ = blockdiag(R̂) u + ĥ``. The neglected
blocks are a known ``N = blockdiag(R̂) - R̂`` that joins ``ΔR``: the rigorous
bounds gain ``|M_used⁻¹ N|`` (:func:`known_coupling`). The choice is made
once, as :class:`FullModel` or :class:`BlockDiagonal`, whose compiled
functions the controller's compiled tick calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from ..errors import InvalidParameter
from .linalg import matmul
from .structures import F2, function_type

INERTIA = function_type(F2(F2, F2))  # (R̂, mask) -> the inertia the law multiplies u by
COUPLING = function_type(types.void(F2, F2, F2, F2))  # (P, M_used⁻¹, M_used, R̂): P gains the known part of ΔR


@njit(cache=True)
def full_inertia(M, mask):
    """``R̂`` itself."""
    return M


@njit(cache=True)
def block_inertia(M, mask):
    """``R̂`` with every entry that couples two groups set to zero (``mask``: 1 inside the groups, 0 outside)."""
    return M * mask


@njit(cache=True)
def no_coupling(P, Linv, M_used, M):
    """The full model neglects nothing."""


@njit(cache=True)
def known_coupling(P, Linv, M_used, M):
    """``P += |M_used⁻¹ (M_used - R̂)|``, in place: the known part of ``ΔR`` of a simplified model
    (:func:`robosmc.design.bounds.closed_loop`, theory §3.2)."""
    P += np.abs(matmul(Linv, M_used - M))


def group_mask(groups, n: int) -> np.ndarray:
    """``(n, n)``: 1 where both joints lie in one of ``groups``, 0 elsewhere."""
    mask = np.zeros((n, n))
    for g in groups:
        mask[np.ix_(g, g)] = 1.0
    return mask


class FullModel:
    """The law uses ``R̂`` as it is."""

    groups = None
    inertia = staticmethod(full_inertia)  # compiled
    coupling = staticmethod(no_coupling)  # compiled

    def __init__(self, n: int) -> None:
        self.mask = np.ones((n, n))

    def used(self, M: np.ndarray) -> np.ndarray:
        """The inertia matrix the law multiplies ``u`` by."""
        return M


class BlockDiagonal(FullModel):
    """A decoupled design: the block-diagonal part of ``R̂`` over ``groups`` (S85 §3.1).

    Parameters
    ----------
    groups : tuple of tuples of int
        Joint indices, every joint in exactly one group.
    n : int
        The number of joints.
    """

    inertia = staticmethod(block_inertia)
    coupling = staticmethod(known_coupling)

    def __init__(self, groups: tuple, n: int) -> None:
        self.groups = groups
        self.mask = group_mask(groups, n)

    def used(self, M: np.ndarray) -> np.ndarray:
        return block_inertia(np.ascontiguousarray(M, dtype=float), self.mask)


def inertia_model(structure, n: int) -> FullModel:
    """:class:`FullModel` for ``structure=None``, else :class:`BlockDiagonal` over its groups, checked.

    Parameters
    ----------
    structure : sequence of joint-index groups, or None
        The decoupled design's groups (``[(0, 1, 2), (3, 4, 5)]``).
    n : int
        The number of joints.

    Examples
    --------
    >>> inertia_model([(0, 1), (2,)], 3).mask.tolist()
    [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    if structure is None:
        return FullModel(n)
    groups = tuple(tuple(int(i) for i in g) for g in structure)
    if sorted(i for g in groups for i in g) != list(range(n)):
        raise InvalidParameter(f"structure must split the joints 0..{n - 1} into disjoint groups, "
                               f"got {structure!r}")
    return BlockDiagonal(groups, n)
