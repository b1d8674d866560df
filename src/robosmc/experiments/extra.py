"""Extra controllers for a reproduction: a researcher's own beside the paper's, on the same plants.

A file of ``[[controllers]]`` tables, each as in a scenario (a built-in kind
or ``package.module:Class``, :mod:`robosmc.experiments.registry`), is read by
:func:`load_extra`; :func:`extra_specs` runs each on a reproduction's plants
and motion. A reproduction that takes them (``robosmc reproduce lkc-fig3
--extra FILE.toml``) adds their runs to its rows, tables and figures, and
computes its claims from the paper's controllers only, on the same runs.
"""

from __future__ import annotations

from pathlib import Path

from .build import build_controller
from .runs import RunSpec
from .scenario import ControllerEntry, controller_labels
from .schema import ScenarioError, read_toml

__all__ = ["EXTRA_PREFIX", "extra_specs", "load_extra"]

#: an extra run's name begins with this: the reproduction's claims select the paper's runs by their names
EXTRA_PREFIX = "extra: "


def load_extra(source) -> list[dict]:
    """The checked ``[[controllers]]`` tables of a TOML file (a path) or a list of tables.

    Parameters
    ----------
    source : str, Path or list of dict
        The file, or the tables themselves.
    """
    if isinstance(source, (str, Path)):
        data = read_toml(Path(source), "extra controllers file")
        if set(data) != {"controllers"} or not isinstance(data["controllers"], list) or not data["controllers"]:
            raise ScenarioError(f"{source}: an extra controllers file holds [[controllers]] tables only, got "
                                f"{sorted(data) or 'nothing'}")
        tables = data["controllers"]
    else:
        tables = list(source)
    out = [ControllerEntry()(f"controllers[{i}]", t) for i, t in enumerate(tables)]
    labels = controller_labels({"controllers": out})
    if len(set(labels)) != len(labels):
        raise ScenarioError(f"controllers: the extra controllers' labels must differ, got {labels}")
    return out


def extra_specs(tables: list[dict], *, model, trajectory, horizon: float, plants: dict, robot: str,
                settle_time: float = 0.0) -> list[RunSpec]:
    """One run per extra controller and plant: ``plants`` maps a case's name to ``(make_plant, fields)``
    (``fields``: the run entry's, e.g. ``payload``); each run is named ``"extra: <label> <case>"``."""
    specs = []
    for i, (c, label) in enumerate(zip(tables, controller_labels({"controllers": tables}))):
        for case, (make_plant, fields) in plants.items():
            specs.append(RunSpec(
                f"{EXTRA_PREFIX}{label} {case}", make_plant,
                lambda c=c, i=i: build_controller(c, model, trajectory, horizon, f"controllers[{i}]"),
                trajectory, horizon, dict(robot=robot, controller=label, settle_time=settle_time, **fields),
                simulation=dict(on_divergence="return"), model=model))
    return specs
