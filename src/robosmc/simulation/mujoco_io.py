"""A user's own MuJoCo simulation behind the runtime loop: their ``MjModel``/``MjData``, their stepping.

Where :class:`~robosmc.simulation.MujocoPlant` is robosmc's copy of a file,
run by robosmc, :class:`MujocoIO` is the :class:`~robosmc.runtime.PlantIO`
of a model and data the user owns (their scene, their objects, their
viewer): ``read()`` gives the named joints' ``(data.time, q, q̇)``,
``write(τ)`` holds ``τ`` in ``data.qfrc_applied`` on their degrees of
freedom (MuJoCo never clears it: a zero-order hold until the next write),
or hands it to the user's ``apply(data, τ)`` (a motor's ``ctrl``, say).
Three ways to drive it:

- :func:`run_mujoco`: the stepping loop, one loop tick then
  ``T / timestep`` calls of ``mj_step`` per tick; optionally paced at wall
  clock with MuJoCo's passive viewer (``viewer=True``);
- :class:`ControlCallback`: MuJoCo's own control callback
  (``mujoco.set_mjcb_control``), for a simulation someone else steps. The
  callback runs a tick when ``data.time`` reaches the next tick time
  ``k T`` after its first call (within half a time step) and otherwise
  leaves the held torque.
  MuJoCo calls it once per ``mj_step`` with the Euler and implicit
  integrators, at the step's start state; with RK4 it calls it at the four
  stages, the last with an intermediate state at the next step's time, so
  a tick there would read a state the arm never had: refused, naming what
  works (an Euler or implicit integrator, or :func:`run_mujoco`). The
  callback is process-wide in MuJoCo: the context manager puts the
  previous one back;
- the user's own loop: ``loop.tick()`` then their ``mj_step`` calls.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import InvalidParameter, as_vector
from ..timing import whole_ratio
from .mujoco_plant import _mujoco

__all__ = ["ControlCallback", "MujocoIO", "run_mujoco"]

#: MuJoCo's joint types with one degree of freedom (hinge, slide)
_ONE_DOF = (2, 3)


class MujocoIO:
    """The plant I/O of a user's MuJoCo model and data (module docstring).

    Parameters
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    joints : sequence of str or None
        The controlled joints, in the controller's order; default every hinge and slide joint of the model.
    apply : callable or None
        ``apply(data, tau)`` writes the torque where the user's model takes it; default
        ``data.qfrc_applied`` on the joints' degrees of freedom.
    """

    def __init__(self, model, data, *, joints=None, apply=None) -> None:
        mj = _mujoco()
        self.model, self.data = model, data
        if joints is None:
            ids = [j for j in range(model.njnt) if int(model.jnt_type[j]) in _ONE_DOF]
        else:
            ids = []
            for name in joints:
                j = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, str(name))
                if j < 0:
                    raise InvalidParameter(f"joints: the model has no joint named {name!r}")
                if int(model.jnt_type[j]) not in _ONE_DOF:
                    raise InvalidParameter(f"joints: {name!r} is not a hinge or slide joint")
                ids.append(j)
        if not ids:
            raise InvalidParameter("joints: the model has no hinge or slide joint to control")
        self.joints = tuple(mj.mj_id2name(model, mj.mjtObj.mjOBJ_JOINT, j) for j in ids)
        self.n = len(ids)
        self._qadr = np.array([model.jnt_qposadr[j] for j in ids])
        self._dadr = np.array([model.jnt_dofadr[j] for j in ids])
        if apply is not None and not callable(apply):
            raise InvalidParameter("apply must be a callable apply(data, tau), or None for qfrc_applied")
        self._apply = apply
        self.written = None  # the last torque written

    def read(self) -> tuple[float, np.ndarray, np.ndarray]:
        """``(data.time, q, q̇)`` of the controlled joints (copies)."""
        d = self.data
        return float(d.time), d.qpos[self._qadr].copy(), d.qvel[self._dadr].copy()

    def write(self, tau) -> None:
        """Hold ``tau`` (N·m) on the joints until the next write."""
        tau = as_vector("tau", tau, self.n)
        if self._apply is None:
            self.data.qfrc_applied[self._dadr] = tau
        else:
            self._apply(self.data, tau)
        self.written = tau


def _steps(loop, model) -> int:
    return whole_ratio(loop.T, float(model.opt.timestep), name="the control period (a whole number of MuJoCo "
                                                                 "timesteps)")


def run_mujoco(loop, seconds: float, *, viewer: bool = False, realtime: bool | None = None) -> dict:
    """Drive ``loop`` (a :class:`~robosmc.runtime.ControlLoop` on a :class:`MujocoIO`) for ``seconds``: per tick,
    ``loop.tick()`` then ``T / timestep`` ``mj_step`` calls.

    Parameters
    ----------
    loop : ControlLoop
        Its ``io`` a :class:`MujocoIO`; the period a whole multiple of the model's timestep.
    seconds : float
        Simulated time to run (s); fewer if the monitor stops the loop.
    viewer : bool
        Show MuJoCo's passive viewer (needs a display), synced after each tick.
    realtime : bool or None
        Pace ticks at wall clock (default: with the viewer).

    Returns
    -------
    dict
        ``{"ticks", "deadline_misses"}`` (misses counted only when paced).
    """
    io = loop.io
    if not isinstance(io, MujocoIO):
        raise InvalidParameter(f"run_mujoco needs a loop on a MujocoIO, got {type(io).__name__}")
    mj, model, data = _mujoco(), io.model, io.data
    steps = _steps(loop, model)
    ticks = int(round(float(seconds) / loop.T))
    realtime = viewer if realtime is None else bool(realtime)
    handle = None
    if viewer:
        import mujoco.viewer

        handle = mujoco.viewer.launch_passive(model, data)
    misses, start = 0, time.perf_counter()
    try:
        for k in range(ticks):
            if loop.stopped or (handle is not None and not handle.is_running()):
                break
            loop.tick()
            for _ in range(steps):
                mj.mj_step(model, data)
            if handle is not None:
                handle.sync()
            if realtime:
                wait = start + (k + 1) * loop.T - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                else:
                    misses += 1
    finally:
        if handle is not None:
            handle.close()
    return {"ticks": loop.k, "deadline_misses": misses}


class ControlCallback:
    """``loop`` run from MuJoCo's control callback while the context is open (module docstring).

    Parameters
    ----------
    loop : ControlLoop
        Its ``io`` a :class:`MujocoIO`, its period a whole multiple of the timestep.

    Examples
    --------
    >>> # with ControlCallback(loop):
    >>> #     for _ in range(1000):
    >>> #         mujoco.mj_step(model, data)   # someone else's stepping
    """

    def __init__(self, loop) -> None:
        io = loop.io
        if not isinstance(io, MujocoIO):
            raise InvalidParameter(f"ControlCallback needs a loop on a MujocoIO, got {type(io).__name__}")
        mj = _mujoco()
        if int(io.model.opt.integrator) == int(mj.mjtIntegrator.mjINT_RK4):
            raise InvalidParameter("ControlCallback: with MuJoCo's RK4 integrator the control callback is called "
                                   "at the four stages of a step, the last with an intermediate state, so a tick "
                                   "there would read a state the arm never had: use model.opt.integrator = "
                                   "mujoco.mjtIntegrator.mjINT_IMPLICITFAST (or Euler), or drive the loop from "
                                   "the stepping loop (robosmc.simulation.run_mujoco, or loop.tick() before "
                                   "your mj_step calls)")
        _steps(loop, io.model)
        self.loop, self._mj, self._half = loop, mj, 0.5 * float(io.model.opt.timestep)
        self._previous = None
        self.origin = None  # data.time at the first call: the loop's tick 0

    def __call__(self, model, data) -> None:
        loop = self.loop
        if self.origin is None:
            self.origin = float(data.time)
        if not loop.stopped and data.time - self.origin >= loop.k * loop.T - self._half:
            loop.tick()

    def __enter__(self) -> "ControlCallback":
        self._previous = self._mj.get_mjcb_control()
        self._mj.set_mjcb_control(self)
        return self

    def __exit__(self, *exc) -> None:
        self._mj.set_mjcb_control(self._previous)
