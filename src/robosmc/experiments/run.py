"""``robosmc run`` and ``robosmc design``: a scenario file simulated, or only designed.

:func:`run_scenario` simulates every controller of a scenario on the same
plant, saves each result (``DIR/results/<name>.npz|json``), writes
``summary.json`` (docs/outputs.md), the figures and ``report.md``.
:func:`design_scenario` prints, without simulating, the bandwidth limits
that the plant's structural modes and the sampling impose, and for each
suction controller its balance-condition numbers and predicted precision,
for each LKC controller its error-filter constants.
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..cartesian import CartesianTrajectory
from ..controllers import AdaptiveSliding, EstimatingSuction, LKCController, SuctionController, SuperTwisting
from ..design import bandwidth_for_precision, bandwidth_limit, filter_bound, predict_precision
from ..plots import plot_torques, plot_tracking_errors
from ..design.tool_tip import ToolFrame, tool_bounds
from ..simulation import Integration, MujocoPlant, Plant, simulate, undeclared
from ..simulation.tool_tube import MujocoTool, tool_tube
from .common import load_results, run_entry, save_results, write_summary
from .report import write_report
from ..errors import RobosmcError
from .budget import Budget
from .build import build
from .schema import ScenarioError


def writable_folder(out: str | Path) -> Path:
    """``out`` as a folder that exists and can be written, checked before any work (a :class:`RobosmcError`
    naming it otherwise)."""
    out = Path(out)
    try:
        if out.exists() and not out.is_dir():
            raise RobosmcError(f"output folder {str(out)!r} is an existing file")
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".robosmc-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except (OSError, ValueError) as exc:
        raise RobosmcError(f"output folder {str(out)[:200]!r} cannot be written: "
                           f"{getattr(exc, 'strerror', None) or exc}") from exc
    return out


def _check_timestep(b) -> None:
    """A MuJoCo step that does not divide a controller's period, named by its scenario key (before any run)."""
    if not hasattr(b.plant, "steps_per_tick"):
        return
    for label, ctrl in b.controllers.items():
        try:
            b.plant.steps_per_tick(ctrl.periods[0])
        except RobosmcError as exc:
            raise ScenarioError(f"plant.mujoco_timestep: {exc} (controller {label!r}); set "
                                f"plant.mujoco_timestep to a divisor of {ctrl.periods[0]:g} s") from exc


def _off_plan(b, tube) -> dict:
    """``tool_path_deviation_max`` (m): a Cartesian motion's desired tool path against the straight lines it was
    asked for, at every tick (the tube surrounds the desired path: within ``P`` of the plan is the tube plus this);
    nothing for other motions or another frame."""
    traj = b.trajectory
    if not isinstance(traj, CartesianTrajectory) or traj.frame != b.tool.frame or not traj.line:
        return {}
    return {"tool_path_deviation_max": float(np.max(traj.off_plan(tube.t, tube.desired)))}


def plant_tool(plant, tool: ToolFrame):
    """The tool frame as ``plant`` places it (its own model, or MuJoCo's bodies; a payload picked up changes no
    geometry: the plant before it), or ``None`` where the plant's geometry cannot be read."""
    plant = getattr(plant, "before", plant)  # a PayloadChange
    if isinstance(plant, Plant):
        return ToolFrame(plant.model, tool.frame)
    return MujocoTool(plant, tool) if isinstance(plant, MujocoPlant) else None


def certificate_fields(plant, ctrl, predicted_bound, meta: dict | None = None) -> dict:
    """What a run entry says of its certificate: the plant's undeclared effects and the vacuous joints.

    ``undeclared``: every effect of the plant the controller was not told of
    (:func:`robosmc.simulation.undeclared`, with the run's integration read
    from its result's ``meta`` where given); a run with any is excluded from
    "within certificate" claims. ``vacuous``: per joint, whether the stated
    certificate exceeds the controller's ``vacuous_tolerance`` (rad), or
    ``None`` when the controller states none.
    """
    tol = getattr(ctrl, "vacuous_tolerance", None)
    vacuous = None if predicted_bound is None or tol is None else [bool(b > tol) for b in predicted_bound]
    how = None if meta is None else Integration.from_options(meta)
    return {"undeclared": [u.to_dict() for u in undeclared(plant, ctrl, integration=how)], "vacuous": vacuous,
            "vacuous_tolerance": tol}


