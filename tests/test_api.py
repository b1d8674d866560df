"""Meta-tests: every public name is documented; imports flow one way (STYLE.md)."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
from pathlib import Path

import robosmc

SRC = Path(robosmc.__file__).parent
# each layer may import only from layers to its right (STYLE.md, "Imports flow one way")
ORDER = ["cli", "experiments", "plots", "simulation", "controllers", "design", "uncertainty", "models",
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
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package[: len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
                other = layer(target)
                seen += 1
                if me in ORDER and other in ORDER and ORDER.index(other) < ORDER.index(me):
                    bad.append(f"{here} imports {target}")
    assert seen > 20  # the walk really saw the package's relative imports
    assert not bad, bad
