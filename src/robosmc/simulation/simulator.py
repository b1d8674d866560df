"""The sampled-data scheduler: a controller closing the loop on a plant.

Timing (``docs/timing.md``, :mod:`robosmc.timing`): the fastest
controller period ``T`` defines integer ticks ``t_k = k T``. At each tick

1. the plant state just before ``t_k`` is recorded and measured;
2. ``controller.step(t_k, q_meas, qd_meas)`` returns the command ``τ_k``;
3. the actuator receives ``τ_{k-d}`` (delay of ``d`` samples; before the
   first command arrives, ``plant.initial_torque``), saturated;
4. the disturbance is sampled at ``(t_k, x_k)``;
5. the plant is integrated over ``[t_k, t_{k+1})`` with that torque held,
   by fixed-step RK4 (``substeps`` per tick) or SciPy's ``solve_ivp``.

After each tick the state is checked: a non-finite value or a joint speed
above ``plant.max_speed`` is a divergence, raised as
:class:`~robosmc.errors.SimulationDiverged` (time and state attached) or,
with ``on_divergence="return"``, returned as ``success=False``.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..controllers import Controller
from ..errors import InvalidParameter, SimulationDiverged, as_vector
from ..trajectories import Trajectory
from .integrators import rk4, solve_ivp_interval
from .plant import Plant
from .results import SimulationResult
from ..timing import n_ticks, tick_ratios, tick_times

INTEGRATORS = ("rk4", "solve_ivp")


def simulate(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    *,
    duration: float,
    q0=None,
    qd0=None,
    substeps: int = 1,
    integrator: str = "rk4",
    seed: int = 0,
    on_divergence: str = "raise",
    ivp_method: str = "DOP853",
    ivp_rtol: float = 1e-10,
    ivp_atol: float = 1e-12,
) -> SimulationResult:
    """Run ``controller`` on ``plant`` for ``duration`` seconds.

    Parameters
    ----------
    plant : Plant
    controller : Controller
        Reset at the start of the run.
    trajectory : Trajectory
        Recorded as ``q_d``, ``qd_d`` at the ticks (the controller holds its own).
    duration : float
        Simulated time (s); a whole number of fastest periods.
    q0, qd0 : array_like, optional
        Initial link state; default the trajectory's at ``t = 0``.
    substeps : int
        RK4 steps per tick, ``>= 1``.
    integrator : {"rk4", "solve_ivp"}
    seed : int
        Seeds the run's one ``numpy.random.Generator`` (noise, disturbances).
    on_divergence : {"raise", "return"}
    ivp_method, ivp_rtol, ivp_atol
        Passed to ``solve_ivp`` when ``integrator="solve_ivp"``.

    Returns
    -------
    SimulationResult

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.controllers import ComputedTorque
    >>> from robosmc.trajectories import lkc_trajectory
    >>> arm, traj = load("lkc3"), lkc_trajectory()
    >>> ct = ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3)
    >>> res = simulate(Plant(arm), ct, traj, duration=0.1)
    >>> res.q.shape
    (100, 3)
    """
    n = plant.n
    if controller.n != n:
        raise InvalidParameter(f"controller commands {controller.n} joints, plant has {n}")
    n_rec = plant.n_recorded
    if trajectory.n != n_rec:
        raise InvalidParameter(f"trajectory has {trajectory.n} joints, plant has {n_rec}")
    if integrator not in INTEGRATORS:
        raise InvalidParameter(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    if on_divergence not in ("raise", "return"):
        raise InvalidParameter(f"on_divergence must be 'raise' or 'return', got {on_divergence!r}")
    if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
        raise InvalidParameter(f"substeps must be a whole number >= 1, got {substeps!r}")
    tick_ratios(controller.periods)
    T = controller.periods[0]
    N = n_ticks(duration, T)
    t_grid = tick_times(T, N)
    q_d, qd_d, _ = trajectory.evaluate(t_grid)
    q0 = q_d[0] if q0 is None else as_vector("q0", q0, n_rec)
    qd0 = qd_d[0] if qd0 is None else as_vector("qd0", qd0, n_rec)

    advance = getattr(plant, "advance", None)  # a plant that integrates itself (MuJoCo)
    if advance is not None:
        plant.steps_per_tick(T)  # a time step that does not divide the period fails here, before running
    rng = np.random.default_rng(seed)
    controller.reset()
    x = plant.initial_state(q0, qd0)
    delay = int(plant.delay_samples)
    pending = deque([plant.initial_torque.copy() for _ in range(delay)])
    zero = np.zeros(n)
    Q, QD = np.empty((N, n_rec)), np.empty((N, n_rec))
    TAU = np.empty((N, n))
    TAUA = np.full((N, n), np.nan)  # stays NaN at a tick whose command was not finite
    rhs, saturate, disturbance = getattr(plant, "rhs", None), plant.saturate, plant.disturbance
    record, measure, check = plant.record, plant.measure, plant.failure
    failure: tuple[str, float] | None = None
    done = N
    for k in range(N):
        t = t_grid[k]
        tau = np.asarray(controller._advance(t, *measure(x, rng)), dtype=float)
        if k == 0 and tau.shape != (n,):
            raise InvalidParameter(f"controller {controller.name!r} returned a torque of shape {tau.shape}, "
                                   f"expected ({n},)")
        TAU[k] = tau
        if not math.isfinite(tau.sum()):  # a NaN or inf anywhere makes the sum non-finite
            Q[k], QD[k] = record(x, tau, zero, t)
            failure, done = (f"controller returned a non-finite torque {tau} at t = {t:.6g} s", t), k + 1
            break
        if delay:
            pending.append(np.array(tau, dtype=float))
            tau = pending.popleft()
        tau_a = saturate(tau)
        TAUA[k] = tau_a
        d = zero if disturbance is None else as_vector("disturbance", plant.sample_disturbance(t, x, rng), n)
        Q[k], QD[k] = record(x, tau_a, d, t)

        if advance is not None:
            x = advance(t, x, tau_a, d, T)
        elif integrator == "rk4":
            x = rk4(rhs, t, x, T, substeps, (tau_a, d))
        else:
            x = solve_ivp_interval(rhs, t, x, T, method=ivp_method, rtol=ivp_rtol, atol=ivp_atol, args=(tau_a, d))
        why = check(x)
        if why is not None:
            t_fail = (k + 1) * T
            failure, done = (f"simulation diverged at t = {t_fail:.6g} s: {why}", t_fail), k + 1
            break
    if failure is not None and on_divergence == "raise":
        raise SimulationDiverged(failure[0], t=failure[1], state=x)
    signals = {key: v[:done] for key, v in controller.signals().items()}
    meta = {
        "period": T,
        "periods": list(controller.periods),
        "duration": float(duration),
        "substeps": int(substeps),
        "integrator": integrator,
        "seed": int(seed),
        "controller": controller.describe(),
        "plant": plant.describe(),
    }
    return SimulationResult(
        t=t_grid[:done],
        q=Q[:done],
        qd=QD[:done],
        q_d=q_d[:done],
        qd_d=qd_d[:done],
        tau=TAU[:done],
        tau_applied=TAUA[:done],
        signals=signals,
        success=failure is None,
        message="" if failure is None else failure[0],
        diverged_at=None if failure is None else failure[1],
        meta=meta,
    )