def simulate_scenario(sc: dict, budget: Budget | None = None, *, built=None,
                      designs=None, only=None) -> tuple[dict, dict, dict]:
    """Every controller's result and run entry, and the refused ones' reasons, without writing anything.

    Returns ``(results, entries, refused)``: by controller label, the
    :class:`~robosmc.simulation.SimulationResult`, the ``summary.json`` run
    entry, and for each suction controller whose declaration was refused its
    :class:`~robosmc.design.certifiable.Refusal` as plain JSON (the others
    still run). ``built``: ``sc`` already built (:func:`~robosmc.experiments.build.build`); ``only``: the
    labels of the controllers to run (the others are not built).
    """
    # designs: a DesignCache shared across scenarios
    b = build(sc, budget, designs, only=only) if built is None else built
    _check_timestep(b)
    results, entries = {}, {}
    for label, ctrl in b.controllers.items():
        res = simulate(b.plant, ctrl, b.trajectory, duration=sc["duration"], seed=sc["seed"],
                       substeps=sc["simulation"]["substeps"], integrator=sc["simulation"]["integrator"],
                       ivp_method=sc["simulation"]["ivp_method"], ivp_rtol=sc["simulation"]["ivp_rtol"],
                       ivp_atol=sc["simulation"]["ivp_atol"], on_divergence="return")
        uncertified = getattr(ctrl, "uncertified", None)
        if uncertified:  # a refused design run for comparison: its certificate (of a smaller set) is not shown
            res.signals.pop("precision_bound", None)
        law = getattr(ctrl, "balance", None)
        results[label] = res
        entries[label] = run_entry(
            f"{sc['name']} | {label}", res, robot=b.model.name, controller=ctrl.name, law=law,
            params={"scenario": sc, "controller": ctrl.describe(), "perturbation": b.perturbation.to_dict()},
            settle_time=sc["settle_time"], payload=b.perturbation.payload,
            T_beta=ctrl.periods[1] if len(ctrl.periods) > 1 else None)
        entries[label].update(certificate_fields(b.plant, ctrl, entries[label]["predicted_bound"], res.meta))
        if b.tool is not None:  # the tool's tube (where the run is certified) and its measured error
            own = plant_tool(b.plant, b.tool)
            tube = tool_tube(res, b.tool, plant_tool=own, settle_time=sc["settle_time"])
            entries[label].update(tube.to_dict(), **_off_plan(b, tube))
            results[label] = replace(res, signals={**res.signals, **tube.signals()})  # what the report draws
        if uncertified:
            entries[label]["uncertified"] = uncertified
    return results, entries, {label: r.to_dict() for label, r in b.refused.items()}


def run_scenario(sc: dict, out: str | Path, budget: Budget | None = None, *, report: bool = True) -> Path:
    """Simulate, save the results, write ``summary.json``, figures and ``report.md``; return the summary path.

    ``out`` is checked writable and ``sc``'s work against ``budget`` before anything runs."""
    out = writable_folder(out)
    b = build(sc, budget)
    results, entries, refused = simulate_scenario(sc, budget, built=b)
    if sc["outputs"]["results"]:
        save_results(out, results, b.model)
    if sc["outputs"]["figures"]:
        plot_run_figures(results, out, sc["name"])
    fields = dict(refused=refused, scenario=sc, run_name_parts=["scenario", "controller"])
    return write_summary(out, sc["name"], list(entries.values()), {}, fields=fields, report=report)


def plot_run_figures(results: dict, out: Path, title: str) -> None:
    """The standard figures of a run: errors (with certificate bands where stated) and torques."""
    plot_tracking_errors(results, out / "errors.png", title=f"{title}: tracking error (dashed: certificate)")
    plot_torques(results, out / "torques.png", title=f"{title}: commanded torque")


