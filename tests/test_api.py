"""Meta-tests: every public name is documented; imports flow one way (STYLE.md)."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import robosmc

SRC = Path(robosmc.__file__).parent
# each layer may import only from layers to its right (STYLE.md, "Imports flow one way")
ORDER = ["cli", "experiments", "plots", "simulation", "controllers", "design", "estimation", "uncertainty", "models",
         "trajectories", "timing", "errors"]


def modules():
    for info in pkgutil.walk_packages([str(SRC)], prefix="robosmc."):
        yield importlib.import_module(info.name)


def test_every_public_name_has_a_docstring():
    missing = []
    for mod in modules():
        assert mod.__doc__, f"{mod.__name__} has no module docstring"
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                continue
            if inspect.isclass(obj) or inspect.isfunction(obj):
                if not inspect.getdoc(obj):
                    missing.append(f"{mod.__name__}.{name}")
    assert not missing, missing


PUBLIC = ["robosmc.models", "robosmc.trajectories", "robosmc.uncertainty", "robosmc.design", "robosmc.estimation",
          "robosmc.controllers",
          "robosmc.simulation", "robosmc.experiments", "robosmc.plots", "robosmc.errors", "robosmc.timing"]


def documented_parameters(doc: str | None) -> set[str]:
    """Names listed in a numpydoc ``Parameters``/``Attributes``/``Other Parameters`` section."""
    names, section = set(), None
    lines = (doc or "").splitlines()
    for i, line in enumerate(lines):
        if line.strip() and i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"}:
            section = line.strip()
        elif section in ("Parameters", "Attributes", "Other Parameters") and line and not line.startswith(" "):
            m = re.match(r"^([\w*, ]+?)(\s*:.*)?$", line)
            if m:
                names |= {n.strip().lstrip("*") for n in m.group(1).split(",")}
    return names


def undocumented(obj) -> list[str]:
    params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
    have = documented_parameters(inspect.getdoc(obj))
    return [p for p in params if p not in have]


def public_callables():
    """Functions, classes (their constructors) and alternate constructors of the public API (python-control's
    docstring test is the model: every parameter of a public signature is in its docstring)."""
    seen = set()
    for pkg in PUBLIC:
        mod = importlib.import_module(pkg)
        for name in getattr(mod, "__all__", [n for n in vars(mod) if not n.startswith("_")]):
            obj = getattr(mod, name)
            if id(obj) in seen or not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            if not obj.__module__.startswith("robosmc") or (inspect.isclass(obj) and (
                    issubclass(obj, BaseException) or getattr(obj, "_is_protocol", False))):
                continue
            seen.add(id(obj))
            yield f"{pkg}.{name}", obj
            if inspect.isclass(obj):  # classmethods and staticmethods: alternate constructors
                for mname, m in vars(obj).items():
                    if not mname.startswith("_") and isinstance(m, (classmethod, staticmethod)):
                        yield f"{pkg}.{name}.{mname}", getattr(obj, mname)


def test_every_public_parameter_is_documented():
    found = list(public_callables())
    assert len(found) > 100  # the walk really saw the API
    missing = {q: lack for q, obj in found if (lack := undocumented(obj))}
    assert not missing, missing


def test_the_parameter_check_catches_an_undocumented_parameter():
    def documented_one(a, b):
        """Add.

        Parameters
        ----------
        a : float
            One.
        """

    assert undocumented(documented_one) == ["b"]


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_imports_flow_downwards_only():
    bad, seen = [], 0
    for path in SRC.rglob("*.py"):
        parts = ("robosmc",) + path.relative_to(SRC).with_suffix("").parts
        package = list(parts[:-1]) if parts[-1] != "__init__" else list(parts[:-1])
        here = ".".join(parts if parts[-1] != "__init__" else parts[:-1])
        me = layer(here)
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package[: len(package) - (node.level - 1)]
                targets = [".".join(base + ([node.module] if node.module else []))]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("robosmc"):
                targets = [node.module]  # absolute imports count too
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names if a.name.startswith("robosmc")]
            for target in targets:
                other = layer(target)
                seen += 1
                if me in ORDER and other in ORDER and ORDER.index(other) < ORDER.index(me):
                    bad.append(f"{here} imports {target}")
    assert seen > 20  # the walk really saw the package's relative imports
    assert not bad, bad
