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
ORDER = ["cli", "experiments", "runtime", "watchdog", "plots", "interactive", "simulation", "controllers",
         "identification", "design", "estimation", "uncertainty", "feasibility", "cartesian", "models", "trajectories", "timing",
         "errors"]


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


def import_graph() -> tuple[dict[str, set[str]], int]:
    """Every module of the package and the package modules it imports (at the top or inside a function: a lazy
    import is still a dependency), and how many imports were seen."""
    graph, seen = {}, 0
    for path in SRC.rglob("*.py"):
        parts = ("robosmc",) + path.relative_to(SRC).with_suffix("").parts
        package = list(parts[:-1])
        here = ".".join(parts if parts[-1] != "__init__" else parts[:-1])
        targets = graph.setdefault(here, set())
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package[: len(package) - (node.level - 1)]
                names = [".".join(base + ([node.module] if node.module else []))]
                if not node.module:  # "from . import x": the submodules x
                    names = [".".join(base + [a.name]) for a in node.names]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("robosmc"):
                names = [node.module]  # absolute imports count too
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names if a.name.startswith("robosmc")]
            else:
                continue
            seen += len(names)
            targets.update(names)
    return graph, seen


def _module(name: str, graph: dict) -> str | None:
    """The module ``name`` refers to (a name imported from a module is that module)."""
    while name and name not in graph:
        name = name.rpartition(".")[0]
    return name or None


def test_imports_flow_downwards_only():
    graph, seen = import_graph()
    assert seen > 20  # the walk really saw the package's imports
    unknown = sorted({layer(m) for m in graph} - set(ORDER) - {""})
    assert not unknown, f"modules in no layer of ORDER: {unknown}"
    bad = [f"{here} imports {target}" for here, targets in graph.items() for target in targets
           if layer(here) in ORDER and layer(target) in ORDER and ORDER.index(layer(target)) < ORDER.index(layer(here))]
    assert not bad, bad


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of imports between modules (a package's ``__init__`` importing its own submodules excepted), or
    ``None``."""
    edges = {m: {t for t in (_module(x, graph) for x in targets) if t and t != m and not m.startswith(t + ".")}
             for m, targets in graph.items()}
    state, stack = {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(edges.get(m, ())):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state:
                found = visit(t)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(edges):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_no_module_imports_itself_through_others():
    """No import cycle, within a layer too (imports inside functions count: a lazy import is still a
    dependency)."""
    graph, _ = import_graph()
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_the_cycle_check_finds_a_cycle():
    graph = {"robosmc.a": {"robosmc.b"}, "robosmc.b": {"robosmc.c.x"}, "robosmc.c": {"robosmc.a"}}
    assert find_cycle(graph) == ["robosmc.a", "robosmc.b", "robosmc.c", "robosmc.a"]
    assert find_cycle({"robosmc.a": {"robosmc.b"}, "robosmc.b": set()}) is None
