"""Controllers from outside robosmc, named in scenarios and sweeps like the built-ins.

A ``[[controllers]]`` table's ``kind`` is a built-in name, ``"package.module:Class"``
(any importable class), or the name of an installed entry point of the group
``robosmc.controllers`` (``[project.entry-points."robosmc.controllers"] pbc =
"mypkg.pbc:PassivityBased"`` in the package's ``pyproject.toml``; gymnasium's
``register(entry_point=...)`` by packaging). The class is constructed with the
table's other keys as keyword arguments, checked against its signature like a
built-in's (an unknown key or a missing required one names the key), plus what
the scenario provides to any parameter so named:

- ``model``: the robot (:class:`~robosmc.models.RobotModel`, the file as loaded);
- ``trajectory``: the desired motion;
- ``uncertainty``: the table's ``[controllers.uncertainty]`` declaration
  (:class:`~robosmc.uncertainty.ModelUncertainty`), when the class takes one;
- ``horizon``: the scenario's duration (s).

Its fastest period is its ``period`` parameter (a key, or the constructor's
default), so a scenario's work is estimated before any run.

Its instances must have the contract the simulator calls
(:class:`~robosmc.controllers.ControllerProtocol`); a
:class:`~robosmc.controllers.Controller` subclass has it.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import re
import tempfile
import zipfile
from importlib import metadata
from pathlib import Path

from .schema import ScenarioError

__all__ = ["GROUP", "INJECTED", "KIND", "installed", "is_external", "parameters", "resolve", "shipped"]

#: the entry-point group installed packages add controller kinds to
GROUP = "robosmc.controllers"
#: the spelling of a kind that names a class: ``package.module:Class``
KIND = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")
#: constructor parameters the scenario fills (never table keys)
INJECTED = ("model", "trajectory", "uncertainty", "horizon")


def installed() -> dict[str, str]:
    """The kinds installed packages add: entry-point name -> ``module:Class``."""
    return {ep.name: ep.value for ep in metadata.entry_points(group=GROUP)}


def is_external(kind) -> bool:
    """Whether ``kind`` names a class (``module:Class``) or an installed entry point."""
    return isinstance(kind, str) and (bool(KIND.match(kind)) or kind in installed())


def resolve(kind: str, path: str = "controllers[0]"):
    """The class ``kind`` names (module docstring), imported now; a :class:`ScenarioError` naming ``path.kind``
    when it cannot be imported or is not a class.

    Parameters
    ----------
    kind : str
        ``module:Class`` or an installed entry point's name.
    path : str
        Where the table is, for the error.
    """
    target = installed().get(kind, kind)
    if not KIND.match(target):
        raise ScenarioError(f"{path}.kind: {kind!r} is neither a built-in kind, nor 'package.module:Class', nor "
                            f"an installed entry point of {GROUP!r} (installed: {sorted(installed()) or 'none'})")
    module, _, attr = target.partition(":")
    try:
        obj = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise ScenarioError(f"{path}.kind: cannot import {target!r}: {exc} (is its package installed, or its "
                            f"folder on PYTHONPATH?)") from exc
    if not inspect.isclass(obj):
        raise ScenarioError(f"{path}.kind: {target!r} is not a class")
    return obj


def parameters(cls) -> tuple[dict, bool]:
    """``({name: default or inspect.Parameter.empty}, takes_any)`` of ``cls``'s constructor, without the
    injected ones (:data:`INJECTED`); ``takes_any``: it has ``**kwargs``.

    Parameters
    ----------
    cls : type
    """
    sig = inspect.signature(cls)
    out, any_key = {}, False
    for name, p in sig.parameters.items():
        if p.kind is p.VAR_KEYWORD:
            any_key = True
        elif p.kind is not p.VAR_POSITIONAL and name not in INJECTED:
            out[name] = p.default
    return out, any_key


def check_table(v: dict, path: str, uncertainty_check) -> dict:
    """An external kind's table (module docstring), checked against its class's signature: every key a
    parameter (or ``kind``, ``name``, ``uncertainty``), every required parameter given. ``uncertainty_check``
    validates an ``uncertainty`` table as the built-ins' is."""
    cls = resolve(v["kind"], path)
    params, any_key = parameters(cls)
    takes_unc = "uncertainty" in inspect.signature(cls).parameters
    out = {"kind": v["kind"], "name": v.get("name", "") or ""}
    for k, value in v.items():
        if k in ("kind", "name"):
            continue
        if k == "uncertainty":
            if not takes_unc:
                raise ScenarioError(f"{path}.uncertainty: {cls.__qualname__} takes no uncertainty parameter")
            out[k] = uncertainty_check(f"{path}.uncertainty", value)
        elif k in params or any_key:
            out[k] = value
        else:
            raise ScenarioError(f"{path}.{k}: not a parameter of {cls.__module__}.{cls.__qualname__} "
                                f"(its parameters: {sorted(params)}; {', '.join(INJECTED)} come from the "
                                "scenario)")
    for k, default in params.items():
        if default is inspect.Parameter.empty and k not in out:
            raise ScenarioError(f"{path}.{k}: required by {cls.__qualname__}")
        out.setdefault(k, default)  # the constructor's own default, as for a built-in
    period = out.get("period")
    if not (isinstance(period, (int, float)) and not isinstance(period, bool) and period > 0):
        raise ScenarioError(f"{path}.period: {cls.__qualname__} needs a period (s, > 0; a key, or its "
                            f"constructor's default) so the run's work is known before it starts, got {period!r}")
    if takes_unc and "uncertainty" not in out and inspect.signature(cls).parameters["uncertainty"].default is \
            inspect.Parameter.empty:
        raise ScenarioError(f"{path}.uncertainty: required by {cls.__qualname__} (a [controllers.uncertainty] "
                            f"table)")
    return out


