"""``robosmc design FILE --tip-precision P``: the choices that certify the tool within ``P`` metres (issue 30,
item 3).

The tool's tube is a bound that grows with every joint's certificate (docs/theory.md §6), so a per-joint
precision ``r`` whose box keeps the tool within ``P`` all along the motion
(:func:`~robosmc.design.tool_tip.joint_box_for_tip`) turns the question into the joint-space search's
(:func:`~robosmc.experiments.precision_search.search_designs`: rates, motion factors, structures, friction,
on-line estimation, the declaration). Each option found is then judged on the tool itself: its tube, the
bound over the box of its certificate's largest values at every configuration of the motion, against ``P``.
An option certifies the tool when that tube is within ``P``, whatever the allocation; where none does, the
nearest option's tube says, in millimetres, what is missing.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..design.tool_tip import ToolFrame, joint_box_for_tip, tube_of
from ..errors import InvalidParameter
from .build import build_robot, build_trajectory
from .precision_search import SearchResult, _suction_index, search_designs
from .scenario import save_scenario

#: configurations of the motion at which the tube is bounded (its path does not change with the time factor)
PATH_SAMPLES = 200


@dataclass(frozen=True)
class TipSearch:
    """A tool-precision search: the joints' share, the joint-space search, each option's tube.

    Attributes
    ----------
    tip : float
        The tool precision asked (m).
    frame : str
        The tool frame.
    joint_precision : list of float
        The per-joint precision searched for (rad; m for a slide).
    search : SearchResult
        The joint-space search for it.
    tubes : list of float
        Per option of ``search.options`` (in its order), the largest tube radius along the motion (m; inf
        where the option is refused or states no finite certificate).
    advice : dict
        Where no allowed option meets the joints' share, the joint search's advice (``faster``, ``split``,
        ``estimated``, ``declaration``: :class:`~robosmc.experiments.precision_search.DesignOption`) with its
        tube (m), by name.
    """

    tip: float
    frame: str
    joint_precision: list
    search: SearchResult
    tubes: list
    advice: dict = field(default_factory=dict)

    @property
    def certified(self) -> list:
        """``(option, tube)`` of the options whose tube is within the tip precision, smallest tube first."""
        good = [(o, r) for o, r in zip(self.search.options, self.tubes) if r <= self.tip]
        return sorted(good, key=lambda x: (x[0].choice.cost(), x[1]))

    @property
    def impossible(self) -> bool:
        return not self.certified

    def summary(self) -> str:
        """Lines for the command line, in millimetres."""
        mm = 1e3
        lines = [f"tool precision search: the frame {self.frame!r} within {self.tip * mm:.4g} mm; the joints' "
                 f"share |e_j| <= {np.round(self.joint_precision, 6).tolist()} rad"]
        good = self.certified
        if good:
            o, r = good[0]
            lines.append(f"BEST: {o.choice.label()}: the tool's tube {r * mm:.4g} mm "
                         f"(asked {self.tip * mm:.4g} mm); joints {o.line()}")
            lines += [f"  also: {x.choice.label()}: tube {t * mm:.4g} mm" for x, t in good[1:6]]
        else:
            finite = [(o, r) for o, r in zip(self.search.options, self.tubes) if np.isfinite(r)]
            if finite:
                o, r = min(finite, key=lambda x: x[1])
                lines.append(f"IMPOSSIBLE with the declared set: the nearest option, {o.choice.label()}, keeps "
                             f"the tool within {r * mm:.4g} mm, {(r - self.tip) * mm:.4g} mm more than asked "
                             f"({self.tip * mm:.4g} mm)")
            else:
                lines.append("IMPOSSIBLE with the declared set: no option states a finite certificate")
            words = {"faster": "as declared, at a faster rate", "split": "with the payload in pieces",
                     "estimated": "with on-line estimation (its final "
                     "certificate: the tube from the time it is within the precision on)",
                     "declaration": "with a smaller declaration (its plant must lie inside it)"}
            for name, (o, r) in self.advice.items():
                verdict = "within it" if r <= self.tip else "still above it"
                lines.append(f"  it would {words[name]}: {o.choice.label()}: the tool's tube {r * mm:.4g} mm "
                             f"({verdict})")
        lines.append(self.search.summary())
        return "\n".join(lines)


    def write(self, out: str | Path, top: int = 3) -> list[Path]:
        """``tip_search.json`` and a scenario file per option whose tube is within the tip precision (at most
        ``top``; each states the tube of its ``[tool]`` frame when run) in ``out``; returns the scenario paths."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for i, (o, r) in enumerate(self.certified[:top]):
            sc = dict(o.scenario, tool={"frame": self.frame})
            p = save_scenario(sc, out / f"tip-option-{i + 1}.toml")
            p.write_text(f"# robosmc design --tip-precision {self.tip:g}, option {i + 1}: {o.choice.label()}; "
                         f"the tool's tube {r * 1e3:.4g} mm\n" + p.read_text())
            paths.append(p)
        doc = {"tip_precision": self.tip, "frame": self.frame, "joint_precision": self.joint_precision,
               "impossible": self.impossible,
               "options": [{**o.to_dict(), "tube": None if not np.isfinite(r) else r}
                           for o, r in zip(self.search.options, self.tubes)],
               "written": [p.name for p in paths]}
        (out / "tip_search.json").write_text(json.dumps(doc, indent=1))
        return paths


def search_tip(sc: dict, tip: float, *, rates=None, slower=(1.0,), structures=("full",),
               frictions=("compensated",), controller=None, workers: int = 1, pieces=None,
               surfaces=None) -> TipSearch:
    """The choices that keep the tool within ``tip`` metres (module docstring); the other arguments as in
    :func:`~robosmc.experiments.precision_search.search_designs`.

    The tool frame is the scenario's ``[tool] frame``, else a Cartesian motion's frame, else the robot's
    ``tip_frame``.
    """
    if not (np.isfinite(tip) and tip > 0):
        raise InvalidParameter(f"--tip-precision must be > 0 m, got {tip!r}")
    _suction_index(sc, controller)  # no suction controller: refused before any work
    model = build_robot(sc["robot"], sc["plant"])
    tr = sc["trajectory"]
    frame = sc["tool"]["frame"] or (tr["frame"] if tr["kind"] == "cartesian" else None) or model.tip_frame
    tool = ToolFrame(model, frame)
    traj = build_trajectory(tr, model)
    q_d = traj.evaluate(np.linspace(0.0, traj.duration, PATH_SAMPLES))[0]
    share = joint_box_for_tip(tool, q_d, tip)
    found = search_designs(sc, share, rates=rates, slower=slower, structures=structures, frictions=frictions,
                           controller=controller, workers=workers, pieces=pieces, surfaces=surfaces)
    def tube(o):
        ok = o is not None and o.certificate is not None and np.all(np.isfinite(o.certificate))
        return tube_of(tool, q_d, o.certificate) if ok else float("inf")

    advice = {k: (o, tube(o)) for k, o in (("faster", found.faster), ("split", found.split),
                                           ("estimated", found.estimated), ("declaration", found.declaration))
              if found.impossible and o is not None and o.meets}
    return TipSearch(tip=float(tip), frame=frame, joint_precision=share.tolist(), search=found,
                     tubes=[tube(o) for o in found.options], advice=advice)
