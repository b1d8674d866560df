"""The tool's guaranteed tube along a run, and the measured tool error against it (docs/theory.md §6).

At every tick where the run states a per-joint certificate ``B(t)``
(``precision_bound``), the tube's radius is
:func:`~robosmc.design.tool_tip.tool_bound` over the box ``|e_j| <= B_j(t)``
around the desired configuration, and its angle the bound on the tool
frame's rotation. The tube is *guaranteed* only where the joint certificate
is (:func:`~robosmc.simulation.certified.certified_ticks`): the same mask, so
a tick counted certified whose measured tool error leaves the tube is a
violation, never dropped. The measured error is the distance between the
tool point at the measured and at the desired configuration, through the
same model's kinematics (the plant's geometry is the model's: the declared
sets are inertial; a kinematic error is not covered, theory §6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..design.tool_tip import ToolFrame, tool_bounds
from ..errors import InvalidParameter
from .certified import certified_ticks

#: a measured tool error above the radius by more than this (m, rad) is a violation: the kinematics' rounding
#: over a metre of arm is about 1e-15 m, the bound's own arithmetic of the same order
TUBE_ROUNDING = 1e-12


@dataclass(frozen=True)
class ToolTube:
    """The tool frame's guaranteed tube along a run and the measured error.

    Attributes
    ----------
    frame : str
        The tool frame.
    t : (N,) array
        Tick times (s).
    radius, angle : (N,) arrays
        The tube's radius (m) and the bound on the frame's rotation (rad) at each tick (NaN where the run
        states no certificate).
    error, angle_error : (N,) arrays
        The measured tool-point distance (m) and frame rotation (rad) from the desired.
    certified : (N,) array of bool
        Where the tube is guaranteed: the joint certificate is, and the plant's tool point is where the model's
        kinematics put it (``kinematic_error`` within :data:`TUBE_ROUNDING`).
    kinematic_error : (N,) array
        ``|p_plant(q) - p_model(q)|`` (m) at the measured ``q``: the plant's geometry against the model's (0
        where the plant's kinematics were not read, ``kinematics = "model"``).
    desired, measured : (N, 3) arrays
        The tool point on the desired path and as measured (m, world).
    kinematics : str
        ``"plant"``: the measured error is the plant's own tool point; ``"model"``: the model's kinematics at
        the measured joints (a plant whose geometry the run cannot read).
    settle_time : float
        The metrics' transient (s): the largest radius and the tightness are taken after it.
    """

    frame: str
    t: np.ndarray
    radius: np.ndarray
    angle: np.ndarray
    error: np.ndarray
    angle_error: np.ndarray
    certified: np.ndarray
    kinematic_error: np.ndarray
    desired: np.ndarray | None = None
    measured: np.ndarray | None = None
    kinematics: str = "plant"
    settle_time: float = 0.0

    def signals(self) -> dict:
        """The tube as a result's signals (time-first): ``tool_desired`` and ``tool_measured`` ``(N, 3)`` (m),
        ``tool_tube_radius`` (NaN where not guaranteed), ``tool_error`` ``(N, 1)``: what the report draws."""
        radius = np.where(self.certified, self.radius, np.nan)
        return {"tool_desired": self.desired, "tool_measured": self.measured, "tool_tube_radius": radius[:, None],
                "tool_error": self.error[:, None]}

    @property
    def violations(self) -> int:
        """Certified ticks where the measured tool error (position or orientation) leaves the tube."""
        c = self.certified
        out = (self.error[c] > self.radius[c] + TUBE_ROUNDING) | (self.angle_error[c] > self.angle[c] +
                                                                  TUBE_ROUNDING)
        return int(np.sum(out))

    def to_dict(self) -> dict:
        """The ``summary.json`` fields of the tube (docs/outputs.md): metres and radians, ``None`` where no tick
        after the transient is certified."""
        after = self.certified & (self.t >= self.settle_time - 1e-12)
        pick = (lambda a: float(np.max(a[after]))) if after.any() else (lambda a: None)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(self.radius > 0, self.error / self.radius, 0.0)
        late = self.t >= self.settle_time - 1e-12
        finite = (lambda a: None if not a.size or not np.isfinite(np.max(a)) else float(np.max(a)))
        return {"tool_frame": self.frame, "tool_error_max": finite(self.error),
                "tool_error_max_after_settle": finite(self.error[late]),
                "tool_tube_radius_max": pick(self.radius), "tool_tube_angle_max": pick(self.angle),
                "tool_tube_tightness": pick(ratio), "tool_tube_violations": self.violations,
                "tool_certified_share": float(np.mean(self.certified)) if self.t.size else 0.0,
                "tool_kinematics": self.kinematics, "tool_kinematic_error_max": finite(self.kinematic_error),
                "tool_tube_void_cause": self.void_cause}

    @property
    def void_cause(self) -> str | None:
        """Why the tube is void where the joint certificate holds, or ``None``."""
        off = self.kinematic_error > TUBE_ROUNDING
        if not off.any():
            return None
        k = int(np.argmax(off))
        return (f"from t = {self.t[k]:.6g} s the plant's tool point is {self.kinematic_error[k]:.3g} m from where "
                f"the model's kinematics put it (up to {np.max(self.kinematic_error):.3g} m): link lengths or "
                f"joint offsets are in no declaration, so no tube is stated there")


class MujocoTool:
    """The tool frame as a MuJoCo plant places it: the MuJoCo body of the joint that carries the frame, and the
    frame's placement in that joint's frame from the model (for a URDF the joint's frame is its child link's, which
    is that body's; any other difference shows as ``tool_kinematic_error_max``).

    Parameters
    ----------
    plant : MujocoPlant
        The plant whose own kinematics (``mj_kinematics``) give the tool.
    tool : ToolFrame
        The frame, on the controller's model.
    """

    def __init__(self, plant, tool: ToolFrame) -> None:
        import mujoco

        m = tool.model.pin_model
        frame = m.frames[m.getFrameId(tool.frame)]
        joint = m.names[frame.parentJoint]
        try:
            self._body = int(plant.model.joint(joint).bodyid[0])
        except KeyError as exc:
            raise InvalidParameter(f"the MuJoCo plant has no joint {joint!r}, which carries the tool frame "
                                   f"{tool.frame!r} in the model") from exc
        self._mj, self._model, self._data = mujoco, plant.model, mujoco.MjData(plant.model)
        self._placement, self.frame = pin.SE3(frame.placement), tool.frame

    def pose(self, q) -> pin.SE3:
        """The frame's placement at ``q`` in MuJoCo's world."""
        d = self._data
        d.qpos[:] = q
        self._mj.mj_kinematics(self._model, d)
        return pin.SE3(d.xmat[self._body].reshape(3, 3).copy(), d.xpos[self._body].copy()) * self._placement


def tool_tube(result, tool: ToolFrame, *, plant_tool: ToolFrame | None = None,
              settle_time: float = 0.0) -> ToolTube:
    """The tube of ``result`` around its desired motion for the frame of ``tool`` (a run that states no
    certificate, a baseline's, has the measured error and no tube: radius NaN, no tick certified).

    Parameters
    ----------
    result : SimulationResult
        A run of ``tool.model``'s joints (its ``q``, ``q_d`` and ``precision_bound``).
    tool : ToolFrame
        The tool frame and the model whose kinematics give the tube and the desired path.
    plant_tool : ToolFrame, MujocoTool or None
        The same frame as the plant places it (its own geometry, e.g. perturbed link lengths; MuJoCo's bodies):
        the measured tool point. ``None``: the model's kinematics at the measured joints (``kinematics =
        "model"``).
    settle_time : float
        Where the metrics' transient ends (s).

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.simulation import SimulationResult
    >>> z = np.zeros((3, 2)); q_d = np.array([[0.3, 0.5]] * 3); q = q_d + 1e-3
    >>> run = SimulationResult(t=np.arange(3) * 1e-3, q=q, qd=z, q_d=q_d, qd_d=z, tau=z, tau_applied=z,
    ...                        signals={"precision_bound": z + 2e-3})
    >>> tube = tool_tube(run, ToolFrame(load("planar2")))
    >>> tube.violations, bool(np.all(tube.error < tube.radius))
    (0, True)
    """
    bound = result.signals.get("precision_bound")
    mask = certified_ticks(result)
    if bound is None or mask is None or bound.shape != result.q.shape:  # no certificate: the error alone
        bound, mask = np.full(result.q.shape, np.nan), np.zeros(result.t.size, dtype=bool)
    radius, angle = tool_bounds(tool, result.q_d, bound)
    truth = tool if plant_tool is None else plant_tool
    N = result.t.size
    error, turn, kin = np.zeros(N), np.zeros(N), np.zeros(N)
    desired, measured = np.full((N, 3), np.nan), np.full((N, 3), np.nan)
    for k in range(N):
        a = tool.pose(result.q_d[k])
        desired[k] = a.translation
        if not np.all(np.isfinite(result.q[k])):  # a diverged state: an error no tube contains
            error[k] = turn[k] = np.inf
            continue
        b = truth.pose(result.q[k])
        measured[k] = b.translation
        error[k] = np.linalg.norm(b.translation - a.translation)
        turn[k] = np.linalg.norm(pin.log3(a.rotation.T @ b.rotation))
        if plant_tool is not None:
            kin[k] = np.linalg.norm(b.translation - tool.position(result.q[k]))
    # the tube's premise, the model's geometry, fails from the first tick the plant's differs, to the run's end
    void = np.cumsum(kin > TUBE_ROUNDING) > 0
    mask = np.asarray(mask, dtype=bool) & np.isfinite(radius) & ~void
    return ToolTube(frame=tool.frame, t=np.asarray(result.t), radius=radius, angle=angle, error=error,
                    angle_error=turn, certified=mask, kinematic_error=kin, desired=desired, measured=measured,
                    kinematics="model" if plant_tool is None else "plant", settle_time=float(settle_time))
