"""``robosmc design FILE --precision P``: the choices a user can make, searched for a certified precision.

A suction controller's certificate (docs/theory.md §3) depends on what the
user chose as well as on what they know: the control rate (the hold and
delay it covers, Remark 1's bandwidth limit), the bandwidth per joint, the
structure of the design (full, arm and wrist decoupled, per joint), the
sliding surface (S85's integral one or the plain ``s = ė + λe``), whether
the robot file's friction is compensated or only bounded, and how fast the
motion is (a motion slowed by ``f`` asks ``f²`` times less acceleration, so
the gains and layers shrink). :func:`search_designs` tries
every combination the user allows, finds for each the per-joint λ that
meets ``P`` (:func:`~robosmc.design.bandwidth_for_precision`, with the
controller's own Remark 2 scaling), and ranks them: those that meet ``P``
first, by speed (the motion's time factor), cost (the rate, then the
structure) and precision; then the others, nearest first. Nothing is
simulated: each option is a design computed by the controller's own
functions, written out as a scenario file that runs (``robosmc run``).

When no allowed choice meets ``P`` with the declaration as given, the
answer is IMPOSSIBLE, with the nearest option's numbers, the first faster
rate (2 to 16 times the highest allowed, to 16 kHz) at which it would meet it, and the
largest declaration (a common factor on every half-width, by bisection)
with which it would, and then each declared part's alone (the payload's
mass in kg, ...): what the user would have to allow, or know better.
Each is designed, not extrapolated, so following the advice certifies.
On-line estimation of the set (docs/theory.md §5.3) is offered too, with
the controller's ``[controllers.estimation]`` table, or without one where
the declaration bounds no friction or disturbance (the estimator's
acceleration premise then encloses nothing: :func:`estimation_table`). Its
certificate comes from the data, so it is simulated: once at the nearest
option's λ, then at the per-joint λ that meets the precision for the set
that run ended with, on the scenario's plant and the declared set's
lightest and heaviest corners, each integrated finely enough to be the arm
(:func:`~robosmc.simulation.resolving_integration`); the worst of them is
reported (the time to the first certificate, the time from which it stays
within the precision, the final certificate), and a plant with an effect
the controller was not told of makes it meet nothing.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..design import bandwidth_for_precision
from ..design.certifiable import printed_factor, with_units
from ..design.surface import SURFACES
from ..errors import InvalidParameter
from ..estimation import shrunk_to
from ..simulation import resolving_integration
from ..simulation.certified import certified_ticks
from ..uncertainty import UncertaintyTooLarge
from .build import build, build_robot, build_trajectory, build_uncertainty, scaled_box
from .executor import dispatch
from .run import simulate_scenario
from .scenario import _strip_none, load_scenario, save_scenario, validate
from .schema import ScenarioError

#: the structures tried: the design's inertia model (S85 §3.1), full or block-diagonal
STRUCTURES = ("full", "arm-wrist", "per-joint")
#: how the robot file's friction enters the design: compensated (the default) or only bounded
FRICTIONS = ("compensated", "bounded")
#: the factors on the highest allowed rate tried when no option meets the precision (the advice names the first),
#: up to :data:`FASTEST` (a rate a servo drive's current loop still follows; the design's table grows with it)
RATE_STEPS = (2, 4, 8, 16)
FASTEST = 16000.0
#: the smallest factor on the declaration tried when no option meets the precision as declared
SMALLEST = 1e-3
#: the payload's pieces tried on the nearest option when none meets and only a whole payload was allowed
PIECES_ADVISED = 8
#: the numeric keys of an ``[controllers.uncertainty]`` table that are half-widths, by declared part (as
#: :meth:`~robosmc.uncertainty.ModelUncertainty.scaled` groups them; units: ``certifiable.UNITS``)
PARTS = {"links": ("inertia", "mass", "com"), "payload": ("payload",),
         "friction": ("viscous", "coulomb", "friction_margin"), "disturbance": ("disturbance",),
         "armature": ("armature", "armature_range")}
HALF_WIDTHS = tuple(k for keys in PARTS.values() for k in keys)
#: the parts whose half-widths are directions of a declared-from-data box (the others stay bounds), and their keys
BOX_PARTS = ("links", "payload", "armature")
BOX_KEYS = tuple(k for p in BOX_PARTS for k in PARTS[p])
#: the ``acceleration_max`` (rad/s²) the search gives on-line estimation where the declaration bounds no
#: friction and no disturbance (:func:`estimation_table`): there it only decides which intervals are used, and at
#: 1e4 rad/s² (10 rad/s of velocity change in a 1-ms period) none of a motion the arm can follow is skipped
AMPLE_ACCELERATION = 1e4
#: on-line estimation's rounds (:func:`_estimating`), each asking for this factor more precision of the next λ
ESTIMATION_ROUNDS, TIGHTER = 3, 0.9


@dataclass(frozen=True)
class Choice:
    """What a user can choose for one design.

    Attributes
    ----------
    rate : float
        Control rate (Hz).
    slower : float
        The motion's time factor (1: as given; 2: twice as long).
    structure : str
        One of :data:`STRUCTURES`.
    friction : str
        One of :data:`FRICTIONS`: the robot file's friction compensated (its smoothing chosen for the
        sampling, docs/theory.md §3.3) or only bounded (``(1 + m)`` times the file's, no compensation).
    declaration : float
        The factor on the declared half-widths (1: as declared): every one, or ``part``'s.
    part : str or None
        The declared part (:data:`PARTS`) ``declaration`` scales alone, the rest as declared; ``None``: all.
    pieces : int
        The declared payload's range bounded in this many pieces (``uncertainty.pieces``, docs/theory.md §3.2:
        smaller bounds where the payload is heavy beside the links it rides on, each tick's exact law K times
        the Neumann bounds); 1: whole.
    surface : str or None
        The sliding surface (:data:`~robosmc.design.surface.SURFACES`: ``"integral"``, S85 (37), or ``"plain"``,
        ``s = ė + λe``); ``None``: the controller's own.
    """

    rate: float
    slower: float = 1.0
    structure: str = "full"
    friction: str = "compensated"
    declaration: float = 1.0
    part: str | None = None
    pieces: int = 1
    surface: str | None = None

    def label(self) -> str:
        """A short name: rate, motion factor, structure (surface, friction, pieces and declaration where not the
        default)."""
        f = "" if self.friction == "compensated" else ", friction bounded"
        d = ("" if self.declaration == 1.0 else
             f", {self.part or 'declaration'} x{printed_factor(self.declaration)}")
        k = "" if self.pieces == 1 else f", payload in {self.pieces} pieces"
        v = "" if self.surface is None else f", {self.surface} surface"
        return f"{self.rate:g} Hz, motion x{self.slower:g}, {self.structure}{v}{f}{k}{d}"

    def cost(self) -> tuple:
        """Speed first (the motion's factor), then the rate, the structure, the surface (the controller's own
        first), the friction's treatment and the payload's pieces (each a tick's bounds again)."""
        return (self.slower, self.rate, STRUCTURES.index(self.structure), self.surface is not None,
                FRICTIONS.index(self.friction), self.pieces)


@dataclass(frozen=True)
class DesignOption:
    """One :class:`Choice`, designed for the precision asked.

    Attributes
    ----------
    choice : Choice
        What was chosen.
    required : (n,) list of float
        The precision asked (rad).
    bandwidth : (n,) list of float
        λ per joint (rad/s); empty when refused.
    certificate : (n,) list of float
        The certificate's maximum over the motion at that λ (rad); empty when refused.
    refused : str or None
        Why no controller is designed for this option (the refusal's own message).
    scenario : dict
        The scenario that runs this option.
    run : dict or None
        For on-line estimation, whose certificate a design cannot state: what its simulations measured, the
        worst over the plants of :func:`estimation_plants` (``first_certified_at`` s; ``within_from``: the time
        from which every tick is certified within the precision, s, ``None`` if never; ``certified_share``,
        ``violations_while_valid``, ``diverged``, ``largest_after_settling``: the largest certificate after
        settling, rad; ``undeclared``: each plant's effects the controller was not told of, which void the
        option) and each plant's own (``plants``); ``certificate`` is then the largest final one, at the runs'
        last tick (empty unless every run's last tick is certified).
    """

    choice: Choice
    required: list
    bandwidth: list = field(default_factory=list)
    certificate: list = field(default_factory=list)
    refused: str | None = None
    scenario: dict = field(default_factory=dict, repr=False, compare=False)
    run: dict | None = None

    @property
    def rate(self) -> float:
        return self.choice.rate

    @property
    def declaration(self) -> float:
        return self.choice.declaration

    @property
    def meets(self) -> bool:
        """Whether every joint's certificate is within the precision asked (for an estimating run: its final one,
        with no violation at a certified tick and no divergence)."""
        held = self.run is None or (not self.run["diverged"] and self.run["violations_while_valid"] == 0
                                    and self.run["first_certified_at"] is not None
                                    and self.run.get("within_from", 0.0) is not None
                                    and not self.run.get("undeclared"))
        return held and self.refused is None and bool(self.certificate) and all(
            c <= r for c, r in zip(self.certificate, self.required))

    @property
    def ratio(self) -> float:
        """``max_j certificate_j / required_j`` (inf when refused or never certified): at most 1 when it meets."""
        if self.refused is not None or not self.certificate:
            return math.inf
        return max(c / r for c, r in zip(self.certificate, self.required))

    def rank_key(self) -> tuple:
        """Meeting first, by speed, cost (:meth:`Choice.cost`; a smaller declaration last) and precision; then the
        others by how near they come."""
        if self.meets:
            return (0, -self.declaration, *self.choice.cost(), self.ratio)
        return (1, self.ratio, *self.choice.cost())

    def line(self) -> str:
        """One line of numbers for the command line."""
        if self.refused is not None:
            return f"{self.choice.label()}: refused: {self.refused}"
        if self.run is not None and self.run.get("undeclared"):
            return (f"{self.choice.label()}, on-line estimation: a plant has what the controller was not told of "
                    f"({'; '.join(self.run['undeclared'])}), so its run tests nothing of the declaration")
        if self.run is not None and not self.certificate:
            return f"{self.choice.label()}, on-line estimation: {_uncertified(self.run)}"
        worst = int(np.argmax(np.divide(self.certificate, self.required)))
        head = self.choice.label()
        if self.run is not None:
            plants = len(self.run.get("plants", {})) or 1
            within = self.run.get("within_from")
            head += (f", on-line estimation (simulated on {plants} plant{'s' if plants > 1 else ''}, the worst: "
                     f"first certified at {self.run['first_certified_at']:.3g} s, "
                     + (f"within the precision from {within:.3g} s to the end, " if within is not None else
                        "never within the precision to the end, " if "within_from" in self.run else "")
                     + f"{100 * self.run['certified_share']:.1f}% of the ticks after settling certified, at most "
                     f"{max(self.run['largest_after_settling'] or [math.nan]):.3g} rad after settling; at the end")
        return (f"{head}: {'meets' if self.meets else 'misses'} it, certificate max "
                f"{max(self.certificate):.3g} rad (joint {worst + 1}: {self.certificate[worst]:.3g} of "
                f"{self.required[worst]:.3g}), lambda {np.round(self.bandwidth, 2).tolist()} rad/s")

    def to_dict(self) -> dict:
        """Plain JSON (``search.json``)."""
        return {**vars(self.choice), "required": self.required, "bandwidth": self.bandwidth,
                "certificate": self.certificate, "refused": self.refused, "meets": self.meets,
                "ratio": None if math.isinf(self.ratio) else self.ratio, "run": self.run}


@dataclass(frozen=True)
class SearchResult:
    """The options of a precision search, ranked (:meth:`DesignOption.rank_key`).

    Attributes
    ----------
    required : (n,) list of float
        The precision asked (rad).
    options : list of DesignOption
        Every combination tried, ranked.
    declaration : DesignOption or None
        When none meets: the nearest option with the largest declaration with which it meets, or, when not
        even :data:`SMALLEST` times the declaration does, that one (which does not meet); ``None`` when some
        option meets.
    controller : str
        Which controller of the scenario was searched.
    faster : DesignOption or None
        When none meets: the nearest option at the first rate beyond those allowed (2, 4, 8, 16 times the
        highest, up to :data:`FASTEST`) with which it meets, as declared, or ``None`` (also when some option
        meets).
    estimated : DesignOption or None
        When none meets and on-line estimation can run (:func:`estimation_table`): the nearest choice with
        on-line estimation, simulated (its :attr:`DesignOption.run`).
    estimation_hint : bool
        Whether to say how on-line estimation could be offered (none meets, a payload or link bounds declared,
        but a friction or disturbance bound too and no ``acceleration_max`` given).
    parts : dict
        When a smaller declaration meets: per declared part (:data:`PARTS`), the nearest choice with that part
        alone scaled as far as it may while meeting the precision (the rest as declared), or ``None`` where
        that part alone cannot.
    index : int
        The searched controller's position in the scenario's ``controllers``.
    split : DesignOption or None
        When none meets, a payload is declared and only a whole one was allowed: the nearest choice with the
        payload in :data:`PIECES_ADVISED` pieces (met or not), where the pieces tighten its bounds; else ``None``.
    unsplit : str
        Why that choice was not designed (the pieces' bounds no tighter), or ``""``.
    """

    required: list
    options: list
    declaration: DesignOption | None
    controller: str
    faster: DesignOption | None = None
    estimated: DesignOption | None = None
    estimation_hint: bool = False
    parts: dict = field(default_factory=dict)
    index: int = 0
    split: DesignOption | None = None
    unsplit: str = ""

    @property
    def certified(self) -> list:
        """The options that meet the precision asked, best first."""
        return [o for o in self.options if o.meets]

    @property
    def impossible(self) -> bool:
        """No allowed choice meets the precision with the declaration as given."""
        return not self.certified

    def summary(self, limit: int = 10) -> str:
        """Lines for the command line: the verdict, then the ranked options."""
        ask = (f"|e| <= {self.required[0]:.3g} rad on every joint" if len(set(self.required)) == 1
               else f"|e_j| <= {np.round(self.required, 6).tolist()} rad")
        good = self.certified
        tried = f"{len(self.options)} option{'s' if len(self.options) != 1 else ''} tried"
        lines = [f"precision search for {ask} ({self.controller}): {tried}, {len(good)} certify it"]
        if good:
            lines.append(f"BEST: {good[0].line()}")
        else:
            near = self.options[0]
            lines.append(f"IMPOSSIBLE with the declared set: no allowed choice certifies it; nearest: "
                         f"{near.line()}")
            f = self.faster
            if f is not None:
                lines.append(f"  it would at {f.rate:g} Hz, as declared (--rates {f.rate:g}; written as an "
                             f"option): {f.line()}")
            elif near.refused is None:
                lines.append(f"  not at up to {RATE_STEPS[-1]}x the highest rate allowed (at most {FASTEST:g} Hz) "
                             f"either, as declared")
            k = self.split
            if self.unsplit:
                lines.append(f"  {self.unsplit}")
            if k is not None:
                lines.append(f"  {'it would' if k.meets else 'it would not'} with the payload in "
                             f"{k.choice.pieces} pieces (--pieces 1,{k.choice.pieces}; uncertainty.pieces"
                             f"{'; written as an option' if k.meets else ''}): {k.line()}")
            e = self.estimated
            if e is not None:
                lines.append(f"  {'it would' if e.meets else 'it would not'} with on-line estimation: {e.line()}")
            elif self.estimation_hint:
                lines.append("  on-line estimation of the payload and links may: the declaration bounds "
                             "friction or a disturbance, which the estimator encloses over a period's "
                             "velocities, so give the controller a [controllers.estimation] table "
                             "(acceleration_max, rad/s^2: a bound on |qdd| within a sampling interval) and the "
                             "search simulates it")
            d = self.declaration
            if d is not None and d.meets:
                lines.append(f"  it would with a declaration {printed_factor(d.declaration)}x the declared one "
                             f"(every half-width; written as an option, whose plant must lie inside it): "
                             f"{d.line()}")
                for part, o in self.parts.items():
                    lines.append(f"    {part} alone (the rest as declared): " + (
                        f"up to {printed_factor(o.declaration)}x, i.e. "
                        f"{_declared_values(o.scenario, self.index, part)}" if o is not None else
                        "no factor meets it"))
            elif d is not None:
                lines.append(f"  not even a declaration {printed_factor(d.declaration)}x the declared one would "
                             f"({d.line()}): "
                             f"what remains is the sampling's own (the held command, and the friction "
                             f"compensation's smoothing it forces)")
        lines += [f"  {i + 1}. {o.line()}" for i, o in enumerate(self.options[:limit])]
        if len(self.options) > limit:
            lines.append(f"  ... {len(self.options) - limit} more in search.json")
        return "\n".join(lines)

    def write(self, out: str | Path, top: int = 3) -> list[Path]:
        """``search.json`` and a scenario file per option that certifies (at most ``top``; when none does, the
        advised ones that do: :attr:`faster`, :attr:`split`, :attr:`estimated`, :attr:`declaration`) in ``out``;
        returns the scenario paths."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        chosen = self.certified[:top] or [o for o in (self.faster, self.split, self.estimated, self.declaration)
                                          if o is not None and o.meets]
        paths = []
        for i, o in enumerate(chosen):
            p = save_scenario(o.scenario, out / f"option-{i + 1}.toml")
            p.write_text(f"# robosmc design --precision, option {i + 1}: {o.line()}\n" + p.read_text())
            paths.append(p)
        doc = {"required": self.required, "controller": self.controller, "impossible": self.impossible,
               "options": [o.to_dict() for o in self.options],
               "declaration": None if self.declaration is None else self.declaration.to_dict(),
               "faster": None if self.faster is None else self.faster.to_dict(),
               "estimated": None if self.estimated is None else self.estimated.to_dict(),
               "split": None if self.split is None else self.split.to_dict(), "unsplit": self.unsplit,
               "parts": {k: None if o is None else {**o.to_dict(),
                                                    "values": _declared_values(o.scenario, self.index, k)}
                         for k, o in self.parts.items()},
               "written": [p.name for p in paths]}
        (out / "search.json").write_text(json.dumps(doc, indent=1))
        return paths


def structure_groups(name: str, n: int):
    """The joint groups (0-based) of a structure: ``None`` for the full design."""
    if name == "full":
        return None
    if name == "per-joint":
        return [[j] for j in range(n)]
    if name == "arm-wrist":
        if n < 4:
            raise InvalidParameter(f"structure 'arm-wrist' needs at least 4 joints, the robot has {n}")
        return [list(range(n - 3)), list(range(n - 3, n))]
    raise InvalidParameter(f"structure must be one of {STRUCTURES}, got {name!r}")


def slowed_trajectory(tr: dict, factor: float) -> dict:
    """A ``[trajectory]`` table whose motion takes ``factor`` times as long (the same path)."""
    tr = dict(tr)
    if factor == 1.0:
        return tr
    if tr["kind"] == "lkc":  # the LKC motion is a cycloidal one (trajectories.lkc_trajectory)
        tr.update(kind="cycloidal", start=[0.4, -0.1, 0.2], end=[-0.1, 0.3, 0.65], duration=2.0)
    if tr["kind"] in ("quintic", "cycloidal"):
        tr["duration"] = tr["duration"] * factor
    elif tr["kind"] == "cartesian" and tr["time_scaling"] == "toppra":  # the same timing, slowed
        tr["time_factor"] = tr["time_factor"] * factor
    elif tr["kind"] == "sinusoid":
        tr["frequency"] = [f / factor for f in tr["frequency"]]
        tr["duration"] = (tr["duration"] or 1.0) * factor
    else:
        tr["durations"] = [d * factor for d in tr["durations"]]
    return tr


def option_scenario(sc: dict, index: int, choice: Choice, bandwidth=None, model=None) -> dict:
    """``sc`` with its ``index``-th controller made as ``choice`` says (``bandwidth`` per joint when known;
    ``model``: the robot, when the caller has it)."""
    sc = copy.deepcopy(sc)
    model = build_robot(sc["robot"], sc["plant"]) if model is None else model
    n_motion = build_trajectory(sc["trajectory"], model).duration
    sc["trajectory"] = slowed_trajectory(sc["trajectory"], choice.slower)
    sc["duration"] = sc["duration"] + (choice.slower - 1.0) * n_motion
    c = sc["controllers"][index]
    T = 1.0 / choice.rate
    c["period"] = T
    c["structure"] = structure_groups(choice.structure, model.n)
    if choice.surface is not None:
        c["surface"] = choice.surface
    c["sampling_delay"] = max(c["sampling_delay"], sc["plant"]["delay_samples"] * T)
    if bandwidth is not None:
        c["bandwidth"] = [float(x) for x in bandwidth]
    u = c["uncertainty"]
    if choice.friction == "bounded" and u["file_friction"]:  # the file's friction bounded, with its margin
        u["file_friction"] = False
        grow = 1.0 + (u["friction_margin"] if u["friction_margin"] is not None else 0.25)
        for key, file in (("viscous", model.viscous_friction), ("coulomb", model.coulomb_friction)):
            u[key] = (np.broadcast_to(u[key] or 0.0, (model.n,)) + grow * file).tolist()
    if choice.pieces != u.get("pieces", 1):
        u["pieces"] = int(choice.pieces)
    if choice.declaration != 1.0:
        keys = HALF_WIDTHS if choice.part is None else PARTS[choice.part]
        if u.get("box") is not None:  # declared from data: its directions shrink about the box's centres
            u["box"] = scaled_box(u, model, choice.declaration, choice.part)
            keys = [k for k in keys if k not in BOX_KEYS]
        for k in keys:
            if u.get(k) is not None:
                u[k] = (np.asarray(u[k], dtype=float) * choice.declaration).tolist()
    c["name"] = f"{c['name'] or 'suction'} ({choice.label()})"
    step = sc["plant"].get("mujoco_timestep")
    if step is not None and abs(T / step - round(T / step)) > 1e-9:
        sc["plant"]["mujoco_timestep"] = T / math.ceil(T / step)  # a MuJoCo step that divides the new period
    return validate(_strip_none(sc))


def evaluate_option(item: tuple) -> DesignOption:
    """Design one option (a pool's work item ``(scenario, index, required, choice)``): the per-joint λ and the
    certificate, or the refusal, and the scenario that runs it."""
    sc, index, need, choice = item
    model = build_robot(sc["robot"], sc["plant"])
    made = option_scenario(sc, index, choice, model=model)
    traj = build_trajectory(made["trajectory"], model)
    c = made["controllers"][index]
    try:
        d = _design(build_uncertainty(c["uncertainty"], model), traj, need, made, c)
    except UncertaintyTooLarge as exc:
        return DesignOption(choice, need.tolist(), refused=str(exc), scenario=made)
    if not np.all(np.isfinite(d.certificate)):
        return DesignOption(choice, need.tolist(), scenario=made,
                            refused="no lambda within the limit covers the hold and delay (loop gain 1 or more)")
    return DesignOption(choice, need.tolist(), bandwidth=d.bandwidth.tolist(), certificate=d.certificate.tolist(),
                        scenario=option_scenario(sc, index, choice, d.bandwidth, model))


def _design(unc, traj, need, sc: dict, c: dict):
    """:func:`~robosmc.design.bandwidth_for_precision` for ``unc`` with the controller table ``c``'s choices
    (period, delay, surface, balance, bounds, η, structure, scaling), ``sc``'s lowest structural mode, over the
    run's whole span (``sc["duration"]``, the motion's end held after it: the certificate the run states)."""
    modes = [m["frequency"] for m in sc["plant"]["modes"]]
    return bandwidth_for_precision(unc, traj, need, period=c["period"],
                                   structural_frequency=min(modes) if modes else None,
                                   delay=c["sampling_delay"], surface=c["surface"], balance=c["balance"],
                                   bounds=c["bounds"], eta=c["eta"], structure=c["structure"],
                                   scaling=c["scaling"], tolerance=1e-2,
                                   duration=max(sc["duration"], traj.duration))


def search_designs(sc: dict, precision, *, rates=None, slower=(1.0,), structures=("full",),
                   frictions=("compensated",), controller=None, workers: int = 1,
                   tolerance: float = 0.02, pieces=None, surfaces=None) -> SearchResult:
    """Every allowed combination of rate, motion factor, structure, sliding surface, friction treatment and
    payload pieces, designed for ``precision`` and ranked.

    Parameters
    ----------
    sc : dict
        A validated scenario with at least one suction controller.
    precision : float or (n,) sequence
        The ``|e_j|`` asked (rad), one for all joints or one per joint.
    rates : sequence of float or None
        The control rates allowed (Hz); ``None``: the controller's own.
    slower : sequence of float
        The motion's time factors allowed (each >= 1; 1: as given).
    structures : sequence of str
        Among :data:`STRUCTURES`.
    frictions : sequence of str
        Among :data:`FRICTIONS` (``"bounded"`` only differs where the declaration models the file's friction).
    controller : str or None
        The suction controller searched, by name (``None``: the first).
    workers : int
        Local processes designing options at once.
    tolerance : float
        Relative accuracy of the declaration factor found when no option meets (in (0, 0.5)).
    pieces : sequence of int or None
        The payload's pieces allowed (:attr:`Choice.pieces`, more than 1 only with a payload; ``None``: the
        controller's own). Where none meets with a whole payload: :attr:`SearchResult.split`.
    surfaces : sequence of str or None
        The sliding surfaces allowed, among ``"integral"`` and ``"plain"`` (``None``: the controller's own); each
        designed, its own Φ and certificate (docs/theory.md §2.3), not assumed.

    Returns
    -------
    SearchResult
    """
    index = _suction_index(sc, controller)
    c = sc["controllers"][index]
    rates = [1.0 / c["period"]] if rates is None else [float(r) for r in rates]
    need, choices = _checked_choices(sc, c, precision, rates, slower, structures, frictions, pieces, surfaces,
                                     tolerance)
    options = []
    dispatch(evaluate_option, [(sc, index, need, ch) for ch in choices],
             done=lambda item, option: options.append(option), workers=workers)
    options.sort(key=DesignOption.rank_key)
    near = options[0]
    declared = None if near.meets else _largest_meeting(sc, index, need, near.choice, tolerance)
    parts = ({} if declared is None or not declared.meets else
             _parts_meeting(sc, index, need, near.choice, tolerance, workers))
    # a refusal of every option is the declared set's on this motion (rho(P), beta_min): no rate changes it
    faster = None if near.meets or near.refused else _faster_meeting(sc, index, need, near.choice, max(rates))
    split, unsplit = _split(sc, index, need, near, choices)
    table = None if near.meets else estimation_table(c, build_robot(sc["robot"], sc["plant"]))
    estimated = None if table is None else _estimating(sc, index, need, near, table)
    learnable = c["uncertainty"]["payload"] > 0 or np.any(np.asarray(c["uncertainty"]["inertia"]) > 0)
    return SearchResult(required=need.tolist(), options=options, declaration=declared,
                        controller=c["name"] or f"suction {index + 1}", faster=faster, estimated=estimated,
                        estimation_hint=not near.meets and table is None and bool(learnable), parts=parts,
                        index=index, split=split, unsplit=unsplit)


def _checked_choices(sc: dict, c: dict, precision, rates, slower, structures, frictions, pieces=None,
                     surfaces=None, tolerance: float = 0.02):
    """``(required, choices)``: the precision per joint and every combination allowed, each argument checked
    (named, with its range) before any design, ``tolerance`` too; ``"bounded"`` friction only where the file's
    is modelled; the controller's own surface as ``None``."""
    if not 0 < tolerance < 0.5:
        raise InvalidParameter(f"tolerance must be in (0, 0.5), got {tolerance!r}")
    model = build_robot(sc["robot"], sc["plant"])
    n = model.n
    need = np.broadcast_to(np.asarray(precision, dtype=float), (n,)).copy() if np.ndim(precision) == 0 or \
        len(precision) in (1, n) else None
    if need is None or np.any(~np.isfinite(need)) or np.any(need <= 0):
        raise InvalidParameter(f"precision must be one value or {n} values (rad), each finite and > 0, got "
                               f"{precision!r}")
    if not rates or any(not (math.isfinite(r) and r > 0) for r in rates):
        raise InvalidParameter(f"rates must be one or more rates > 0 (Hz), got {rates!r}")
    slower = [float(f) for f in slower]
    if not slower or any(not (math.isfinite(f) and f >= 1.0) for f in slower):
        raise InvalidParameter(f"slower must be one or more time factors >= 1, got {slower!r}")
    for s in structures:
        structure_groups(s, n)  # a structure this arm cannot take is refused before any design
    if not frictions or any(f not in FRICTIONS for f in frictions):
        raise InvalidParameter(f"frictions must be one or more of {FRICTIONS}, got {list(frictions)!r}")
    modelled = _models_file_friction(c["uncertainty"], model)
    frictions = [f for f in dict.fromkeys(frictions) if modelled or f == "compensated"] or ["compensated"]
    pieces = _checked_pieces(pieces, c["uncertainty"])
    if surfaces is not None and (not surfaces or any(v not in SURFACES for v in surfaces)):
        raise InvalidParameter(f"surfaces must be one or more of {tuple(SURFACES)}, got {list(surfaces)!r}")
    surfaces = [None] if surfaces is None else list(dict.fromkeys(None if v == c["surface"] else v
                                                                  for v in surfaces))
    return need, [Choice(r, f, s, fr, pieces=k, surface=v) for r in sorted(set(rates)) for f in sorted(set(slower))
                  for s in dict.fromkeys(structures) for v in surfaces for fr in frictions for k in pieces]


def _split(sc: dict, index: int, need, near: DesignOption, choices) -> tuple[DesignOption | None, str]:
    """``(the nearest option in pieces, or None; why it was not designed, or "")``: only where none meets, only
    whole payloads were allowed and a payload is declared (:func:`_pieces_tighten` decides)."""
    payload = sc["controllers"][index]["uncertainty"]["payload"]
    if near.meets or max(ch.pieces for ch in choices) > 1 or not payload > 0:
        return None, ""
    worth, why = _pieces_tighten(sc, index, near)
    split = evaluate_option((sc, index, need, replace(near.choice, pieces=PIECES_ADVISED))) if worth else None
    return split, why


def _pieces_tighten(sc: dict, index: int, near: DesignOption, samples: int = 8) -> tuple[bool, str]:
    """``(worth, why not)``: whether the payload in :data:`PIECES_ADVISED` pieces is worth designing for ``near``
    (the nearest option, which misses, its declaration with a payload): at ``samples`` states of its desired
    motion the pieces' bounds (:func:`~robosmc.design.bounds.closed_loop`, milliseconds) on its worst joint are
    below 0.9 of the whole box's, ``dh`` or the coupling ``Σ_k Q_jk``, or bound a state the whole box cannot; a
    refused option is always worth it. Where friction or a disturbance makes the certificate, the pieces change
    neither, and the design (seconds to tens of seconds on a 7-DOF arm at 4 kHz) is not run: ``why not`` says so
    with the ratios found."""
    if near.refused is not None or not near.certificate:
        return True, ""
    from ..design.bounds import closed_loop

    made = near.scenario
    model = build_robot(made["robot"], made["plant"])
    whole = build_uncertainty(made["controllers"][index]["uncertainty"], model).in_pieces(1)
    split = whole.in_pieces(PIECES_ADVISED)
    traj = build_trajectory(made["trajectory"], model)
    j = int(np.argmax(np.divide(near.certificate, near.required)))
    best = [np.inf, np.inf]  # the smallest ratios of dh_j and of Σ_k≠j Q_jk, pieces over whole
    for t in np.linspace(0.0, traj.duration, samples):
        q, qd, _ = traj.evaluate(float(t))
        try:
            a = closed_loop(whole, q, qd, float(t))
        except UncertaintyTooLarge:
            return True, ""
        b = closed_loop(split, q, qd, float(t))
        for i, (x, y) in enumerate(((b.dh[j], a.dh[j]), (b.Q[j].sum() - b.Q[j, j], a.Q[j].sum() - a.Q[j, j]))):
            if y > 0:
                best[i] = min(best[i], x / y)
        if min(best) < 0.9:
            return True, ""
    return False, (f"the payload in {PIECES_ADVISED} pieces was not designed: at {samples} states of the motion "
                   f"it tightens joint {j + 1}'s bounds by less than 10% (dh x{best[0]:.3g}, coupling "
                   f"x{best[1]:.3g} at best); --pieces 1,{PIECES_ADVISED} designs it")


def _checked_pieces(pieces, table: dict) -> list[int]:
    """The payload's pieces allowed, each a whole number in 1..4096, more than 1 only with a declared payload
    (``None``: the table's own)."""
    pieces = [table.get("pieces", 1)] if pieces is None else list(pieces)
    if not pieces or any(not (float(k).is_integer() and 1 <= k <= 4096) for k in pieces):
        raise InvalidParameter(f"pieces must be one or more whole numbers in 1..4096, got {list(pieces)!r}")
    pieces = sorted({int(k) for k in pieces})
    if pieces[-1] > 1 and not table["payload"] > 0:
        raise InvalidParameter(f"pieces {pieces} split the payload's range: this declaration has none "
                               f"(uncertainty.payload = 0); allow pieces 1 only, or declare a payload")
    return pieces


def estimation_table(c: dict, model) -> dict | None:
    """The ``[controllers.estimation]`` table on-line estimation runs with: the controller's own, else one the
    search may supply, else ``None``.

    The estimator's premise ``acceleration_max`` (docs/theory.md §5.3) enters its strips only through the
    friction and disturbance it encloses over the interval's velocities (``interval_load``). Where the
    declaration bounds no friction (modelled or beyond the model) and no disturbance, that enclosure is zero
    whatever the bound, and the bound only decides which intervals are used (those whose mean acceleration
    exceeds it are skipped): the search then supplies :data:`AMPLE_ACCELERATION`. Elsewhere the bound is the
    user's to give (what the arm can do within one period), and ``None`` is returned.
    """
    if c["estimation"] is not None:
        return c["estimation"]
    u = c["uncertainty"]
    if u.get("box") is not None or not (u["payload"] > 0 or np.any(np.asarray(u["inertia"]) > 0)):
        return None
    t = build_uncertainty(u, model).torque_terms
    if any(np.any(np.asarray(x) > 0) for x in (t.viscous_max, t.coulomb_max, t.disturbance, t.viscous, t.coulomb)):
        return None
    return {"acceleration_max": AMPLE_ACCELERATION}


def estimation_plants(sc: dict, index: int) -> dict:
    """The plants an estimating option is simulated on, by name: the scenario's own and, for a declaration of
    kind ``links``, its lightest and heaviest corners (every link's inertial vector at ``1 - r`` and no payload;
    at ``1 + r`` with the declared payload's maximum)."""
    plant = sc["plant"]
    plants = {"the scenario's plant": plant}
    u = sc["controllers"][index]["uncertainty"]
    if u["kind"] != "links" or u.get("box") is not None:
        return plants
    r = np.asarray(u["inertia"], dtype=float)
    for name, sign, payload in (("lightest corner", -1.0, 0.0), ("heaviest corner", 1.0, u["payload"])):
        f = (1.0 + sign * r).tolist() if r.ndim else 1.0 + sign * float(r)
        plants[f"the declared set's {name}"] = {**plant, "random": None, "perturbation": {"mass": f, "inertia": f},
                                                "payload": payload}
    return plants


def _estimating(sc, index, need, near: DesignOption, table: dict) -> DesignOption:
    """``near``'s choice with on-line estimation (``table``: :func:`estimation_table`), simulated: what a design
    cannot state, a run measures.

    Each round runs every plant of :func:`estimation_plants` and reports the worst of them (the option meets
    only where every plant's run does). The first is at ``near``'s λ (the controller's own where ``near`` was
    refused); each further round, up to :data:`ESTIMATION_ROUNDS`, at the per-joint λ that meets
    ``TIGHTER**round * need`` for each run's final set (:func:`~robosmc.design.bandwidth_for_precision`), the
    largest over the plants. The first option that meets is returned, else the nearest."""
    def made(bandwidth):
        m = option_scenario(sc, index, near.choice, bandwidth)
        m["controllers"][index]["estimation"] = table
        return validate(_strip_none(m))

    best, bandwidth = None, near.bandwidth or None
    for k in range(ESTIMATION_ROUNDS):
        chosen = made(bandwidth)
        plants = estimation_plants(chosen, index)
        chosen, built = _resolved(chosen, index, plants)
        runs = {name: _estimation_run({**chosen, "plant": plant}, index, need, built[name])
                for name, plant in plants.items()}
        refused = [f"{name}: {why}" for name, (_, why) in runs.items() if why]
        if refused:
            option = DesignOption(near.choice, need.tolist(), refused="; ".join(refused), scenario=chosen)
        else:
            run = _worst_run({name: e for name, (e, _) in runs.items()})
            option = DesignOption(near.choice, need.tolist(), bandwidth=chosen["controllers"][index]["bandwidth"],
                                  certificate=run.pop("final"), scenario=chosen, run=run)
        if best is None or option.meets or option.ratio < best.ratio:
            best = option
        if option.meets or refused or option.run["undeclared"]:  # (another λ does not make a plant declared)
            break
        tuned = [_bandwidth_for_estimated(chosen, index, TIGHTER ** (k + 1) * need, e) for e, _ in runs.values()]
        if any(t is None for t in tuned):
            break
        bandwidth = np.max(tuned, axis=0).tolist()
    return best


def _uncertified(run: dict) -> str:
    """Why an estimating option states no final certificate: per plant, its last tick not certified and the last
    interruption's cause."""
    plants = run.get("plants") or {"this scenario's plant": {"final_bound": None, "last_void": None}}
    said = []
    for name, p in plants.items():
        if p.get("final_bound") is not None:
            continue
        v = p.get("last_void")
        joint = f" on joint {v['joint']}" if v and v.get("joint") is not None else ""
        said.append(f"{name}, " + (f"{v['cause']}{joint} from {v['t']:.4g} s" if v else "never certified"))
    return "not certified at the run's end on " + "; ".join(said)


def _resolved(sc: dict, index: int, plants: dict) -> tuple[dict, dict]:
    """``(sc, built)``: ``sc`` with at least the RK4 substeps that resolve every one of ``plants`` for its
    ``index``-th controller (:func:`~robosmc.simulation.resolving_integration`), and each plant's scenario built
    (by name) with that controller alone.

    A plant integrated too coarsely is not the arm, and the estimator's strips would be judged against the
    integrator. Where only the stiff solver resolves a plant (a light wrist's friction), every plant is
    integrated by it. Where not even it does (or the plant is MuJoCo's, or the scenario's integrator not RK4) the
    scenario's integration stays, and that run's ``undeclared`` says so."""
    built, steps, stiff = {}, sc["simulation"]["substeps"], None
    for name, plant in plants.items():
        alone = validate(_strip_none({**sc, "plant": plant, "controllers": [sc["controllers"][index]]}))
        b = built[name] = build(alone)
        if plant["engine"] != "pinocchio" or sc["simulation"]["integrator"] != "rk4" or not b.controllers:
            continue
        try:
            found = resolving_integration(b.plant, next(iter(b.controllers.values())))
        except InvalidParameter:  # not even the stiff solver: left to undeclared
            continue
        if found["integrator"] == "rk4":
            steps = max(steps, found["substeps"])
        else:
            stiff = found
    simulation = {**sc["simulation"], "substeps": steps} if stiff is None else {**sc["simulation"], **stiff}
    return validate({**sc, "simulation": simulation}), built


def _estimation_run(sc: dict, index: int, need, built=None) -> tuple[dict | None, str | None]:
    """Simulate the ``index``-th controller of ``sc`` alone (``built``: that scenario built): ``(entry, None)``,
    with ``within_from`` (the first time from which every tick is certified within ``need``, or ``None``), or
    ``(None, why)`` when refused."""
    alone = validate(_strip_none({**sc, "controllers": [sc["controllers"][index]]}))
    results, entries, refused = simulate_scenario(alone, built=built)
    if refused or not entries:
        return None, str(next(iter(refused.values()))["message"]) if refused else "no run"
    (label, e), = entries.items()
    res = results[label]
    ok = certified_ticks(res)
    bound = res.signals.get("precision_bound")
    within = np.zeros(res.t.size, bool) if ok is None or bound is None else ok & np.all(bound <= need, axis=1)
    e["within_from"] = (float(res.t[0]) if within.all() else float(res.t[np.flatnonzero(~within)[-1] + 1])) \
        if within.size and within[-1] else None
    return e, None


def _bandwidth_for_estimated(sc: dict, index: int, need, entry: dict) -> list | None:
    """The per-joint λ meeting ``need`` for the set a run ended with (its estimator's box), or ``None`` when
    none does (the run's own λ then stays)."""
    model = build_robot(sc["robot"], sc["plant"])
    c = sc["controllers"][index]
    box = entry["params"]["controller"]["estimator"]
    unc = shrunk_to(build_uncertainty(c["uncertainty"], model), box["lower"], box["upper"])
    try:
        d = _design(unc, build_trajectory(sc["trajectory"], model), need, sc, c)
    except UncertaintyTooLarge:
        return None
    return d.bandwidth.tolist() if np.all(np.isfinite(d.certificate)) and np.all(d.certificate <= need) else None


def _worst_run(entries: dict) -> dict:
    """One estimating option's measurements: the worst over its plants' runs (the latest first certificate and
    time within the precision, the least certified share, every violation), and each plant's own."""
    def late(key):
        got = [e.get(key) for e in entries.values()]
        return None if any(g is None for g in got) else max(got)

    finals = [e.get("final_bound") for e in entries.values()]
    final = [] if any(f is None for f in finals) or late("first_certified_at") is None else \
        np.max(finals, axis=0).tolist()
    return {"first_certified_at": late("first_certified_at"), "within_from": late("within_from"),
            "certified_share": min(e.get("certified_share") or 0.0 for e in entries.values()),
            "violations_while_valid": sum(e["violations_while_valid"] for e in entries.values()),
            "diverged": any(e["diverged"] for e in entries.values()),
            # a plant with an effect the controller was not told of is not a truth of the declared set: its run
            # says nothing of the declaration (as in reproduce certificates' tested())
            "undeclared": sorted({f"{name}: {u['kind']}" for name, e in entries.items()
                                  for u in e.get("undeclared") or []}),
            "largest_after_settling": None if any(e["predicted_bound"] is None for e in entries.values()) else
            np.max([e["predicted_bound"] for e in entries.values()], axis=0).tolist(),
            "plants": {name: {**{k: e.get(k) for k in ("first_certified_at", "within_from", "certified_share",
                                                       "violations_while_valid", "diverged", "final_bound")},
                              "last_void": (e.get("certificate_void_causes") or [None])[-1]}
                       for name, e in entries.items()},
            "final": final}


def _faster_meeting(sc, index, need, near: Choice, highest: float) -> DesignOption | None:
    """The nearest choice at the first of :data:`RATE_STEPS` times the ``highest`` rate allowed (up to
    :data:`FASTEST`) that meets ``need`` with the declaration as given, or ``None``."""
    for step in RATE_STEPS:
        if highest * step > FASTEST:
            break
        o = evaluate_option((sc, index, need, replace(near, rate=highest * step)))
        if o.meets:
            return o
    return None


def _parts_meeting(sc, index, need, near: Choice, tolerance: float, workers: int) -> dict:
    """Per declared part, :func:`_largest_meeting` with that part alone scaled (``None`` where not even
    :data:`SMALLEST` of it meets); the parts on ``workers`` processes."""
    table = sc["controllers"][index]["uncertainty"]
    modelled = _models_file_friction(table, build_robot(sc["robot"], sc["plant"]))
    declared = [p for p in PARTS if _is_declared(table, p, modelled)]
    found = {}
    dispatch(_part_meeting, [(sc, index, need, replace(near, part=p), tolerance) for p in declared],
             done=lambda item, o: found.__setitem__(item[3].part, o if o.meets else None), workers=workers)
    return {p: found[p] for p in declared}


def _models_file_friction(table: dict, model) -> bool:
    """Whether a declaration models (compensates) a robot file's friction: it says so and the file has some."""
    return bool(table["file_friction"] and np.any(model.viscous_friction + model.coulomb_friction > 0))


def _is_declared(table: dict, part: str, file_friction: bool) -> bool:
    """Whether an ``[controllers.uncertainty]`` table declares ``part`` (the friction margin only counts where the
    file's friction is modelled, ``file_friction``)."""
    keys = [k for k in PARTS[part] if not (k == "friction_margin" and not file_friction)]
    return any(np.any(np.asarray(table[k] if table.get(k) is not None else 0.0, dtype=float) > 0) for k in keys)


def _part_meeting(item: tuple) -> DesignOption:
    """A pool's work item ``(scenario, index, required, choice, tolerance)``: :func:`_largest_meeting`."""
    sc, index, need, choice, tolerance = item
    return _largest_meeting(sc, index, need, choice, tolerance)


def _declared_values(sc: dict, index: int, part: str) -> str:
    """A declared part's values in the ``index``-th controller of a scenario, with their units (what the user
    would write)."""
    u = sc["controllers"][index]["uncertainty"]
    if u.get("box") is not None and part in BOX_PARTS:
        return f"box {np.round(u['box'], 4).tolist()} (the declared-from-data set, in the prior's coordinates)"
    given = {k: u[k] for k in PARTS[part] if u.get(k) is not None and np.any(np.asarray(u[k], dtype=float) > 0)}
    return with_units(part, given) if given else "none"


def _largest_meeting(sc, index, need, near: Choice, tolerance: float) -> DesignOption:
    """The nearest choice with the largest declaration factor in ``[SMALLEST, 1)`` that meets ``need`` (every
    half-width, or ``near.part``'s; bisection: a smaller set has smaller bounds everywhere, so meeting is
    monotone in the factor), or, when not even :data:`SMALLEST` does, that option."""
    def at(s):
        return evaluate_option((sc, index, need, replace(near, declaration=s)))

    lo, hi = SMALLEST, 1.0
    best = at(lo)
    if not best.meets:
        return best
    while hi - lo > tolerance * lo:
        mid = 0.5 * (lo + hi)
        o = at(mid)
        lo, hi, best = (mid, hi, o) if o.meets else (lo, mid, best)
    return best


def _suction_index(sc: dict, name: str | None) -> int:
    found = [i for i, c in enumerate(sc["controllers"]) if c["kind"] == "suction"
             and (name is None or c["name"] == name)]
    if not found:
        names = [c["name"] or c["kind"] for c in sc["controllers"] if c["kind"] == "suction"]
        raise ScenarioError("controllers: a precision search needs a suction controller" + (
            f" named {name!r}; the suction controllers are {names}" if name is not None and names else
            " ([[controllers]] kind = \"suction\" with its [controllers.uncertainty])"))
    return found[0]


def search_file(path: str | Path, precision, **kw) -> SearchResult:
    """:func:`search_designs` on a scenario file."""
    return search_designs(load_scenario(path), precision, **kw)
