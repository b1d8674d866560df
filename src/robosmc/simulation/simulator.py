"""The sampled-data scheduler: a controller closing the loop on a plant.

Timing (``docs/timing.md``, :mod:`robosmc.timing`): the fastest
controller period ``T`` defines integer ticks ``t_k = k T``. At each tick

1. the plant state just before ``t_k`` is recorded and measured;
2. ``controller.step(t_k, q_meas, qd_meas)`` returns the command ``τ_k``;
   then ``controller.after_write()``, the part of its tick that comes after the
   torque is written (a runtime loop calls it after the write);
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

from collections import deque

import numpy as np
from numba import njit
from threadpoolctl import threadpool_limits

from ..controllers import Controller, as_controller
from ..errors import InvalidParameter, SimulationDiverged, as_vector
from ..trajectories import Trajectory
from .protocol import Integration, SimulatedPlant
from .results import SimulationResult
from ..timing import n_ticks, tick_ratios, tick_times


def simulate(plant: SimulatedPlant, controller: Controller, trajectory: Trajectory, *, duration: float, q0=None,
             qd0=None, substeps: int = 1, integrator: str = "rk4", seed: int = 0, on_divergence: str = "raise",
             ivp_method: str = "DOP853", ivp_rtol: float = 1e-10, ivp_atol: float = 1e-12) -> SimulationResult:
    """Run ``controller`` on ``plant`` for ``duration`` seconds; a :class:`SimulationResult`.

    Parameters
    ----------
    plant : SimulatedPlant
        Any plant of :mod:`robosmc.simulation.protocol` (``Plant``,
        ``NthOrderPlant``, ``MujocoPlant``).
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

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.controllers import ComputedTorque
    >>> from robosmc.simulation import Plant
    >>> from robosmc.trajectories import lkc_trajectory
    >>> arm, traj = load("lkc3"), lkc_trajectory()
    >>> simulate(Plant(arm), ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3), traj, duration=0.1).q.shape
    (100, 3)
    """
    controller = as_controller(controller)  # the contract's members only: any object that has them runs
    _check(plant, controller, trajectory, on_divergence)
    integration = Integration(integrator, substeps, ivp_method, ivp_rtol, ivp_atol)
    T = controller.periods[0]
    t_grid = tick_times(T, n_ticks(duration, T))
    q_d, qd_d, _ = trajectory.evaluate(t_grid)
    q0 = q_d[0] if q0 is None else as_vector("q0", q0, plant.n_recorded)
    qd0 = qd_d[0] if qd0 is None else as_vector("qd0", qd0, plant.n_recorded)
    advance = plant.stepper(T, integration)  # a plant whose step does not fit the period fails here
    controller.reset()
    x, traces, done, failure = _run(plant, controller, advance, plant.initial_state(q0, qd0), t_grid, T,
                                    np.random.default_rng(seed))
    Q, QD, TAU, TAUA, SAT = traces
    if failure is not None and on_divergence == "raise":
        raise SimulationDiverged(failure[0], t=failure[1], state=x)
    meta = {"period": T, "periods": list(controller.periods), "duration": float(duration),
            **_integration_meta(integration), "seed": int(seed), "controller": controller.describe(),
            "plant": plant.describe()}
    return SimulationResult(
        t=t_grid[:done], q=Q[:done], qd=QD[:done], q_d=q_d[:done], qd_d=qd_d[:done], tau=TAU[:done],
        tau_applied=TAUA[:done], signals=_signals(plant, controller, Q[:done], done),
        success=failure is None, message="" if failure is None else failure[0],
        diverged_at=None if failure is None else failure[1], meta=meta, saturated=SAT[:done])


def _integration_meta(integration: Integration) -> dict:
    """A result's ``substeps`` and ``integrator`` (and, for ``solve_ivp``, its ``ivp_*`` settings): what
    :meth:`Integration.from_options` rebuilds the run's integration from."""
    out = {"substeps": int(integration.substeps), "integrator": integration.method}
    if integration.method == "solve_ivp":
        out.update(ivp_method=integration.ivp_method, ivp_rtol=float(integration.rtol),
                   ivp_atol=float(integration.atol))
    return out


def _signals(plant: SimulatedPlant, controller: Controller, q: np.ndarray, done: int) -> dict:
    """The controller's signals over the ticks done, and where a plant with joint ranges (a MuJoCo file's) had
    one acting (``plant_joint_limit``, from the recorded positions ``q``)."""
    signals = {key: v[:done] for key, v in controller.signals().items()}
    missing = [s for s in controller.recorded if s not in signals]
    if missing and done:
        raise InvalidParameter(f"controller {controller.name!r} declares the signals {list(controller.recorded)} "
                               f"(its recorded) but did not record {missing}")
    engaged = getattr(plant, "limit_engaged", None)
    if engaged is not None:
        signals["plant_joint_limit"] = engaged(q).astype(float)
    return signals


