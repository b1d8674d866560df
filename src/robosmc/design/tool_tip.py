"""The tool frame's error bounded over a box of joint errors (docs/theory.md §6, ours).

The controllers certify each joint's error, ``|q_j - q_d,j| <= B_j`` at a
certified tick. What a user needs is where the tool is: the largest
distance between the tool frame's origin at ``q`` and at ``q_d`` over every
``q`` of that box, and the largest rotation between the two frames. Both
are bounded here rigorously, for every ``q`` in the box (not to first
order), from the frame Jacobian at ``q_d`` alone:

- **Distances to the axes, over the box** (§6, (T1)). ``ρ_j`` is the
  tool point's distance to joint j's axis (the norm of the Jacobian's
  linear column j; 1 for a prismatic joint). Over the box, ``ρ_j <= R_j``
  with ``R_j = ρ_j(q_d) + Σ_{k after j} R_k B_k``, from the last joint
  back (the tool point seen from joint j moves only with the joints after
  it, each moving it at most ``R_k`` per radian).
- **Position** (T2, T3): the smaller of the Lipschitz bound ``Σ_j R_j B_j``
  and the second-order one ``max over the box's vertices |J(q_d) e| +
  (1/2) Σ_jk R_max(j,k) B_j B_k`` (``|∂²p/∂q_j∂q_k| <= R_max(j,k)``). The
  second is exact to first order: its ratio to the true worst case tends to
  1 as the box shrinks.
- **Orientation** (T4): the rotation angle between the frames is at most
  ``Σ_j B_j`` over the revolute joints that carry the frame (the angle is a
  bi-invariant distance on SO(3), and one joint turns its frame by ``|e_j|``).

Only the joints on the frame's path from the base count; a joint that does
not carry the frame has a zero column and adds nothing. The geometry is the
model's: kinematic errors (link lengths, joint offsets) are not part of any
declaration and so of no bound.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import InvalidParameter
from ..models.robot import RobotModel

#: the first-order term is maximised over the box's 2^m vertices up to this many carrying joints; beyond it
#: the triangle inequality ``Σ_j |J_j| B_j`` (larger, still rigorous) takes its place
VERTEX_JOINTS = 12
#: Pinocchio's one-degree-of-freedom joints the bound covers (a helical joint, which turns and slides, is not)
REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


@dataclass(frozen=True)
class ToolFrame:
    """The frame whose origin is the tool point, on a model, and which joints carry it.

    Parameters
    ----------
    model : RobotModel
        The arm.
    frame : str or None
        A frame of the model; ``None``: the model's ``tip_frame``.

    Examples
    --------
    >>> from robosmc.models import load
    >>> ToolFrame(load("planar2")).carrying.tolist()
    [0, 1]
    """

    model: RobotModel
    frame: str | None = None

    def __post_init__(self) -> None:
        m = self.model.pin_model
        name = self.model.tip_frame if self.frame is None else self.frame
        if not m.existFrame(name):
            frames = sorted({f.name for f in m.frames if f.parentJoint > 0})
            raise InvalidParameter(f"tool frame {name!r} is not a frame of model {self.model.name!r}; frames on "
                                   f"moving bodies: {frames[:12]}{' ...' if len(frames) > 12 else ''}")
        fid = m.getFrameId(name)
        if m.frames[fid].parentJoint == 0:
            raise InvalidParameter(f"tool frame {name!r} of model {self.model.name!r} is on the fixed base: no "
                                   f"joint moves it, so it has no tracking error to bound")
        kinds = [m.joints[j].shortname() for j in range(1, m.njoints)]
        other = [(m.names[j + 1], k) for j, k in enumerate(kinds) if k not in REVOLUTE + PRISMATIC]
        if other:
            raise InvalidParameter(f"the tool bound covers revolute and prismatic joints only; model "
                                   f"{self.model.name!r} has {other}")
        object.__setattr__(self, "_revolute", np.array([k in REVOLUTE for k in kinds]))
        object.__setattr__(self, "frame", name)
        object.__setattr__(self, "_id", fid)
        object.__setattr__(self, "_data", m.createData())

    @property
    def carrying(self) -> np.ndarray:
        """The joints (velocity indices, base to tip) on the frame's path from the base."""
        m = self.model.pin_model
        joints = [j for j in m.supports[m.frames[self._id].parentJoint] if j > 0]
        return np.array([m.joints[j].idx_v for j in joints], dtype=int)

    @property
    def revolute(self) -> np.ndarray:
        """``(n,)`` booleans: which joints turn (revolute, continuous loaded as revolute) rather than slide."""
        return self._revolute

    def pose(self, q) -> pin.SE3:
        """The frame's placement at ``q`` (world)."""
        m = self.model.pin_model
        pin.framesForwardKinematics(m, self._data, np.asarray(q, dtype=float))
        return pin.SE3(self._data.oMf[self._id])

    def position(self, q) -> np.ndarray:
        """The tool point (the frame's origin) at ``q``, world coordinates (m)."""
        return self.pose(q).translation.copy()

    def jacobian(self, q) -> np.ndarray:
        """``(6, n)``: the frame's Jacobian at ``q``, linear rows first, world-aligned axes at the tool point."""
        m = self.model.pin_model
        return pin.computeFrameJacobian(m, self._data, np.asarray(q, dtype=float), self._id,
                                        pin.LOCAL_WORLD_ALIGNED).copy()


