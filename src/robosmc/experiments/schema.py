"""Checks for the values of a scenario file, each one also a JSON Schema.

A check is called as ``check(path, value)``: it returns the value, converted
(ints and floats as the key needs), or raises :class:`ScenarioError` whose
message starts with the key's path (``controllers[1].bandwidth: must be >
0, got -3``). ``check.schema()`` is the same rule as JSON Schema, so that
``robosmc schema`` can publish what the loader accepts, for editors to
complete and check TOML files with.

:class:`Table` holds a section's keys as ``{key: Key(check, default)}``; the
defaults of the keys that are constructor arguments come from the
constructors' signatures (:func:`defaults_of`), never restated.
"""

from __future__ import annotations

import copy
import difflib
import inspect
from dataclasses import MISSING, dataclass, fields, is_dataclass
from typing import Any, Callable

import numpy as np

from ..errors import RobosmcError


class ScenarioError(RobosmcError, ValueError):
    """A scenario file is invalid; the message starts with the key's path."""


REQUIRED = object()

#: The largest whole number a key accepts (seeds and counts are stored as 64-bit integers)
MAX_INT = 2**63 - 1


def read_toml(path, what: str) -> dict:
    """A TOML file's contents, or a :class:`ScenarioError` naming ``what`` and the file: missing, unreadable,
    not UTF-8, not TOML, or a path the system refuses (too long, a NUL byte)."""
    from pathlib import Path
    import tomllib

    shown = repr(str(path))[:200]
    try:
        p = Path(path)
        if not p.is_file():
            raise ScenarioError(f"{what} {shown} does not exist (or is not a file)")
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{what} {shown}: not UTF-8 text (byte {exc.start}: "
                            f"{exc.object[exc.start:exc.start + 1]!r})")
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"{what} {shown}: cannot be read: {getattr(exc, 'strerror', None) or exc}") from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{what} {shown}: not valid TOML: {exc}") from exc


def defaults_of(target: Callable) -> dict[str, Any]:
    """``{parameter: default}`` of a function, class constructor or dataclass (``REQUIRED`` when none).

    Examples
    --------
    >>> defaults_of(lambda a, b=2: None)["b"]
    2
    """
    if is_dataclass(target):
        return {f.name: (f.default if f.default is not MISSING else REQUIRED) for f in fields(target) if f.init}
    fn = target.__init__ if inspect.isclass(target) else target
    out = {}
    for name, p in inspect.signature(fn).parameters.items():
        if name in ("self", "cls") or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        out[name] = REQUIRED if p.default is inspect.Parameter.empty else p.default
    return out


def _plain_default(value):
    """A constructor default as a scenario value (tuples to lists, arrays to lists)."""
    if isinstance(value, (tuple, np.ndarray)):
        return [_plain_default(v) for v in value]
    return value


class Check:
    """A rule for one value: ``check(path, value) -> value``; ``schema()`` is its JSON Schema."""

    def __call__(self, path: str, v):
        raise ScenarioError(f"{path}: no rule")

    def schema(self) -> dict:
        return {}


@dataclass(frozen=True)
class Num(Check):
    """A finite number, optionally a whole one, optionally bounded below (``lo``; strict with ``lo_open``)."""

    lo: float | None = None
    lo_open: bool = False
    integer: bool = False
    hi: float | None = None

    def __call__(self, path, v):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ScenarioError(f"{path}: must be a number, got {v!r}")
        try:
            x = float(v)
        except OverflowError:
            raise ScenarioError(f"{path}: must be finite, got a number of {len(str(abs(v)))} digits") from None
        if not np.isfinite(x):
            raise ScenarioError(f"{path}: must be finite, got {v!r}")
        if self.integer and not x.is_integer():
            raise ScenarioError(f"{path}: must be a whole number, got {v!r}")
        v = int(v) if self.integer else x
        if self.integer and abs(v) > MAX_INT:
            raise ScenarioError(f"{path}: must be at most {MAX_INT} in size (a 64-bit integer), got {v!r}")
        if self.hi is not None and v > self.hi:
            raise ScenarioError(f"{path}: must be <= {self.hi:g}, got {v!r}")
        lo = self.lo
        if lo is not None and (v <= lo if self.lo_open else v < lo):
            raise ScenarioError(f"{path}: must be {'>' if self.lo_open else '>='} {lo:g}, got {v!r}")
        return v

    def schema(self):
        out: dict = {"type": "integer" if self.integer else "number"}
        if self.lo is not None:
            out["exclusiveMinimum" if self.lo_open else "minimum"] = self.lo
        if self.hi is not None:
            out["maximum"] = self.hi
        return out


POSITIVE, NONNEG, NUMBER, COUNT = Num(0.0, True), Num(0.0), Num(), Num(0, integer=True)


@dataclass(frozen=True)
class Vector(Check):
    """A scalar or a list of them (one per joint), each passing ``item``."""

    item: Check

    def __call__(self, path, v):
        if isinstance(v, list):
            return [self.item(f"{path}[{i}]", x) for i, x in enumerate(v)]
        return self.item(path, v)

    def schema(self):
        return {"anyOf": [self.item.schema(), {"type": "array", "items": self.item.schema()}]}


@dataclass(frozen=True)
class ArrayOf(Check):
    """An array whose items pass ``item``."""

    item: Check
    length: int | None = None  # a fixed length (e.g. 3 for a point), else any

    def __call__(self, path, v):
        if not isinstance(v, list):
            raise ScenarioError(f"{path}: must be an array, got {v!r}")
        if self.length is not None and len(v) != self.length:
            raise ScenarioError(f"{path}: must have {self.length} entries, got {len(v)}")
        return [self.item(f"{path}[{i}]", x) for i, x in enumerate(v)]

    def schema(self):
        out = {"type": "array", "items": self.item.schema()}
        if self.length is not None:
            out["minItems"] = out["maxItems"] = self.length
        return out