def regenerate_report(out: str | Path) -> Path:
    """``robosmc report DIR``: figures from the saved results (if any) and ``report.md``, no simulation."""
    out = Path(out)
    results = {run.label: run.result for run in load_results(out)}
    summary = out / "summary.json"
    if results and summary.is_file() and "scenario" in json.loads(summary.read_text()):  # a run's own figures
        plot_run_figures(results, out, out.name)
    return write_report(out)


def _suction_lines(ctrl, b, sc: dict, T: float, lim, modes: list, precision) -> list[str]:
    """The design lines of one suction controller: λ against its limit, the gains, the certificate, vacuity, the
    hold and delay it covers and, given ``precision``, the precision-first design."""
    lines = []
    lam = float(np.max(ctrl.bandwidth))
    if lam > lim.value:
        lines.append(f"  WARNING: lambda = {lam:g} rad/s is above the limit {lim.value:.4g} rad/s")
    pred = predict_precision(ctrl.uncertainty, b.trajectory, bandwidth=ctrl.bandwidth, period=T,
                             duration=sc["duration"], surface=ctrl.surface, balance=ctrl.balance,
                             bounds=ctrl.bounds, eta=ctrl.eta, gain_scale=ctrl.rho, structure=ctrl.structure,
                             delay=ctrl.sampling_delay)
    lines.append(f"  covers the hold {T:g} s and a delay of {ctrl.sampling_delay:g} s (theta = "
                 f"{ctrl.covered_delay:g} s; a plant delay beyond it is undeclared)")
    if ctrl.torque_limits is not None:  # the nominal feedforward alone against the actuators' limits
        peak = np.abs(ctrl.table.tau_d).max(axis=0)
        over = [j + 1 for j in range(ctrl.n) if peak[j] > ctrl.torque_limits[j]]
        lines.append(f"  torque limits {np.round(ctrl.torque_limits, 4).tolist()} N m; the nominal "
                     f"feedforward peaks "
                     f"at {np.round(peak, 4).tolist()} N "
                     f"m" + (f": joint(s) {over} exceed them on the desired motion "
                                                                  f"(the certificate is void "
                                                                  f"there)" if over else ""))
    lines.append(f"  gain system: Perron root on the trajectory {ctrl.perron_root_max:.3g} "
                 f"({'admissible' if ctrl.rho == 1 else f'scaled by rho = {ctrl.rho:.3g} (Remark 2)'})")
    lines += ["  " + line for line in pred.summary().splitlines()]
    vac = [i + 1 for i, x in enumerate(pred.max_error_bound) if x > ctrl.vacuous_tolerance]
    if vac:
        lines.append(f"  VACUOUS certificate on joint(s) {vac}: above {ctrl.vacuous_tolerance:g} rad")
    if b.tool is not None:  # the tool's tube before the run, from the same certificate (theory §6)
        late = pred.t >= sc["settle_time"] - 1e-12
        radius, angle = tool_bounds(b.tool, b.trajectory.evaluate(pred.t[late])[0], pred.error_bound[late])
        lines.append(f"  the tool's tube ({b.tool.frame!r}): at most {1e3 * np.nanmax(radius):.4g} mm and "
                     f"{np.nanmax(angle):.4g} rad after the transient, if the run stays certified")
    if precision is not None:
        d = bandwidth_for_precision(ctrl.uncertainty, b.trajectory, precision, period=T,
                                    structural_frequency=min(modes) if modes else None,
                                    delay=max(sc["plant"]["delay_samples"] * T, ctrl.sampling_delay),
                                    surface=ctrl.surface,
                                    balance=ctrl.balance, bounds=ctrl.bounds, eta=ctrl.eta,
                                    structure=ctrl.structure, scaling=ctrl.scaling,
                                    duration=max(sc["duration"], b.trajectory.duration))
        lines += ["  " + line for line in d.summary().splitlines()]
    return lines


