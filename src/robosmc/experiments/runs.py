"""A reproduction's runs as data: each a :class:`RunSpec`, all executed by :func:`run_specs`.

A reproduction lists what it simulates (plant, controller, motion,
duration, and what its ``summary.json`` entry says of the run) and hands
the list to :func:`run_specs`, which simulates each in order, makes its
entry (:func:`~robosmc.experiments.common.run_entry`) and saves its result
under its own label (:func:`~robosmc.experiments.results_io.save_results`):
a label, its result and its entry cannot come apart. The runs go through
the executor of sweeps and of the certificate study
(:func:`~robosmc.experiments.executor.dispatch`), in this process.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..controllers import Controller
from ..models import RobotModel
from ..simulation import SimulationResult, simulate
from ..trajectories import Trajectory
from .common import run_entry
from .executor import dispatch
from .results_io import save_results


def _describe(controller: Controller) -> dict:
    return {"controller": controller.describe()}


@dataclass(frozen=True)
class RunSpec:
    """One simulated run of a reproduction.

    Attributes
    ----------
    name : str
        Its label (the run's ``name`` in ``summary.json`` and its saved result's).
    plant, controller : callables
        ``() -> plant`` and ``() -> controller``, built when the run starts.
    trajectory : Trajectory
        The motion (recorded as ``q_d``).
    duration : float
        Simulated time (s).
    entry : dict
        The other keywords of :func:`~robosmc.experiments.common.run_entry` (``robot``, ``controller``,
        ``settle_time``, ``law``, ``payload``, ...).
    params : callable
        ``controller -> dict``: the entry's ``params`` (default: the controller's ``describe()``).
    extra : callable or None
        ``(controller, result) -> dict``: the reproduction's own fields of the entry.
    simulation : dict
        Further keywords of :func:`~robosmc.simulation.simulate` (``q0``, ``qd0``, ``on_divergence``).
    model : RobotModel or None
        The robot whose kinematics is saved with the result (``None``: no 3D view).
    save : bool
        Whether :func:`run_specs` saves the result (the report draws the saved runs).
    """

    name: str
    plant: Callable
    controller: Callable[[], Controller]
    trajectory: Trajectory
    duration: float
    entry: dict
    params: Callable[[Controller], dict] = _describe
    extra: Callable[[Controller, SimulationResult], dict] | None = None
    simulation: dict = field(default_factory=dict)
    model: RobotModel | None = None
    save: bool = True


@dataclass(frozen=True)
class Run:
    """A finished :class:`RunSpec`: its result, its ``summary.json`` entry and the controller that ran."""

    spec: RunSpec
    result: SimulationResult
    entry: dict
    controller: Controller

    @property
    def name(self) -> str:
        return self.spec.name


def run_specs(specs, out: Path | None = None) -> list[Run]:
    """Simulate each of ``specs`` in order, make its entry and, with ``out``, save its result (``out/results``,
    labelled by its name; unless its ``save`` is false) as soon as it finished.

    Parameters
    ----------
    specs : iterable of RunSpec
        The runs.
    out : Path or None
        The output directory; ``None`` saves nothing.
    """
    runs = []

    def finished(spec: RunSpec, run: Run) -> None:
        if out is not None and spec.save:
            save_results(out, {spec.name: run.result}, spec.model)
        runs.append(run)

    dispatch(_simulate, specs, done=finished)  # in this process, in order: a specification holds closures
    return runs


def _simulate(spec: RunSpec) -> Run:
    """One specification simulated, with its entry."""
    ctrl = spec.controller()
    result = simulate(spec.plant(), ctrl, spec.trajectory, duration=spec.duration, **spec.simulation)
    extra = spec.extra(ctrl, result) if spec.extra is not None else None
    entry = run_entry(spec.name, result, params=spec.params(ctrl), extra=extra, **spec.entry)
    return Run(spec, result, entry, ctrl)


def by_name(runs: list[Run]) -> dict[str, Run]:
    """The runs by label (labels are unique within a reproduction: a repeated one is refused)."""
    out = {}
    for run in runs:
        if run.name in out:
            raise ValueError(f"two runs are labelled {run.name!r}")
        out[run.name] = run
    return out