def _check(plant: SimulatedPlant, controller: Controller, trajectory: Trajectory, on_divergence: str) -> None:
    """The arguments agree: sizes, periods (whole multiples of the fastest), the divergence policy."""
    if controller.n != plant.n:
        raise InvalidParameter(f"controller commands {controller.n} joints, plant has {plant.n}")
    if trajectory.n != plant.n_recorded:
        raise InvalidParameter(f"trajectory has {trajectory.n} joints, plant has {plant.n_recorded}")
    if on_divergence not in ("raise", "return"):
        raise InvalidParameter(f"on_divergence must be 'raise' or 'return', got {on_divergence!r}")
    tick_ratios(controller.periods)


#: ``|τ|²`` at or above this (N²m²) ends a run as diverged: the effort Σ|τ|²T over any budget of ticks stays finite
TORQUE_SQUARE_CEILING = 1e290

#: Exceptions that mean the numbers of a run left the representable or solvable range: the run diverged there
NUMERICAL_FAILURES = (ArithmeticError, np.linalg.LinAlgError)


@njit(cache=True)
def _in_range(tau) -> bool:
    """``|τ|² < TORQUE_SQUARE_CEILING`` (False for NaN and inf), compiled: a BLAS dot costs more at 1 kHz."""
    acc = 0.0
    for v in tau:
        acc += v * v
    return acc < TORQUE_SQUARE_CEILING


def _said(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def _run(*args):
    """:func:`_ticks` with one BLAS thread: the loop's matrices are 2-12 dimensional, so a second thread never
    helps, and its spin-wait takes the other core from a second simulation (two sweep workers ran 2x slower than
    one without this)."""
    with threadpool_limits(limits=1, user_api="blas"):
        return _ticks(*args)


def _ticks(plant: SimulatedPlant, controller: Controller, advance, x: np.ndarray, t_grid: np.ndarray, T: float,
           rng: np.random.Generator):
    """The tick loop (module docstring, steps 1-5); returns the last state, the traces, ticks done, failure."""
    n, n_rec, N = plant.n, plant.n_recorded, t_grid.size
    delay = int(plant.delay_samples)
    pending = deque([plant.initial_torque.copy() for _ in range(delay)])
    zero = plant.zero_disturbance  # a plant may skip adding its own (read-only) zero
    X = np.empty((N, 2 * n_rec))  # (q, q̇) per tick, as the plant records them
    whole = plant.records_state  # the record is x[:2 n_rec] itself: one row copy per tick
    span = 2 * n_rec
    TAU = np.empty((N, n))
    TAUA = np.full((N, n), np.nan)  # stays NaN at a tick whose command was not finite
    SAT = np.zeros(N)  # 1 where the actuators clipped the torque
    saturate, disturbance = plant.saturate, plant.disturbance
    record, measure, check = plant.record, plant.measure, plant.failure
    after_write = controller.after_write
    failure: tuple[str, float] | None = None
    for k in range(N):
        t = t_grid[k]
        try:
            tau = np.asarray(controller.advance(t, *measure(x, rng)), dtype=float)
            after_write()
        except NUMERICAL_FAILURES as exc:  # overflow, a singular or non-finite matrix inside the law
            X[k, :n_rec], X[k, n_rec:] = record(t, x, zero, zero)
            TAU[k] = np.nan
            failure = (f"simulation diverged at t = {t:.6g} s: the controller failed: {_said(exc)}", t)
            break
        if k == 0 and tau.shape != (n,):
            raise InvalidParameter(f"controller {controller.name!r} returned a torque of shape {tau.shape}, "
                                   f"expected ({n},)")
        TAU[k] = tau
        if not _in_range(tau):  # NaN, inf, or so large that the metrics' sums would overflow
            X[k, :n_rec], X[k, n_rec:] = record(t, x, tau, zero)
            failure = (f"controller returned a non-finite or out-of-range torque {tau} at t = {t:.6g} s", t)
            break
        if delay:
            pending.append(np.array(tau, dtype=float))
            tau = pending.popleft()
        tau_a = saturate(tau)
        TAUA[k] = tau_a
        if tau_a is not tau:  # saturate returns its argument when the plant has no limits
            SAT[k] = float(np.any(tau_a != tau))
        d = zero if disturbance is None else as_vector("disturbance", plant.sample_disturbance(t, x, rng), n)
        if whole:
            X[k] = x[:span]
        else:
            X[k, :n_rec], X[k, n_rec:] = record(t, x, tau_a, d)
        try:
            x = advance(t, x, tau_a, d)
        except NUMERICAL_FAILURES as exc:  # the integrator gave up, or the plant's arithmetic overflowed
            failure = (f"simulation diverged at t = {t:.6g} s: the plant failed: {_said(exc)}", t)
            break
        why = check(x)
        if why is not None:
            failure = (f"simulation diverged at t = {(k + 1) * T:.6g} s: {why}", (k + 1) * T)
            break
    done = N if failure is None else k + 1
    return x, _traces(X, n_rec, TAU, TAUA, SAT), done, failure


def _traces(X: np.ndarray, n_rec: int, TAU, TAUA, SAT) -> tuple:
    """``(q, q̇, τ, τ applied, saturated)`` per tick, ``q`` and ``q̇`` split from the recorded state rows."""
    return np.ascontiguousarray(X[:, :n_rec]), np.ascontiguousarray(X[:, n_rec:]), TAU, TAUA, SAT