POINT = ArrayOf(NUMBER, 3)  # a point in a frame (m)


@dataclass(frozen=True)
class Rows(Check):
    """An array of arrays of ``item``, every row as long as the first (a matrix or a list of points)."""

    item: Check

    def __call__(self, path, v):
        rows = ArrayOf(ArrayOf(self.item))(path, v)
        for i, row in enumerate(rows):
            if len(row) != len(rows[0]):
                raise ScenarioError(f"{path}[{i}]: has {len(row)} entries, row 0 has {len(rows[0])}")
        return rows

    def schema(self):
        return ArrayOf(ArrayOf(self.item)).schema()


class Gain(Check):
    """A gain: a number, a list (a diagonal) or a list of lists (a matrix)."""

    def __call__(self, path, v):
        if isinstance(v, list) and v and isinstance(v[0], list):
            rows = Rows(NUMBER)(path, v)
            if len(rows) != len(rows[0]):
                raise ScenarioError(f"{path}: a gain matrix must be square, got {len(rows)} x {len(rows[0])}")
            return rows
        return Vector(NUMBER)(path, v)

    def schema(self):
        return {"anyOf": [Vector(NUMBER).schema(), {"type": "array", "items": ArrayOf(NUMBER).schema()}]}


@dataclass(frozen=True)
class OfType(Check):
    """A value of one Python type (``bool`` is not an ``int`` here), named in JSON Schema's words."""

    pytype: type
    json_type: str
    phrase: str

    def __call__(self, path, v):
        if not isinstance(v, self.pytype):
            raise ScenarioError(f"{path}: must be {self.phrase}, got {v!r}")
        return v

    def schema(self):
        return {"type": self.json_type}


STRING, BOOLEAN = OfType(str, "string", "a string"), OfType(bool, "boolean", "true or false")


@dataclass(frozen=True)
class FilePath(Check):
    """A file's path: a non-empty string without a NUL character (no file system takes one)."""

    def __call__(self, path, v):
        STRING(path, v)
        if not v or "\x00" in v:
            raise ScenarioError(f"{path}: must be a file's path (a non-empty string without a NUL character), "
                                f"got {v[:200]!r}")
        return v

    def schema(self):
        return {"type": "string", "minLength": 1, "pattern": "^[^\\u0000]*$"}


FILE_PATH = FilePath()


@dataclass(frozen=True)
class Choice(Check):
    """One of the given strings."""

    options: tuple[str, ...]

    def __call__(self, path, v):
        STRING(path, v)
        if v not in self.options:
            raise ScenarioError(f"{path}: must be one of {list(self.options)}, got {v!r}")
        return v

    def schema(self):
        return {"type": "string", "enum": list(self.options)}


@dataclass(frozen=True)
class Key:
    """One key of a table: its check, its default (``REQUIRED``, ``None`` for absent, or a value) and a line
    of help."""

    check: Check
    default: Any = None
    help: str = ""


@dataclass(frozen=True)
class Table(Check):
    """A table with the given keys; unknown keys are errors, absent ones get their defaults."""

    keys: dict

    def __call__(self, path, v):
        if not isinstance(v, dict):
            raise ScenarioError(f"{path}: must be a table, got {v!r}")
        for k in v:
            if k not in self.keys:
                close = difflib.get_close_matches(str(k), list(self.keys), n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                # a key with blanks at its ends, or unprintable ones, quoted: "Kv " would read as "Kv"
                name = k if isinstance(k, str) and k and k.isprintable() and k == k.strip() else repr(k)
                raise ScenarioError(f"{path}.{name}: unknown key ({hint}allowed: {sorted(self.keys)})".lstrip("."))
        out = {}
        for k, key in self.keys.items():
            p = f"{path}.{k}".lstrip(".")
            if k in v:
                out[k] = key.check(p, v[k])
            elif key.default is REQUIRED:
                raise ScenarioError(f"{p}: required")
            else:  # defaults go through the same check, so nested tables get their own defaults
                out[k] = None if key.default is None else key.check(p, copy.deepcopy(_plain_default(key.default)))
        return out

    def schema(self):
        props = {}
        for k, key in self.keys.items():
            s = dict(key.check.schema())
            if key.help:
                s["description"] = key.help
            if key.default is not REQUIRED and key.default is not None and not isinstance(key.check, Table):
                s["default"] = _plain_default(key.default)
            props[k] = s
        out = {"type": "object", "properties": props, "additionalProperties": False}
        required = [k for k, key in self.keys.items() if key.default is REQUIRED]
        if required:
            out["required"] = required
        return out


def from_signature(target: Callable, checks: dict[str, Check], *, rename: dict[str, str] | None = None,
                   help: dict[str, str] | None = None) -> dict[str, Key]:
    """Keys whose defaults are ``target``'s own (``checks`` name the keys, in scenario spelling).

    ``rename`` maps a scenario key to the parameter name where they differ.
    Raises ``TypeError`` (a programming error) for a key the signature does not have.
    """
    sig = defaults_of(target)
    rename, help = rename or {}, help or {}
    out = {}
    for key, check in checks.items():
        name = rename.get(key, key)
        if name not in sig:
            raise TypeError(f"{getattr(target, '__qualname__', target)} has no parameter {name!r}")
        out[key] = Key(check, sig[name], help.get(key, ""))
    return out