def _controller_lines(ctrl, b, sc: dict, T: float, lim, modes: list, precision) -> list[str]:
    """What a controller of a scenario's kind guarantees, or why it guarantees nothing (its design lines)."""
    if isinstance(ctrl, SuctionController):
        return _suction_lines(ctrl, b, sc, T, lim, modes, precision)
    if isinstance(ctrl, LKCController):
        fb = filter_bound(ctrl.Kv, ctrl.Kp)
        return [f"  error filter: g = {fb.g:.4g}, kappa = {fb.kappa:.4g}, mu = {fb.mu:.4g}, epsilon (15) = "
                f"1e{fb.log10_epsilon:.1f}; L1: ||[e; de]|| <= {fb.l1_state:.4g} gamma, |e_i| <= "
                f"{fb.l1_error.max():.4g} gamma (gamma = {ctrl.gamma:g})"]
    if isinstance(ctrl, AdaptiveSliding):
        zone = ("s^T K_D s <= |s|^T d_max(q, qd)" if ctrl.dead_zone is None
                else f"||s|| <= {ctrl.dead_zone:.4g} rad/s")
        return [f"  adaptive (Slotine-Li): K_D = sqrt(lambda) R(q) sqrt(lambda) (smallest eigenvalue on the "
                f"motion {ctrl.damping_min:.4g} N m s/rad), dead zone {zone} (max ||d_max|| "
                f"{ctrl.torque_bound_max:.4g} N m on the motion), adaptation rate {ctrl.adaptation_rate:g} 1/s; "
                f"no precision is certified"]
    if isinstance(ctrl, EstimatingSuction):
        first = ("certifies" if ctrl.first_refusal is None else f"is refused ({ctrl.first_refusal}): a "
                 "provisional design runs, its ticks void, until the estimated set certifies")
        return [f"  suction on the set estimated on line: the declared set {first}; redesign when a "
                f"direction's half-width falls to {ctrl.shrink:g}x, at most every {ctrl.redesign_period:g} s; "
                f"acceleration_max {np.round(ctrl.estimator.acceleration_max, 4).tolist()} rad/s^2; events "
                f"{list(ctrl.events)}"]
    if isinstance(ctrl, SuperTwisting):
        return [f"  super-twisting: L = {np.round(ctrl.L, 4).tolist()} rad/s^3 (estimated, not bounded), "
                f"k1 = {np.round(ctrl.k1, 4).tolist()}, k2 = {np.round(ctrl.k2, 4).tolist()}; no precision is "
                f"certified"]
    return []


def design_scenario(sc: dict, *, precision=None, budget: Budget | None = None) -> str:
    """The design numbers of a scenario, as printable text (nothing is simulated).

    Parameters
    ----------
    sc : dict
        A validated scenario.
    precision : float, sequence of float or None
        A required ``|e_i|`` (rad): for each suction controller, the per-joint
        λ that achieves it within the plant's bandwidth limits, or which
        limit makes it impossible and the precision achievable
        (:func:`robosmc.design.bandwidth_for_precision`).
    """
    b = build(sc, budget)
    lines = [f"scenario {sc['name']!r}: robot {b.model.name} ({b.model.n} joints), duration {sc['duration']:g} s"]
    _check_timestep(b)
    modes = [m["frequency"] for m in sc["plant"]["modes"]]
    for label, ctrl in b.controllers.items():
        T = ctrl.periods[0]
        lim = bandwidth_limit(structural_frequency=min(modes) if modes else None, sampling_rate=1 / T,
                              delay=sc["plant"]["delay_samples"] * T)
        lines.append(f"[{label}] {ctrl.name}, period {T:g} s")
        lines.append(f"  bandwidth limit: {lim.explanation}")
        lines += _controller_lines(ctrl, b, sc, T, lim, modes, precision)
        if getattr(ctrl, "bandwidth", None) is not None and not isinstance(ctrl, SuctionController):
            lam = float(np.max(ctrl.bandwidth))
            if lam > lim.value:
                lines.append(f"  WARNING: lambda = {lam:g} rad/s is above the limit {lim.value:.4g} rad/s")
        found = undeclared(b.plant, ctrl, integration=Integration.from_options(sc["simulation"]))
        lines.append(f"  undeclared (the plant has, the controller was not told): {len(found) or 'none'}")
        lines += [f"    {u}" for u in found]
    for label, r in b.refused.items():
        lines.append(f"[{label}] suction")
        lines += ["  " + line for line in r.summary().splitlines()]
    return "\n".join(lines)
