"""The work a scenario asks for, estimated before anything runs, and the budget that refuses too much.

A scenario's cost is known from its numbers alone: every controller runs
``duration / period`` ticks, each of ``substeps`` integrator steps (times
``period / mujoco_timestep`` MuJoCo steps); each tick records a few dozen
numbers per joint (and a suction controller tabulates its design per tick,
an ``n × n`` block among them); a plant delay keeps ``delay_samples``
commands. :func:`check_budget` refuses, with the estimate and the key that
drives it, a scenario above :class:`Budget` (by default
:data:`DEFAULT_MAX_TICKS` plant steps and :data:`DEFAULT_MAX_MEMORY` GiB;
``robosmc run --max-ticks / --max-memory`` raise them). Cross-key rules that
no single key can check (an LKC slow period within the run) are here too.

This module imports nothing heavy: the command line reads its defaults.
"""

from __future__ import annotations

from dataclasses import dataclass

from .schema import ScenarioError

#: Plant steps (ticks x substeps x MuJoCo steps, summed over the controllers) refused above by default
DEFAULT_MAX_TICKS = 2e7
#: GiB of recorded and tabulated data refused above by default
DEFAULT_MAX_MEMORY = 4.0
#: Floats recorded per joint per tick (an upper estimate over the controllers' logs), and per joint² (tables)
_PER_JOINT, _PER_JOINT_SQUARED = 64, 4


@dataclass(frozen=True)
class Budget:
    """The most work a run may ask for.

    Attributes
    ----------
    max_ticks : float
        Plant steps (ticks × substeps × MuJoCo steps per tick, summed over the controllers).
    max_memory_gib : float
        Recorded and tabulated data (GiB).
    """

    max_ticks: float = DEFAULT_MAX_TICKS
    max_memory_gib: float = DEFAULT_MAX_MEMORY


@dataclass(frozen=True)
class Work:
    """The estimate: plant steps, bytes, and the key that contributes most (for the message)."""

    steps: float
    memory_bytes: float
    driver: str


def _period(c: dict) -> tuple[float, str]:
    return (c["fast_period"], "fast_period") if c["kind"] == "lkc" else (c["period"], "period")


#: the uncertainty keys of one ``kind`` only, and what each kind bounds instead
KIND_ONLY = {"intervals": ("mass", "com"), "links": ("armature", "armature_range")}
KIND_BOUNDS = {"links": "each link's whole parameter vector by one relative half-width, inertia",
               "intervals": "each link's mass, centre of mass and inertia separately"}


def _kind_only(u: dict | None, where: str) -> None:
    """A key of the other kind of declaration is refused, never ignored: it names the kind it acts in."""
    if not u:
        return
    have = u.get("kind", "links")
    for kind, keys in KIND_ONLY.items():
        for k in keys:
            if have != kind and u.get(k) is not None:
                raise ScenarioError(f"{where}.{k}: acts only with kind = \"{kind}\"; this table has kind = "
                                    f"\"{have}\", which bounds {KIND_BOUNDS[have]}: set kind = \"{kind}\" or "
                                    f"remove {k}")


def cross_checks(sc: dict) -> None:
    """The rules between keys of a validated scenario (run by :func:`~robosmc.experiments.scenario.validate`)."""
    duration = sc["duration"]
    for i, c in enumerate(sc["controllers"]):
        T, key = _period(c)
        if T > duration:
            raise ScenarioError(f"controllers[{i}].{key}: {T:g} s is longer than the duration {duration:g} s")
        if c["kind"] == "lkc" and not c["fast_period"] <= c["slow_period"] <= duration:
            raise ScenarioError(f"controllers[{i}].slow_period: must be in [fast_period, duration] = "
                                f"[{c['fast_period']:g}, {duration:g}] s, got {c['slow_period']:g}")
    for i, c in enumerate(sc["controllers"]):
        _kind_only(c.get("uncertainty"), f"controllers[{i}].uncertainty")
    if sc["settle_time"] >= duration:
        raise ScenarioError(f"settle_time: must be < duration ({duration:g} s): the metrics after it would be "
                            f"empty, got {sc['settle_time']:g}")


def estimate(sc: dict, n: int) -> Work:
    """The work of a validated scenario on an ``n``-joint robot (no model is built).

    Examples
    --------
    >>> sc = {"duration": 2.0, "simulation": {"substeps": 4}, "plant": {"engine": "pinocchio", "delay_samples": 0},
    ...       "controllers": [{"kind": "pd", "period": 1e-3}]}
    >>> estimate(sc, 3).steps
    8000.0
    """
    substeps = float(sc["simulation"]["substeps"])
    pl = sc["plant"]
    mj = pl.get("mujoco_timestep") if pl.get("engine") == "mujoco" else None
    steps = memory = 0.0
    driver, worst = "duration", 0.0
    for i, c in enumerate(sc["controllers"]):
        T, key = _period(c)
        ticks = sc["duration"] / T
        per_tick = substeps * (max(1.0, T / mj) if mj else 1.0)
        steps += ticks * per_tick
        memory += ticks * (_PER_JOINT * n + _PER_JOINT_SQUARED * n * n) * 8.0
        if ticks * per_tick > worst:
            worst = ticks * per_tick
            driver = (f"duration {sc['duration']:g} s / controllers[{i}].{key} {T:g} s"
                      + (f" x simulation.substeps {substeps:g}" if substeps > 1 else "")
                      + (f" x (period / plant.mujoco_timestep {mj:g} s)" if mj and T > mj else ""))
    memory += float(pl.get("delay_samples") or 0) * n * 8.0 * max(1, len(sc["controllers"]))
    return Work(steps, memory, driver)


def check_budget(sc: dict, n: int, budget: Budget | None = None) -> Work:
    """:func:`estimate`, refused with a :class:`ScenarioError` above ``budget``."""
    budget = budget or Budget()
    w = estimate(sc, n)
    gib = w.memory_bytes / 2**30
    if w.steps > budget.max_ticks:
        raise ScenarioError(f"work budget: {w.steps:.3g} plant steps ({w.driver}) is above the limit "
                            f"{budget.max_ticks:.3g} (raise it with --max-ticks, or shorten the run)")
    if gib > budget.max_memory_gib:
        raise ScenarioError(f"work budget: about {gib:.3g} GiB of recorded data ({w.driver}"
                            f"{', plant.delay_samples' if sc['plant'].get('delay_samples') else ''}) is above the "
                            f"limit {budget.max_memory_gib:g} GiB (raise it with --max-memory)")
    return w
