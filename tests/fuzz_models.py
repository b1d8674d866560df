"""A fuzzer for robot files: the bundled URDF and MJCF files with attribute values mutated, loaded as a user's.

Each case replaces one or two attribute values of a bundled file (a mass, an
inertia, an origin, a range, a damping, ...; never a name, a type or a file
reference) by a weird one (a negative, zero, non-finite, huge, tiny or
unreadable number, a number missing), writes it to a fresh folder and loads
it with :func:`~robosmc.models.from_urdf` or :func:`~robosmc.models.from_mjcf`.
The outcome is one of:

``loaded``
    a model whose mass matrix and bias at the neutral pose are finite;
``refused``
    a :class:`~robosmc.errors.ModelError` or :class:`~robosmc.errors.InvalidParameter` with a one-line message;
``unexpected``
    anything else: another exception (numpy's ``LinAlgError`` on an overflowed inertia was one), or a model
    loaded with a non-finite mass matrix.

The default suite runs derandomised cases (``tests/test_fuzz.py``); ``make fuzz`` runs ``python -m
tests.fuzz_models --cases 2000`` and prints the counts (docs/robustness.md).
"""

from __future__ import annotations

import random
import re
import tempfile
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

#: the bundled files a user could have written (not the PUMA 560 URDFs: their published tables break the triangle
#: inequality, loaded from the package only)
FILES = ("lkc3.urdf", "planar2.urdf", "mujoco_lkc3.xml", "mujoco_puma560_dd.xml", "mujoco_planar2.xml")
#: attributes never mutated: what names, types and references things (a mutation there tests the XML, not physics)
KEPT = frozenset({"name", "link", "joint", "body", "filename", "file", "type", "xmlns", "mesh", "class", "model",
                  "angle", "version"})
WEIRD = ("-1", "0", "-0", "nan", "inf", "-inf", "1e308", "-1e308", "1e-308", "3e38", "abc", "", "1 2", "1e9",
         "0.5 0.5", "1,2,3")
ATTRIBUTE = re.compile(r'(\w+)="([^"]*)"')


def _source(name: str) -> str:
    from robosmc.models import bundled_path

    return (bundled_path("lkc3").parent / name).read_text()


def case(seed: int) -> tuple[str, str]:
    """``(file name, mutated text)`` of case ``seed`` (deterministic)."""
    rng = random.Random(seed)
    name = rng.choice(FILES)
    text = _source(name)
    for _ in range(rng.choice((1, 1, 2))):
        spots = [m for m in ATTRIBUTE.finditer(text) if m.group(1) not in KEPT]
        m = rng.choice(spots)
        text = text[:m.start(2)] + rng.choice(WEIRD) + text[m.end(2):]
    return name, text


def load_case(name: str, text: str, folder: Path) -> tuple[str, str]:
    """Load the mutated file as a user's (written in ``folder``): ``(outcome, message)``."""
    from robosmc.errors import InvalidParameter, ModelError
    from robosmc.models import from_mjcf, from_urdf

    path = folder / name
    path.write_text(text)
    load = from_mjcf if name.endswith(".xml") else from_urdf
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = load(path)
        q = np.zeros(model.n)
        finite = np.all(np.isfinite(model.mass_matrix(q))) and np.all(np.isfinite(model.bias(q, q)))
    except (ModelError, InvalidParameter) as exc:
        message = str(exc)
        if message and "\n" not in message:
            return "refused", message[:300]
        return "unexpected", f"a refusal of {message.count(chr(10)) + 1} lines: {message[:300]!r}"
    except BaseException as exc:  # noqa: BLE001 - the outcome being measured
        return "unexpected", f"{type(exc).__name__}: {exc}"[:300]
    return ("loaded", "") if finite else ("unexpected", "loaded with a non-finite mass matrix or bias")


def fuzz(cases: int, *, start: int = 0, verbose: bool = False) -> Counter:
    """Run ``cases`` cases; return the outcome counts (and print the unexpected ones)."""
    counts = Counter()
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(start, start + cases):
            name, text = case(seed)
            outcome, message = load_case(name, text, Path(tmp))
            counts[outcome] += 1
            if outcome == "unexpected" or verbose:
                print(f"case {seed} ({name}): {outcome} {message}")
    return counts


if __name__ == "__main__":  # pragma: no cover
    from tests.fuzzing import command_line

    command_line(fuzz, "fuzz the robot files robosmc loads", 2000)
