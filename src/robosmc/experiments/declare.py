"""``robosmc declare``: a scenario's declaration from logs of the robot, or a declaration checked against them.

The scenario names the robot and, in a controller's ``[controllers.uncertainty]``
table, the prior: what is known before the logs (the directions to identify and
their widest values). :func:`declare_scenario` identifies the box of that prior
consistent with every log (:func:`robosmc.identification.identify`), checks it
on held-back logs, and returns the scenario with the table replaced by the
declaration found (its ``box`` key), ready for ``robosmc design`` and ``run``.
:func:`check_scenario` checks the table as written.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InvalidParameter
from ..identification import (Conformance, FrictionFamily, Identification, MeasurementBounds, check, identify,
                              read_log)
from .build import build_robot, build_uncertainty
from .scenario import _strip_none, save_scenario, validate

__all__ = ["Declared", "check_scenario", "declare_scenario", "declared_controller"]


def declared_controller(sc: dict, name: str | None = None) -> int:
    """The index of the controller whose ``uncertainty`` table is the declaration: the one named ``name``, or the
    first that has one."""
    have = [i for i, c in enumerate(sc["controllers"]) if "uncertainty" in c]
    if name is not None:
        have = [i for i in have if sc["controllers"][i]["name"] == name]
    if not have:
        kinds = [c["name"] or c["kind"] for c in sc["controllers"]]
        raise InvalidParameter(f"no controller {'named ' + repr(name) + ' ' if name else ''}has an "
                               f"[controllers.uncertainty] table (controllers: {kinds}); add a suction, adaptive "
                               "or super-twisting controller whose table is the prior")
    return have[0]


@dataclass(frozen=True)
class Declared:
    """What :func:`declare_scenario` found: the identification, its check on held-back logs (``None`` without
    any), and the scenario with the declaration in place of the prior (controller ``index``)."""

    identification: Identification
    holdout: Conformance | None
    scenario: dict
    index: int

    def summary(self) -> str:
        idn = self.identification
        lines = [f"identified from {len(idn.logs)} log(s), {idn.intervals} intervals"
                 f"{f' ({idn.skipped} skipped: mean acceleration above the premise)' if idn.skipped else ''}:"]
        for d in idn.describe()["directions"]:
            state = "identified" if d["identified"] else "NOT identified (prior width kept)"
            lines.append(f"  {d['label']:40s} x in [{d['lower']:+.4f}, {d['upper']:+.4f}]  width {d['width']:.4f} "
                         f"of the prior's  {state}")
        if idn.friction is not None:
            (b_lo, b_hi), (F_lo, F_hi) = idn.friction_intervals()
            for j in range(b_lo.size):
                lines.append(f"  joint {j + 1} friction: viscous in [{b_lo[j]:.4g}, {b_hi[j]:.4g}] N·m·s/rad, "
                             f"Coulomb in [{F_lo[j]:.4g}, {F_hi[j]:.4g}] N·m")
        shift = idn.parameter_shift()
        if shift:
            big = sorted(shift, key=lambda s: -abs(s["relative"] or 0))[:5]
            lines.append("  centre moved from the prior's nominal: " + "; ".join(
                f"{s['parameter']} {s['prior_nominal']:.4g} -> {s['centre']:.4g}"
                + (f" ({100 * s['relative']:+.1f}%)" if s["relative"] is not None else "") for s in big)
                + (f"; {len(shift) - 5} more in the JSON" if len(shift) > 5 else ""))
        if self.holdout is not None:
            lines.append("held-back logs: the declaration " + self.holdout.text())
        return "\n".join(lines)

    def write(self, path: str | Path) -> tuple[Path, Path]:
        """The scenario (TOML) and the identification's numbers beside it (``.json``)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        toml = save_scenario(self.scenario, path)
        info = {"identification": self.identification.describe(),
                "holdout": None if self.holdout is None else {
                    "encloses": self.holdout.encloses, "first": self.holdout.first, "margin": self.holdout.margin}}
        if self.identification.friction is not None:
            (b_lo, b_hi), (F_lo, F_hi) = self.identification.friction_intervals()
            info["friction"] = {"viscous": [b_lo.tolist(), b_hi.tolist()],
                                "coulomb": [F_lo.tolist(), F_hi.tolist()]}
        js = path.with_suffix(".json")
        js.write_text(json.dumps(info, indent=1))
        return toml, js


def declare_scenario(sc: dict, logs, *, holdout=(), controller: str | None = None,
                     bounds: MeasurementBounds | None = None, friction: FrictionFamily | None = None,
                     window=None) -> Declared:
    """Identify the ``controller``'s prior from ``logs`` (paths or :class:`~robosmc.identification.Log`), check the
    declaration found on ``holdout``, and put it in the scenario (module docstring)."""
    index = declared_controller(sc, controller)
    table = sc["controllers"][index]["uncertainty"]
    if table.get("box") is not None:
        raise InvalidParameter(f"controllers[{index}].uncertainty already has a box (it was declared from data): "
                               "give the prior, the table without its box")
    model = build_robot(sc["robot"], sc["plant"])
    if friction is not None and (table["file_friction"] or any_positive(table.get("viscous"))
                                 or any_positive(table.get("coulomb"))):
        raise InvalidParameter(f"identifying friction replaces the prior's: set controllers[{index}].uncertainty"
                               "'s file_friction = false and viscous = coulomb = 0")
    prior = build_uncertainty(table, model)
    logs = [read_log(p) if isinstance(p, (str, Path)) else p for p in logs]
    found = identify(prior, logs, bounds, friction, window=window)
    held = [read_log(p) if isinstance(p, (str, Path)) else p for p in holdout]
    conformance = check(found.declaration(), held, bounds, window=window) if held else None
    out = copy.deepcopy(sc)
    out["controllers"][index]["uncertainty"] = found.table(table)
    out["name"] = f"{sc['name']} (declared from {len(logs)} log(s))"
    return Declared(found, conformance, validate(_strip_none(out)), index)


def check_scenario(sc: dict, logs, *, controller: str | None = None, bounds: MeasurementBounds | None = None,
                   window=None) -> Conformance:
    """Whether the ``controller``'s declaration, as written, encloses ``logs``
    (:func:`robosmc.identification.check`)."""
    index = declared_controller(sc, controller)
    model = build_robot(sc["robot"], sc["plant"])
    unc = build_uncertainty(sc["controllers"][index]["uncertainty"], model)
    logs = [read_log(p) if isinstance(p, (str, Path)) else p for p in logs]
    return check(unc, logs, bounds, window=window)


def any_positive(v) -> bool:
    """Whether a table's value (a number, a list or ``None``) has an entry above 0."""
    return v is not None and bool(np.any(np.asarray(v, dtype=float) > 0))
