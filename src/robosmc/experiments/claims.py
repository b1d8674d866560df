"""Claims that can fail: each a computed boolean with the numbers it compared.

A reproduction states what the paper says as :class:`Claim` values.
``summary.json`` keeps the boolean under ``claims`` (its public shape) and
the statement with its numbers under ``claim_details``; ``report.md`` and
``report.html`` print both. The constructors close the ways a claim used to
hold vacuously:

- :func:`every` and :func:`some` over an empty selection are false, and
  say so;
- :func:`compare` between floats states its margin (a factor: ``a`` must
  exceed ``margin * b``, or stay below ``b / margin``), and writes ``a``,
  ``b`` and their ratio next to the verdict.

Examples
--------
>>> compare(2.5e-5, ">", 1.2e-5, margin=1.2, what="error at 50 ms vs 10 ms").holds
True
>>> every([], what="suction runs inside the set").detail
'empty selection: suction runs inside the set (nothing was tested)'
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable


#: a claim over at most this many items quotes each one's numbers
SHOWN = 4


@dataclass(frozen=True)
class Claim:
    """One claim: whether it holds, and what was compared (text and numbers).

    Attributes
    ----------
    holds : bool
        The verdict.
    detail : str
        The comparison with its numbers, or why it is false.
    values : dict
        The compared numbers (JSON).
    """

    holds: bool
    detail: str
    values: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """``claim_details`` entry of ``summary.json``."""
        return {"holds": bool(self.holds), "detail": self.detail, "values": self.values}


def _g(x) -> str:
    return "None" if x is None else (f"{x:.4g}" if isinstance(x, float) else str(x))


def compare(a: float | None, op: str, b: float | None, *, margin: float = 1.0, what: str) -> Claim:
    """``a > margin * b`` (``op=">"``) or ``a < b / margin`` (``op="<"``); false when either is missing or not
    finite.

    Parameters
    ----------
    a, b : float or None
        The compared values.
    op : {">", "<"}
        The direction.
    margin : float
        A factor >= 1 by which the comparison must hold (1: strictly).
    what : str
        What ``a`` and ``b`` are (written into the detail).
    """
    if op not in (">", "<") or margin < 1:
        raise ValueError(f"compare: op must be '>' or '<' and margin >= 1, got {op!r}, {margin}")
    values = {"a": a, "b": b, "margin": margin}
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return Claim(False, f"{what}: {_g(a)} {op} {_g(b)} cannot be compared (missing or not finite)", values)
    ok = a > margin * b if op == ">" else a * margin < b
    ratio = a / b if b != 0 else math.inf
    values["ratio"] = ratio if math.isfinite(ratio) else None
    need = "" if margin == 1 else (f" x {margin:g}" if op == ">" else f" / {margin:g}")
    return Claim(bool(ok), f"{what}: {_g(a)} {op} {_g(b)}{need} (ratio {_g(ratio)})", values)


def every(items: Iterable[Claim], *, what: str) -> Claim:
    """All of ``items`` hold, and there is at least one (an empty selection tests nothing: false).

    The detail counts them and quotes the first that fails.
    """
    items = list(items)
    if not items:
        return Claim(False, f"empty selection: {what} (nothing was tested)", {"count": 0})
    failed = [c for c in items if not c.holds]
    values = {"count": len(items), "failed": len(failed)}
    if failed:
        return Claim(False, f"{what}: {len(failed)} of {len(items)} fail; first: {failed[0].detail}", values)
    if len(items) <= SHOWN:  # few: every comparison with its numbers
        return Claim(True, f"{what}: " + "; ".join(c.detail for c in items), values)
    return Claim(True, f"{what}: all {len(items)} hold", values)


def some(items: Iterable[Claim], *, what: str) -> Claim:
    """At least one of ``items`` holds (false for an empty selection)."""
    items = list(items)
    if not items:
        return Claim(False, f"empty selection: {what} (nothing was tested)", {"count": 0})
    held = [c for c in items if c.holds]
    values = {"count": len(items), "held": len(held)}
    if held:
        return Claim(True, f"{what}: {len(held)} of {len(items)} hold; first: {held[0].detail}", values)
    return Claim(False, f"{what}: none of {len(items)} holds; first: {items[0].detail}", values)


def fact(holds: bool, detail: str, **values) -> Claim:
    """A claim computed elsewhere, with its reason and numbers (e.g. "α exists: 0.161")."""
    return Claim(bool(holds), detail, values)


def split(claims: dict) -> tuple[dict, dict]:
    """``summary.json``'s ``claims`` (booleans) and ``claim_details`` from a mapping of claims (plain booleans,
    from older code, have no details)."""
    flags = {k: bool(c.holds if isinstance(c, Claim) else c) for k, c in claims.items()}
    details = {k: c.to_dict() for k, c in claims.items() if isinstance(c, Claim)}
    return flags, details


__all__ = ["Claim", "compare", "every", "fact", "some", "split"]