@dataclass(frozen=True)
class ToolBound:
    """The tool frame's worst error over a box of joint errors.

    Attributes
    ----------
    position : float
        Bound on ``|p(q) - p(q_d)|`` (m) for every ``q`` in the box.
    orientation : float
        Bound on the rotation angle between the frames at ``q`` and ``q_d`` (rad, at most π).
    lipschitz, second_order : float
        The two position bounds (T2, T3) whose smaller is ``position``.
    reach : (n,) array
        ``R_j`` (m): each joint's largest distance from the tool point to its axis over the box (T1); 1 for a
        prismatic joint, 0 for a joint that does not carry the frame.
    """

    position: float
    orientation: float
    lipschitz: float
    second_order: float
    reach: np.ndarray


def _vertex_signs(m: int) -> np.ndarray:
    """``(m, 2^(m-1))``: one sign pattern per pair of opposite vertices (``|Je| = |-Je|``)."""
    if m == 0:
        return np.zeros((0, 1))
    return np.array([(1.0,) + s for s in itertools.product((1.0, -1.0), repeat=m - 1)]).T


def tool_bound(tool: ToolFrame, q_d, box) -> ToolBound:
    """The tool frame's error bounded over ``{q : |q_j - q_d,j| <= box_j}`` (theory §6, (T1)-(T4)).

    Parameters
    ----------
    tool : ToolFrame
        The frame and its model.
    q_d : (n,) array
        The desired configuration (rad, m).
    box : (n,) array
        ``B_j >= 0``: each joint's certified error (rad; m for a prismatic joint).

    Examples
    --------
    >>> from robosmc.models import load
    >>> tool = ToolFrame(load("planar2"))
    >>> b = tool_bound(tool, [0.3, 0.5], [1e-3, 1e-3])
    >>> q = np.array([0.301, 0.499])  # a corner of the box
    >>> bool(np.linalg.norm(tool.position(q) - tool.position([0.3, 0.5])) <= b.position)
    True
    """
    n = tool.model.n
    q_d = np.asarray(q_d, dtype=float)
    B = np.asarray(box, dtype=float)
    if q_d.shape != (n,) or B.shape != (n,):
        raise InvalidParameter(f"q_d and box must have shape ({n},), got {q_d.shape} and {B.shape}")
    if not (np.all(np.isfinite(B)) and np.all(B >= 0)):
        raise InvalidParameter(f"box must be finite and >= 0 per joint, got {B.tolist()}")
    J = tool.jacobian(q_d)
    return _bound(J, B, tool.carrying, tool.revolute, _vertex_signs(min(tool.carrying.size, VERTEX_JOINTS)))


def _bound(J: np.ndarray, B: np.ndarray, carrying: np.ndarray, revolute: np.ndarray,
           signs: np.ndarray) -> ToolBound:
    """:func:`tool_bound` from the Jacobian at ``q_d`` (``signs``: :func:`_vertex_signs` of the carrying joints,
    or of the first :data:`VERTEX_JOINTS`)."""
    rho = np.where(revolute, np.linalg.norm(J[:3], axis=0), 1.0)
    R = np.zeros(B.size)
    after = 0.0  # Σ_{k after j} R_k B_k
    for j in carrying[::-1]:  # (T1), from the last carrying joint back
        R[j] = rho[j] + after if revolute[j] else 1.0  # a slide moves the point by exactly 1 m per metre
        after += R[j] * B[j]
    lipschitz = after  # (T2): Σ_j R_j B_j
    Bc, Rc = B[carrying], R[carrying]
    cols = J[:3, carrying] * Bc
    if carrying.size <= VERTEX_JOINTS:  # the largest |J e| over the box: at a vertex (a convex function)
        first = float(np.sqrt(np.max(np.sum((cols @ signs) ** 2, axis=0))))
    else:
        first = float(np.sum(np.linalg.norm(cols, axis=0)))
    upper = np.maximum.outer(np.arange(carrying.size), np.arange(carrying.size))  # max(j, k) along the path
    second = first + 0.5 * float(Bc @ Rc[upper] @ Bc)  # (T3)
    turn = float(np.sum(B[carrying][revolute[carrying]]))  # (T4)
    return ToolBound(position=min(lipschitz, second), orientation=min(turn, np.pi), lipschitz=lipschitz,
                     second_order=second, reach=R)