def make(c: dict, model, trajectory, horizon: float, uncertainty=None):
    """An instance of an external kind from its checked table ``c`` and what the scenario provides."""
    cls = resolve(c["kind"])
    names = inspect.signature(cls).parameters
    given = {"model": model, "trajectory": trajectory, "horizon": horizon, "uncertainty": uncertainty}
    kwargs = {k: v for k, v in given.items() if k in names and (v is not None or k != "uncertainty")}
    kwargs.update({k: v for k, v in c.items() if k not in ("kind", "name", "uncertainty")})
    return cls(**kwargs)


def shipped(kinds, folder: str | Path | None = None) -> list[Path]:
    """What a Dask worker needs to import the external ``kinds``: for each one's top-level module that is not
    installed (not under a ``site-packages``), its ``.py`` file, or its package zipped into ``folder`` (a
    temporary one by default). ``Client.upload_file`` puts either on every worker's path; an installed package
    must be installed on the workers too.

    Parameters
    ----------
    kinds : iterable of str
        Controller kinds of a sweep's scenarios (built-in ones are skipped).
    folder : str, Path or None
        Where the zips are written.
    """
    out, seen = [], set()
    for kind in kinds:
        if not is_external(kind):
            continue
        top = installed().get(kind, kind).partition(":")[0].split(".")[0]
        spec = importlib.util.find_spec(top)
        if top in seen or spec is None or spec.origin is None:
            continue
        seen.add(top)
        origin = Path(spec.origin).resolve()
        if {"site-packages", "dist-packages"} & set(origin.parts):
            continue
        if origin.name != "__init__.py":
            out.append(origin)
            continue
        folder = Path(folder or tempfile.mkdtemp(prefix="robosmc-ship-"))
        folder.mkdir(parents=True, exist_ok=True)
        archive = folder / f"{top}.zip"
        with zipfile.ZipFile(archive, "w") as z:
            for f in sorted(origin.parent.rglob("*.py")):
                z.write(f, f.relative_to(origin.parent.parent))
        out.append(archive)
    return out