def tool_bounds(tool: ToolFrame, q_d: np.ndarray, box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`tool_bound` along a run: ``(position (N,), orientation (N,))`` for ``q_d`` and ``box`` ``(N, n)``;
    NaN where a row of ``box`` is not finite (no certificate stated there)."""
    q_d, box = np.atleast_2d(np.asarray(q_d, dtype=float)), np.atleast_2d(np.asarray(box, dtype=float))
    if q_d.shape != box.shape or q_d.shape[1] != tool.model.n:
        raise InvalidParameter(f"q_d and box must both have shape (N, {tool.model.n}), got {q_d.shape} and "
                               f"{box.shape}")
    carrying, revolute = tool.carrying, tool.revolute
    signs = _vertex_signs(min(carrying.size, VERTEX_JOINTS))
    pos, ang = np.full(q_d.shape[0], np.nan), np.full(q_d.shape[0], np.nan)
    for k in range(q_d.shape[0]):
        if np.all(np.isfinite(box[k])) and np.all(box[k] >= 0):
            b = _bound(tool.jacobian(q_d[k]), box[k], carrying, revolute, signs)
            pos[k], ang[k] = b.position, b.orientation
    return pos, ang


def joint_box_for_tip(tool: ToolFrame, q_d: np.ndarray, tip: float, *, cap: float = 0.1) -> np.ndarray:
    """A per-joint precision ``r`` (rad; m for a slide) whose box keeps the tool within ``tip`` metres all along
    the desired configurations ``q_d`` ``(N, n)``: ``max_t`` :func:`tool_bound` ``(q_d(t), r) <= tip``.

    Each carrying joint gets a share inverse to its largest lever on the motion (``max_t ρ_j``), so that each
    moves the tool about equally to first order; one factor on all of them is then bisected on the exact bound
    (which grows with every ``r_j``: a certificate within ``r`` keeps the tool within ``tip``). A joint that
    does not carry the frame, or whose share would exceed ``cap``, gets ``cap``.

    Examples
    --------
    >>> from robosmc.models import load
    >>> tool = ToolFrame(load("planar2"))
    >>> r = joint_box_for_tip(tool, np.array([[0.3, 0.5], [0.6, 0.2]]), 1e-3)
    >>> bool(max(tool_bound(tool, q, r).position for q in ([0.3, 0.5], [0.6, 0.2])) <= 1e-3)
    True
    """
    q_d = np.atleast_2d(np.asarray(q_d, dtype=float))
    if not (np.isfinite(tip) and tip > 0):
        raise InvalidParameter(f"tip precision must be > 0 m, got {tip!r}")
    n, carrying, revolute = tool.model.n, tool.carrying, tool.revolute
    lever = np.zeros(n)
    for q in q_d:
        lever = np.maximum(lever, np.where(revolute, np.linalg.norm(tool.jacobian(q)[:3], axis=0), 1.0))
    share = np.full(n, np.inf)
    share[carrying] = 1.0 / np.maximum(lever[carrying], 1e-12) / max(carrying.size, 1)

    def radius(alpha):
        box = np.minimum(alpha * share, cap)
        return max(tool_bound(tool, q, box).position for q in q_d), box

    lo, hi = 0.0, 1.0
    while radius(hi)[0] <= tip and hi < 1e6:  # the first-order share is a lower bound: grow until it is not
        lo, hi = hi, 2 * hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(mid)[0] <= tip else (lo, mid)
    return radius(lo)[1]


def tube_of(tool: ToolFrame, q_d: np.ndarray, certificate: np.ndarray) -> float:
    """The largest tube radius (m) along ``q_d`` ``(N, n)`` for a per-joint certificate that holds all along
    (its largest over the motion, ``(n,)``): an upper bound on the run's tube at every tick."""
    return max(tool_bound(tool, q, np.asarray(certificate, dtype=float)).position
               for q in np.atleast_2d(np.asarray(q_d, dtype=float)))
